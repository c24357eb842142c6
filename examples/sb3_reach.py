"""A worked example: Stable-Baselines3 PPO on a suite's region through the Gymnasium environment,
exported to ONNX for ``bench eval --policy`` and ``bench tables --add`` (``pip install -e .[gym,sb3]``)::

    python -m examples.sb3_reach suites/jaco_reach.yaml --region 1 --steps 300000 --out runs/sb3_reach
    python -m bench tables --table 1 --add sb3_ppo=runs/sb3_reach/policy.onnx

SB3's observation normaliser (``VecNormalize``) is folded into the exported graph, so the ONNX file
takes the raw observation, like our own ``policy.onnx``, and its metadata carries the same contract
(:func:`bench.export.policy_contract`). The action is the deterministic policy's mean, clipped to
[−1, 1] (q̇_d in units of the velocity limits).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

import bench  # noqa: F401 - registers jailer_bench/Reach-v0
from bench.export import export_onnx, policy_contract
from bench.gym import ENV_ID
from bench.suite import load_suite


class NormalisedActor(torch.nn.Module):
    """obs → clip(μ((clip((obs − m) / √(v + ε), ±c))), ±1): SB3's deterministic PPO actor with its
    observation statistics inside."""

    def __init__(self, policy, mean: np.ndarray, var: np.ndarray, epsilon: float, clip: float) -> None:
        super().__init__()
        self.policy = policy
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("scale", torch.as_tensor(np.sqrt(var + epsilon), dtype=torch.float32))
        self.clip = clip

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = torch.clamp((obs - self.mean) / self.scale, -self.clip, self.clip)
        latent = self.policy.mlp_extractor.forward_actor(self.policy.extract_features(x, self.policy.pi_features_extractor))
        return torch.clamp(self.policy.action_net(latent), -1.0, 1.0)


def train(suite_file: str, region: int, steps: int, envs: int, seed: int, out: Path) -> Path:
    """Train PPO for ``steps`` environment steps on ``envs`` single-arm environments and export
    ``out/policy.onnx``; returns its path."""
    import gymnasium
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    suite, text = load_suite(suite_file)
    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env(lambda: gymnasium.make(ENV_ID, suite=suite_file, region=region), n_envs=envs,
                                     seed=seed), norm_obs=True, norm_reward=True, gamma=suite.ppo.gamma)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=1024, n_epochs=5, learning_rate=3e-4,
                gamma=suite.ppo.gamma, gae_lambda=suite.ppo.lam, policy_kwargs={"net_arch": [128, 128, 128]},
                seed=seed, device="cpu", verbose=0)
    start = time.time()
    model.learn(total_timesteps=steps)
    print(f"trained {steps} steps in {time.time() - start:.0f} s", flush=True)
    actor = NormalisedActor(model.policy, venv.obs_rms.mean, venv.obs_rms.var, venv.epsilon, venv.clip_obs).eval()
    contract = {**policy_contract(suite, text), "learner": "stable-baselines3 PPO", "region": region,
                "env_steps": steps, "onnx_file": "policy.onnx"}
    venv.close()
    return export_onnx(actor, contract["input"]["shape"][1], out / "policy.onnx", contract)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("suite")
    parser.add_argument("--region", type=int, default=1, help="curriculum region R_k to train on (1-based)")
    parser.add_argument("--steps", type=int, default=300_000, help="environment steps (all arms)")
    parser.add_argument("--envs", type=int, default=8, help="single-arm environments stepped together")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/sb3_reach")
    args = parser.parse_args()
    print(f"wrote {train(args.suite, args.region, args.steps, args.envs, args.seed, Path(args.out))}")


if __name__ == "__main__":
    main()
