"""``jailer_bench/Reach-v0``: the Gymnasium environments of :mod:`jailer.env.gym` built from a suite file.

The environments live in ``jailer`` and take typed configurations; reading a suite (its schema is
``bench.suite``'s) is the harness's job, so this module is the thin layer between the two. It is
registered when ``bench`` is imported and Gymnasium is installed (``pip install jailer-bench[gym]``)::

    import bench, gymnasium
    env = gymnasium.make("jailer_bench/Reach-v0", suite="suites/jaco_reach.yaml", region=1)
    envs = gymnasium.make_vec("jailer_bench/Reach-v0", num_envs=64, suite="suites/jaco_reach.yaml")

``region`` is the curriculum region R_k (1-based; default the final one), ``seed`` the generators'
seed until ``reset(seed=…)`` (default the suite's); other keywords override the suite's ``env``
section (for instance ``rollout_s`` or ``start_home_share``).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import gymnasium

if TYPE_CHECKING:
    from bench.suite import Suite

ENV_ID = "jailer_bench/Reach-v0"


def _parts(suite: str | Path | Suite, region: int | None, seed: int | None, env: dict, num_robots: int) -> dict:
    """The keyword arguments of :class:`jailer.env.gym.ReachEnv` / ``ReachVectorEnv`` from a suite."""
    from bench.suite import Suite, SuiteError, load_suite
    from jailer.robots import get_robot

    source = "suite" if isinstance(suite, Suite) else str(suite)
    if not isinstance(suite, Suite):
        suite, _ = load_suite(suite)
    if suite.pose is not None:
        raise SuiteError(f"{source}: the Gymnasium environments are for position suites (this one has 'pose')")
    k = len(suite.regions)
    if region is None:
        region = k
    if not 1 <= region <= k:
        raise SuiteError(f"{source}: region must be from 1 to {k}, the curriculum's regions R1..R{k} (got {region})")
    cfg = suite.env.model_copy(update={**env, "num_robots": num_robots})
    return {"robot": get_robot(suite.robot), "cfg": type(suite.env).model_validate(cfg.model_dump()),
            "reward": suite.reward, "region": suite.regions[region - 1], "workspace": suite.workspace,
            "seed": suite.seed if seed is None else seed, "obstacles": suite.obstacles,
            "obstacle_region": suite.obstacle_region}


def make_reach_env(suite: str | Path | Suite, region: int | None = None, seed: int | None = None, **env):
    """One arm of ``suite`` (see the module's docstring)."""
    from jailer.env.gym import ReachEnv

    return ReachEnv(**_parts(suite, region, seed, {**env, "workers": 1}, 1))


def make_reach_vector_env(suite: str | Path | Suite, num_envs: int = 1, region: int | None = None,
                          seed: int | None = None, **env):
    """``num_envs`` arms of ``suite`` in one batched world (``workers``: the suite's, at most ``num_envs``)."""
    from jailer.env.gym import ReachVectorEnv

    parts = _parts(suite, region, seed, env, num_envs)
    if parts["cfg"].workers > num_envs:
        parts["cfg"] = parts["cfg"].model_copy(update={"workers": num_envs})
    return ReachVectorEnv(**parts)


def register() -> None:
    """Register :data:`ENV_ID` (once) with its single-arm and vector entry points."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point="bench.gym:make_reach_env",
                           vector_entry_point="bench.gym:make_reach_vector_env")
