"""The ONNX export (bench/export.py): dynamic batch, the I/O contract, and agreement with TorchScript."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from conftest import ROOT

from bench.cli import main
from bench.export import CONTRACT_KEY, export_policy, read_contract
from bench.suite import load_suite, parsed_suite_hash, suite_hash
from bench.trainer import Trainer


@pytest.fixture(scope="module", params=["smoke", "smoke_obstacles"])
def exported(request, tmp_path_factory):
    ort = pytest.importorskip("onnxruntime")
    suite, text = load_suite(ROOT / "suites" / f"{request.param}.yaml")
    out = tmp_path_factory.mktemp(request.param)
    run = Trainer(suite, text, out, echo=lambda _: None)
    try:
        run.learner.export_jit(out / "policy.pt")
        path = export_policy(run.learner, suite, text, out)
        obs = run.iterations.env.get_observations()["policy"]
    finally:
        run.close()
    return suite, text, out, path, obs, ort


def test_onnx_export_agrees_with_torchscript_on_a_batch(exported):
    _, _, out, path, obs, ort = exported
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (inp,), (outp,) = session.get_inputs(), session.get_outputs()
    assert (inp.name, outp.name) == ("obs", "actions")
    assert isinstance(inp.shape[0], str) and inp.shape[1] == obs.shape[1]
    jit = torch.jit.load(str(out / "policy.pt"))
    rng = np.random.default_rng(0)
    for batch in (1, 7, 64):  # any batch size, not only the one traced
        x = (obs[:1].numpy() + rng.normal(0, 0.3, (batch, obs.shape[1]))).astype(np.float32)
        (actions,) = session.run(None, {"obs": x})
        with torch.inference_mode():
            expected = jit(torch.from_numpy(x)).numpy()
        assert actions.shape == (batch, 6)
        np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-5)
    assert not (out / "policy.onnx.data").exists()


def test_the_contract_is_in_the_onnx_metadata_and_beside_it(exported):
    suite, text, out, path, obs, _ = exported
    contract = read_contract(path)
    assert json.loads((out / "policy.json").read_text()) == contract
    assert contract["robot"] == "jaco" and len(contract["joints"]) == 6
    assert contract["joints"][0] == "j2s6s200_joint_1"
    assert contract["dt_s"] == suite.env.dt
    assert contract["suite_hash"] == suite_hash(text)
    assert contract["parsed_suite_hash"] == parsed_suite_hash(suite)
    assert contract["input"]["shape"] == ["batch", obs.shape[1]]
    layout = contract["observation"]
    assert [s["name"] for s in layout][:2] == ["delta_x", "q"] and layout[0]["unit"] == "m"
    assert sum(s["size"] for s in layout) == obs.shape[1]
    assert all(s["offset"] == sum(t["size"] for t in layout[:i]) for i, s in enumerate(layout))
    units = {s["name"]: s["unit"] for s in layout}
    assert units["q_dot"] == "rad/s" and units.get("sin_q", "1") == "1"
    assert ("d" in units) == (suite.obstacles is not None)
    action = contract["action"]
    assert "velocity limit" in action["meaning"] and len(action["scale_rad_per_s"]) == 6
    import onnx

    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert json.loads(props[CONTRACT_KEY]) == contract and props["jailer_bench.robot"] == "jaco"
    assert json.loads(props["jailer_bench.dt_s"]) == suite.env.dt


def test_observation_layout_matches_the_environment(exported):
    """The contract's segments are what jailer.env.observe puts where: δx first, q̇ at its offset."""
    suite, _, _, path, obs, _ = exported
    layout = {s["name"]: s for s in read_contract(path)["observation"]}
    q_dot = layout["q_dot"]
    assert q_dot["size"] == 6 and torch.allclose(obs[:, q_dot["offset"]:q_dot["offset"] + 6], torch.zeros(1))
    if suite.obstacles is not None:
        d = layout["d"]
        assert d["offset"] + d["size"] == obs.shape[1]


def test_contract_of_a_suite_with_centre_inputs_places_them_after_d():
    """With obstacles.observe_centers the contract adds a 24-value segment after d, four values per
    link sphere, whose fourth is the obstacle radius, where the environment puts it."""
    from bench.export import policy_contract
    from bench.suite import parse_suite
    from jailer.env import ReachingEnv
    from jailer.robots import get_robot

    text = (ROOT / "suites" / "smoke_obstacles.yaml").read_text()
    text = text.replace("clearance: 0.05}", "clearance: 0.05, observe_centers: true}")
    suite = parse_suite(text)
    contract = policy_contract(suite, text)
    layout = {s["name"]: s for s in contract["observation"]}
    assert contract["input"]["shape"] == ["batch", 60]
    centres = layout["obstacle_centers"]
    assert (layout["d"]["offset"], centres["offset"], centres["size"]) == (18, 36, 24)
    env = ReachingEnv(get_robot("jaco"), suite.env.model_copy(update={"num_robots": 2}), suite.reward,
                      suite.regions[0], seed=0, obstacles=suite.obstacles,
                      obstacle_region=suite.obstacle_region)
    try:
        obs = env.get_observations()["policy"].numpy()
    finally:
        env.close()
    centers = obs[:, 36:].reshape(2, 6, 4)
    np.testing.assert_allclose(centers[..., 3], 0.08, rtol=1e-6)


def test_a_checkpoint_exports_as_the_run_exports_its_policy(tmp_path, capsys):
    """``bench export`` of an rsl-rl checkpoint gives the TorchScript policy and contract that the
    run's own learner exports from the same weights and normaliser (not the initial ones)."""
    suite_file = ROOT / "suites" / "smoke.yaml"
    suite, text = load_suite(suite_file)
    run = Trainer(suite, text, tmp_path / "run", echo=lambda _: None)
    try:
        torch.manual_seed(1)
        actor = run.learner.alg.get_policy()
        with torch.no_grad():
            for tensor in [*actor.parameters(), actor.obs_normalizer._mean]:
                tensor.add_(0.3 * torch.randn_like(tensor))
        run.learner.save(tmp_path / "model_7.pt", 7, {})
        run.learner.export_jit(tmp_path / "direct.pt")
        obs = run.iterations.env.get_observations()["policy"]
    finally:
        run.close()
    out = tmp_path / "exported"
    assert main(["export", str(suite_file), "--checkpoint", str(tmp_path / "model_7.pt"), "--out", str(out)]) == 0
    x = obs + 0.3 * torch.randn_like(obs)
    with torch.inference_mode():
        expected = torch.jit.load(str(tmp_path / "direct.pt"))(x)
        exported = torch.jit.load(str(out / "policy.pt"))(x)
    assert torch.equal(exported, expected) and not torch.equal(exported, torch.zeros_like(exported))
    assert json.loads((out / "policy.json").read_text())["suite_hash"] == suite_hash(text)
    assert read_contract(out / "policy.onnx")["parsed_suite_hash"] == parsed_suite_hash(suite)
    assert main(["export", str(suite_file), "--checkpoint", str(tmp_path / "model_7.pt"), "--out", str(out)]) == 2
    assert "already holds a policy.pt" in capsys.readouterr().err


@pytest.mark.parametrize("suite_name, checkpoint, expected", [
    ("baxter_box", "model_7.pt", "not a checkpoint of suite 'baxter_box'"),
    ("smoke", "direct.pt", "not an rsl-rl checkpoint"),
    ("smoke", "suite.yaml", "not a torch checkpoint"),
    ("smoke", "missing.pt", "no such checkpoint file"),
])
def test_export_of_a_foreign_file_is_one_line_and_writes_nothing(suite_name, checkpoint, expected, tmp_path, capsys):
    smoke, text = load_suite(ROOT / "suites" / "smoke.yaml")
    run = Trainer(smoke, text, tmp_path / "run", echo=lambda _: None)
    try:
        run.learner.save(tmp_path / "model_7.pt", 7, {})
        run.learner.export_jit(tmp_path / "direct.pt")
    finally:
        run.close()
    (tmp_path / "suite.yaml").write_text(text)
    capsys.readouterr()
    out = tmp_path / "exported"
    code = main(["export", str(ROOT / "suites" / f"{suite_name}.yaml"), "--checkpoint", str(tmp_path / checkpoint),
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
