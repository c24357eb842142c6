"""Controllers and policies from outside the package: plug-in specs, entry points, ONNX policies."""

from __future__ import annotations

import pandas as pd
import pytest
from conftest import ROOT

from bench.cli import main
from bench.project import Project
from jailer.controllers import ENTRY_POINT_GROUP, ControllerSpecError, resolve_controller

REACH = str(ROOT / "suites" / "jaco_reach.yaml")
DLS = "examples.dls_controller:DampedLeastSquares"


def _one_line_error(text: str) -> str:
    assert "Traceback" not in text and len(text.strip().splitlines()) == 1, text
    return text


@pytest.fixture
def project_path(monkeypatch):
    """The project's root on the import path, as when ``python -m bench`` runs there (protocol
    workers are spawned with the same path)."""
    monkeypatch.syspath_prepend(str(ROOT))


def test_the_dls_example_runs_through_bench_eval(project_path, tmp_path, capsys):
    out = tmp_path / "eval"
    assert main(["eval", REACH, "--controller", DLS, "--trials", "4", "--out", str(out)]) == 0
    frame = pd.read_csv(out / "jaco_reach-examples.dls_controller-DampedLeastSquares.csv")
    assert len(frame) == 4 and frame["success"].all() and frame["settled"].all()
    assert f"{DLS} on 4 trials of R4" in capsys.readouterr().out


@pytest.fixture
def broken_module(tmp_path, monkeypatch):
    (tmp_path / "my_controllers.py").write_text(
        "class NeedsGains:\n    control_mode = 'velocity'\n"
        "    def __init__(self, robot, dt, gains):\n        pass\n"
        "    def reset(self, state, goal):\n        pass\n"
        "    def command(self, state, goal, world):\n        return None\n"
        "class NoMode:\n    def reset(self, state, goal):\n        pass\n"
        "class NoCommand:\n    control_mode = 'torque'\n    def reset(self, state, goal):\n        pass\n"
        "INSTANCE = NoMode()\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))


@pytest.mark.parametrize(("spec", "expected"), [
    ("no_such_package.module:Controller", "no module named 'no_such_package'"),
    ("examples.dls_controller:Missing", "module examples.dls_controller has no attribute 'Missing'"),
    ("my_controllers:NoMode", "NoMode is not a controller: its control_mode must be 'velocity' or 'torque'"),
    ("my_controllers:NoCommand", "NoCommand is not a controller: it has no command method"),
    ("my_controllers:INSTANCE", "is a NoMode, not a controller class"),
    ("my_controllers:NeedsGains", "NeedsGains(robot=…, dt=…) raised TypeError"),
    ("not_a_controller", ("not a registered controller (avoid, osc_a, osc_v, policy, policy_filtered), nor an entry point of "
                         "jailer_bench.controllers")),
], ids=["missing-module", "missing-class", "no-control-mode", "no-command", "not-a-class", "bad-constructor",
        "unknown-name"])
def test_bad_controller_specs_get_one_line_and_exit_2(spec, expected, project_path, broken_module, tmp_path,
                                                      capsys):
    out = tmp_path / "out"
    assert main(["eval", REACH, "--controller", spec, "--trials", "4", "--out", str(out)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert err.startswith("error: --controller ") and expected in err, err
    assert not out.exists()


def test_entry_points_of_the_group_name_controllers(project_path, tmp_path, monkeypatch):
    dist = tmp_path / "my_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(f"[{ENTRY_POINT_GROUP}]\ndls = {DLS}\nbroken = examples.nothing:X\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    from examples.dls_controller import DampedLeastSquares

    assert resolve_controller("dls") is DampedLeastSquares
    with pytest.raises(ControllerSpecError, match="entry point examples.nothing:X of jailer_bench.controllers"):
        resolve_controller("broken")
    with pytest.raises(ControllerSpecError, match=r"\(broken, dls\)"):
        resolve_controller("other")


POLICIES = ROOT / "results" / "policies"


def test_an_onnx_policy_gives_the_torchscript_exports_table_row(tmp_path):
    frames = []
    for export in ("policy.pt", "policy.onnx"):
        out = tmp_path / export
        assert main(["eval", REACH, "--controller", "policy", "--policy", str(POLICIES / "jaco_reach" / export),
                     "--trials", "4", "--out", str(out)]) == 0
        frames.append(pd.read_csv(out / "jaco_reach-policy.csv"))
    torchscript, onnx = frames
    assert (torchscript["success"] == onnx["success"]).all()
    assert (torchscript["final_error_cm"] - onnx["final_error_cm"]).abs().max() < 0.05


def _fixed_batch_onnx(path, width: int) -> None:
    import torch

    torch.onnx.export(torch.nn.Linear(width, 6), (torch.zeros(1, width),), str(path), input_names=["obs"],
                      dynamo=False)


@pytest.mark.parametrize(("policy", "expected"), [
    ("results/policies/baxter_box/policy.onnx",
     "the policy takes 17 inputs, but suite 'jaco_reach' (jaco, 6 joints, without obstacle inputs) gives 18"),
    ("results/policies/jaco_obstacles/policy.onnx", "takes 60 inputs, but suite 'jaco_reach'"),
    ("random bytes", "not an ONNX model onnxruntime can run"),
    ("fixed batch", "the batch axis is fixed at 1"),
], ids=["baxter-on-jaco", "obstacle-policy-on-reaching", "random-bytes", "fixed-batch"])
def test_onnx_policies_that_do_not_fit_get_one_line_and_exit_2(policy, expected, tmp_path, capsys):
    if policy == "random bytes":
        policy = tmp_path / "random.onnx"
        policy.write_bytes(b"\x08\x07 not a model" * 50)
    elif policy == "fixed batch":
        policy = tmp_path / "fixed.onnx"
        _fixed_batch_onnx(policy, 18)
    out = tmp_path / "out"
    assert main(["eval", REACH, "--controller", "policy", "--policy", str(ROOT / policy), "--trials", "4",
                 "--out", str(out)]) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert err.startswith("error: --policy ") and expected in err, err
    assert not out.exists()


@pytest.fixture
def results_copy(tmp_path):
    """A copy of the committed tables standing in for results/ (suites and policies stay the
    project's: pass ``project=Project.at(ROOT, results_copy)`` to ``main``)."""
    import shutil

    results = tmp_path / "results"
    results.mkdir()
    for name in ("table1.csv", "table1.md", "table2.csv", "table2.md"):
        shutil.copy(ROOT / "results" / name, results / name)
    return results


def test_tables_add_puts_a_controller_and_an_onnx_policy_beside_the_committed_rows(project_path, results_copy):
    before = {name: (results_copy / name).read_bytes() for name in ("table1.csv", "table1.md", "table2.csv")}
    argv = ["tables", "--table", "1", "--trials", "3", "--add", f"dls={DLS}",
            "--add", f"mine={POLICIES / 'jaco_reach' / 'policy.onnx'}"]
    project = Project.at(ROOT, results_copy)
    assert main(argv, project=project) == 0
    assert main(argv[:-2], project=project) == 0           # adding a name again replaces its row
    assert {name: (results_copy / name).read_bytes() for name in before} == before | {
        "table1.md": (results_copy / "table1.md").read_bytes()}
    text = (results_copy / "table1.md").read_text()
    assert text.startswith(before["table1.md"].decode().rstrip("\n") + "\n")
    assert text.count("| dls (added) | 100.0%") == 1 and "| mine (added) |" in text
    assert "## Rows added with `bench tables --add` (not from the paper)" in text
    added = pd.read_csv(results_copy / "table1_added.csv")
    assert sorted(added["controller"]) == ["dls", "mine"] and not added["from_paper"].any()
    assert (added["trials"] == 3).all()
    assert len(pd.read_csv(results_copy / "eval" / "table1-dls.csv")) == 3


@pytest.mark.parametrize(("add", "expected"), [
    ("dls", "--add 'dls': give NAME=SPEC"),
    ("osc_a=examples.dls_controller:DampedLeastSquares", "--add osc_a: the tables already have a committed row"),
    ("mine=examples.dls_controller:Missing",
     "--add mine: 'examples.dls_controller:Missing': module examples.dls_controller has no attribute 'Missing'"),
    ("mine=results/policies/baxter_box/policy.onnx", "the policy takes 17 inputs, but suite 'jaco_reach'"),
], ids=["no-spec", "committed-name", "missing-class", "wrong-input-size"])
def test_bad_add_specs_get_one_line_and_exit_2(add, expected, project_path, results_copy, capsys):
    before = sorted(p.name for p in results_copy.iterdir())
    assert main(["tables", "--table", "1", "--trials", "3", "--add", add], project=Project.at(ROOT, results_copy)) == 2
    err = _one_line_error(capsys.readouterr().err)
    assert expected in err, err
    assert sorted(p.name for p in results_copy.iterdir()) == before


@pytest.mark.slow
def test_tables_add_puts_a_controller_into_table_2_for_every_obstacle_count(project_path, results_copy):
    before = (results_copy / "table2.csv").read_bytes()
    assert main(["tables", "--table", "2", "--trials", "2", "--add", f"dls={DLS}"],
                project=Project.at(ROOT, results_copy)) == 0
    assert (results_copy / "table2.csv").read_bytes() == before
    added = pd.read_csv(results_copy / "table2_added.csv")
    assert sorted(zip(added["placement"], added["obstacles"])) == [("blocking", 1), ("blocking", 2),
                                                                    ("blocking", 3), ("random", 1), ("random", 2),
                                                                    ("random", 3)]
    text = (results_copy / "table2.md").read_text()
    assert text.startswith((ROOT / "results" / "table2.md").read_text().rstrip("\n") + "\n")
    assert text.count("| dls (added) |") == 6


@pytest.mark.slow
def test_the_sb3_example_exports_a_policy_that_bench_accepts(project_path, tmp_path):
    pytest.importorskip("stable_baselines3")
    import numpy as np
    import onnxruntime

    from bench.evaluate import check_policy_export
    from bench.suite import load_suite
    from examples.sb3_reach import train

    path = train(REACH, region=1, steps=1024, envs=2, seed=0, out=tmp_path)
    check_policy_export(path, load_suite(REACH)[0])
    obs = np.random.default_rng(0).normal(0.0, 0.5, (5, 18)).astype(np.float32)
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    actions = session.run(None, {"obs": obs})[0]
    assert actions.shape == (5, 6) and np.all(np.abs(actions) <= 1.0)
    assert main(["eval", REACH, "--controller", "policy", "--policy", str(path), "--trials", "2",
                 "--out", str(tmp_path / "eval")]) == 0
