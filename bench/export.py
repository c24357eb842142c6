"""The ONNX export of a trained policy, with its I/O contract.

``policy.onnx`` maps a batch of observations ``obs`` (batch, n_obs) to actions ``actions``
(batch, n_joints); the batch axis is dynamic. The observation normaliser is inside the graph, so
the input is the raw observation. What the numbers mean (robot, joint order, the observation's
layout with units, how actions become joint velocities, the control period, the suite it was
trained on) is the contract of :func:`policy_contract`: it is stored in the ONNX file's
``metadata_props`` (key ``jailer_bench.contract``, JSON, and one key ``jailer_bench.<entry>`` per
top-level entry: strings as they are, other values as JSON) and
beside it as ``policy.json``, so a deployment can check what it feeds the network.
"""

from __future__ import annotations

import contextlib
import io
import json
import warnings
from pathlib import Path

import torch

from bench.io import atomic_path, write_json
from bench.suite import Suite, parsed_suite_hash, suite_hash
from jailer.env import observation_size, observation_terms
from jailer.policy import PolicyEnsemble
from jailer.robots import Robot, get_robot

CONTRACT_KEY = "jailer_bench.contract"
CONTRACT_VERSION = 1
INPUT_NAME, OUTPUT_NAME = "obs", "actions"
_REFERENCE = {
    "integrated": "the joint position reference q_d integrates q_dot_d over dt; a joint PD controller "
                  "tracks it",
    "measured": "q_r = filtered measured q + lambda_1 * dt * q_dot_d, tracked by a joint PD controller",
}


def observation_layout(robot: Robot, suite: Suite) -> list[dict]:
    """The observation's segments in order: the name, size and offset of each of
    :func:`jailer.env.observation_terms` for the suite, with its unit and meaning."""
    bounded = [j for j, c in zip(robot.joints, robot.continuous) if not c]
    continuous = [j for j, c in zip(robot.joints, robot.continuous) if c]
    obstacles, pose = suite.obstacles, suite.pose
    per_sphere = obstacles is not None and obstacles.observe_spheres
    links = [s.link for s in robot.link_spheres] if per_sphere else list(robot.sphere_links)
    each, nearest_sphere, to = (("per link sphere (of the link named)", "that sphere", "the nearest obstacle's")
                                if per_sphere else ("per link", "its sphere nearest to an obstacle", "that obstacle's"))
    described = {
        "delta_x": lambda: {"unit": "m", "meaning": "goal minus end-effector position (x, y, z) in the robot's "
                                                    "base frame"},
        "q": lambda: {"unit": "rad", "joints": bounded, "meaning": "angles of the joints with limits"},
        "sin_q": lambda: {"unit": "1", "joints": continuous, "meaning": "sine of the angles of the continuous joints"},
        "cos_q": lambda: {"unit": "1", "joints": continuous,
                          "meaning": "cosine of the angles of the continuous joints"},
        "q_dot": lambda: {"unit": "rad/s", "joints": list(robot.joints), "meaning": "joint velocities"},
        "delta_p": lambda: {"unit": "m", "meaning": ("goal minus hand position of the three frame points p_1, p_2, "
                                                     f"p_3 ({pose.point_offset_m:g} m along the frame's x, y, z "
                                                     "axes), xyz each")},
        "proximity": lambda: {"unit": "1", "links": links, "meaning": (
            f"{each} ({nearest_sphere}), min(2, max(0, 1 - g / {obstacles.proximity_range:g} m)) "
            "times the unit vector from the sphere's centre towards the nearest obstacle's centre (xyz), g the gap "
            f"between the two surfaces; zero without an obstacle within {obstacles.proximity_range:g} m")},
        "d": lambda: {"unit": "m", "links": links, "meaning": (
            f"{each}, the vector from the surface of {nearest_sphere} to {to} surface "
            "(xyz), length clipped "
            f"to {obstacles.observe_clip:g} m; (0, 0, {obstacles.observe_clip:g}) without an obstacle")},
        "obstacle_centers": lambda: {"unit": "m", "links": links, "meaning": (
            f"{each}, four values: the vector from the centre of the sphere its d is taken from to the centre of "
            "the obstacle its d is taken to (xyz), its length clipped to that sphere's radius + the obstacle's + "
            f"{obstacles.observe_clip:g} m, then that obstacle's radius; (0, 0, that length) and the obstacle "
            "radius without an obstacle")},
    }
    layout, offset = [], 0
    for term in observation_terms(robot, obstacles, pose):
        layout.append({"name": term.name, "size": term.size, **described[term.name](), "offset": offset})
        offset += term.size
    return layout


def policy_contract(suite: Suite, suite_text: str) -> dict:
    """What the exported network takes and returns, in the suite's setting (JSON-ready)."""
    robot = get_robot(suite.robot)
    width = observation_size(robot, suite.obstacles, suite.pose is not None)
    return {
        "format": "jailer-bench policy contract",
        "version": CONTRACT_VERSION,
        "robot": robot.name,
        "joints": list(robot.joints),
        "input": {"name": INPUT_NAME, "shape": ["batch", width], "dtype": "float32",
                  "normalised": "no: the observation normaliser is part of the network"},
        "observation": observation_layout(robot, suite),
        "output": {"name": OUTPUT_NAME, "shape": ["batch", robot.num_joints], "dtype": "float32"},
        "action": {
            "meaning": "desired joint velocities q_dot_d in units of each joint's velocity limit",
            "scale_rad_per_s": list(robot.velocity_limits),
            "to_rad_per_s": ("q_dot_d[j] = actions[j] * scale_rad_per_s[j], then clipped to "
                             "+-scale_rad_per_s[j]"),
            "reference": _REFERENCE[suite.env.interface.reference],
            "interface": suite.env.interface.model_dump(mode="json"),
        },
        "dt_s": suite.env.dt,
        "suite": suite.name,
        "suite_hash": suite_hash(suite_text),
        "parsed_suite_hash": parsed_suite_hash(suite),
        "seed": suite.seed,
    }


def export_onnx(module: torch.nn.Module, input_size: int, path: str | Path, contract: dict) -> Path:
    """Export ``module`` (obs → actions) to the single ONNX file ``path`` with a dynamic batch axis
    and ``contract`` in its metadata, atomically; a previous export's external weights
    (``<path>.data``) are removed. A TorchScript module goes through torch's TorchScript-based
    exporter (``torch.export`` does not take one). Returns ``path``."""
    import onnx

    path = Path(path)
    module = module.to("cpu").eval()
    with atomic_path(path) as tmp:
        if isinstance(module, torch.jit.ScriptModule):
            torch.onnx.export(module, (torch.zeros(2, input_size),), str(tmp), input_names=[INPUT_NAME],
                              output_names=[OUTPUT_NAME], dynamic_axes={INPUT_NAME: {0: "batch"},
                                                                        OUTPUT_NAME: {0: "batch"}},
                              dynamo=False, opset_version=18, verbose=False)
        else:
            torch.onnx.export(module, (torch.zeros(2, input_size),), str(tmp), input_names=[INPUT_NAME],
                              output_names=[OUTPUT_NAME], dynamic_shapes=({0: torch.export.Dim("batch")},),
                              external_data=False, opset_version=18, verbose=False)
        model = onnx.load(str(tmp))
        del model.metadata_props[:]
        for key, value in {CONTRACT_KEY: contract, **contract}.items():
            entry = model.metadata_props.add()
            entry.key = key if key == CONTRACT_KEY else f"jailer_bench.{key}"
            entry.value = value if isinstance(value, str) else json.dumps(value)
        onnx.save(model, str(tmp))
    Path(f"{path}.data").unlink(missing_ok=True)
    return path


def export_policy(runner, suite: Suite, suite_text: str, out: str | Path, name: str = "policy.onnx") -> Path:
    """Export the deterministic actor of an rsl-rl ``runner`` to ``out/name`` (see
    :func:`export_onnx`) and its contract to ``out/policy.json``; returns the ONNX path."""
    out = Path(out)
    contract = policy_contract(suite, suite_text)
    contract["onnx_file"] = name
    module = runner.alg.get_policy().as_onnx(verbose=False)
    path = export_onnx(module, contract["input"]["shape"][1], out / name, contract)
    write_json(out / "policy.json", contract)
    return path


def export_ensemble(suite: Suite, suite_text: str, out: str | Path, member_policies: list[Path]) -> Path:
    """The mean action of the students ``member_policies`` (their ``policy.pt``;
    :class:`jailer.policy.PolicyEnsemble`) as ``out/policy.pt`` (TorchScript), ``out/policy.onnx``
    and its contract ``out/policy.json``, which names the members; returns the ONNX path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    members = [torch.jit.load(str(p), map_location="cpu") for p in member_policies]
    ensemble = torch.jit.script(PolicyEnsemble(members))
    with atomic_path(out / "policy.pt") as tmp:
        ensemble.save(str(tmp))
    contract = policy_contract(suite, suite_text)
    contract["onnx_file"] = "policy.onnx"
    contract["ensemble"] = {"members": [_relative(p, out) for p in member_policies],
                            "action": "the mean of the members' actions (training.distill.members)"}
    path = export_onnx(ensemble, contract["input"]["shape"][1], out / "policy.onnx", contract)
    write_json(out / "policy.json", contract)
    return path


def _relative(path: Path, folder: Path) -> str:
    """``path`` relative to ``folder`` where it lies inside it (a run folder moves as a whole)."""
    try:
        return str(Path(path).resolve().relative_to(Path(folder).resolve()))
    except ValueError:
        return str(path)


def read_contract(path: str | Path) -> dict:
    """The contract stored in an exported ONNX file's metadata."""
    import onnx

    props = {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}
    if CONTRACT_KEY not in props:
        raise ValueError(f"{path}: no {CONTRACT_KEY} in the ONNX metadata (exported before contracts?)")
    return json.loads(props[CONTRACT_KEY])


def export_checkpoint(suite: Suite, suite_text: str, checkpoint: str | Path, out: str | Path) -> Path:
    """The deterministic actor of an rsl-rl checkpoint of ``suite`` (a run's ``best.pt`` or
    ``checkpoints/model_N.pt``) as ``out/policy.pt`` (TorchScript), ``out/policy.onnx`` and
    ``out/policy.json``, exactly as ``bench run`` exports ``best.pt`` at its end: so that ``bench
    eval --policy`` can score an intermediate checkpoint. Raises a one-line
    :class:`bench.suite.SuiteError`, before anything is written, for a file that is not such a
    checkpoint; returns the TorchScript path."""
    from tensordict import TensorDict

    from bench.suite import SuiteError
    from bench.trainer import ppo_train_cfg
    from bench.training import EnvShape, Learner

    path, out = Path(checkpoint), Path(out)
    what = f"--checkpoint {path}"
    if not path.is_file():
        raise SuiteError(f"{what}: no such checkpoint file")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # torch.load warns before it hands a TorchScript file to torch.jit.load
        try:
            saved = torch.load(path, weights_only=False, map_location="cpu")
        except Exception as exc:  # noqa: BLE001 - pickle and zip errors of a foreign file come in many types
            raise SuiteError(f"{what}: not a torch checkpoint ({type(exc).__name__})") from None
    if not isinstance(saved, dict) or "actor_state_dict" not in saved:
        raise SuiteError(f"{what}: not an rsl-rl checkpoint (a run's best.pt or checkpoints/model_N.pt); "
                         "a policy.pt export is evaluated as it is, with bench eval --policy")
    robot = get_robot(suite.robot)
    width = observation_size(robot, suite.obstacles, suite.pose is not None)
    with contextlib.redirect_stdout(io.StringIO()):     # rsl-rl prints the models it builds
        learner = Learner(TensorDict({"policy": torch.zeros(1, width)}, batch_size=[1]),
                          EnvShape(1, robot.num_joints), ppo_train_cfg(suite))
    try:
        learner.load_saved(saved)
    except (RuntimeError, KeyError, ValueError) as exc:    # load_state_dict's mismatches, a missing entry
        lines = str(exc).strip().splitlines()
        reason = next((ln.strip() for ln in lines if "size mismatch" in ln or "Missing key" in ln), lines[0] if lines else "")
        raise SuiteError(f"{what}: not a checkpoint of suite '{suite.name}' ({suite.robot}, {width} inputs, "
                         f"hidden {list(suite.ppo.hidden_dims)}): {reason[:200]}") from None
    policy = out / "policy.pt"
    learner.export_jit(policy)
    export_policy(learner, suite, suite_text, out)
    return policy
