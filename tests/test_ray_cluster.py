"""``bench sweep --address`` against a real two-node Ray cluster on this machine.

A head (``ray start --head``) and a second node joining it (``ray start --address``), one CPU each,
with their own temporary folders and a cluster token of their own; the smoke sweep's two training
runs can then only run side by side, one on each node. Both nodes run ``ray start --block`` in a
session of their own and are stopped by process group in the teardown, whatever the test did.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from conftest import ROOT

pytestmark = pytest.mark.slow
RAY = Path(sys.executable).parent / "ray"
START_TIMEOUT_S = 90


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Node:
    """One ``ray start --block`` process (and everything it spawns) in a process group of its own."""

    def __init__(self, args: list[str], env: dict, name: str) -> None:
        # A short folder: Ray's socket paths must stay within 107 characters.
        self.temp = Path(tempfile.mkdtemp(prefix=f"ray{name}-", dir="/tmp"))
        self.log = self.temp / "start.log"
        ports = ["--dashboard-agent-listen-port", str(_free_port()), "--metrics-export-port",
                 str(_free_port()), "--runtime-env-agent-port", str(_free_port())]
        with open(self.log, "w") as stream:
            self.process = subprocess.Popen(
                [str(RAY), "start", *args, "--num-cpus", "1", "--temp-dir", str(self.temp),
                 "--disable-usage-stats", "--object-store-memory", str(100 * 2**20), *ports, "--block"],
                env=env, stdout=stream, stderr=subprocess.STDOUT, start_new_session=True, cwd=self.temp)

    def wait_started(self) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            text = self.log.read_text()
            if "will now block" in text:
                return
            if self.process.poll() is not None:
                raise RuntimeError(f"ray start exited with {self.process.returncode}:\n{text[-3000:]}")
            time.sleep(0.5)
        raise TimeoutError(f"ray start did not come up in {START_TIMEOUT_S} s:\n"
                           f"{self.log.read_text()[-3000:]}")

    def stop(self) -> None:
        """SIGTERM to ``ray start --block`` (it stops its services), then SIGKILL to whatever of its
        process group is left."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process.wait()
        shutil.rmtree(self.temp, ignore_errors=True)


@pytest.fixture(scope="module")
def cluster():
    pytest.importorskip("ray")
    if not RAY.exists():
        pytest.skip(f"no ray command beside {sys.executable}")
    port = _free_port()
    env = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
           "OMP_NUM_THREADS": "1"}
    nodes: list[_Node] = []
    try:
        nodes.append(_Node(["--head", "--port", str(port), "--include-dashboard=false", "--dashboard-port",
                            str(_free_port()), "--ray-client-server-port", str(_free_port())], env, "head"))
        nodes[0].wait_started()
        nodes.append(_Node(["--address", f"127.0.0.1:{port}"], env, "node"))
        nodes[1].wait_started()
        yield f"127.0.0.1:{port}", env
    finally:
        for node in reversed(nodes):
            node.stop()


def test_sweep_runs_on_both_nodes_of_a_cluster(cluster, tmp_path):
    address, env = cluster
    out = tmp_path / "sweep"
    result = subprocess.run(
        [sys.executable, "-m", "bench", "sweep", str(ROOT / "suites" / "smoke.yaml"), "--seeds", "2",
         "--trials", "2", "--out", str(out), "--address", address],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"sweep finished: 4 done, 0 failed -> {out / 'manifest.json'}" in result.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["folder"] == str(out)
    tasks = manifest["tasks"]
    assert sorted((t["kind"], t["seed"]) for t in tasks) == [("eval", 0), ("eval", 1), ("train", 0),
                                                             ("train", 1)]
    for task in tasks:
        assert task["status"] == "done" and task["attempts"] == task["completions"] == 1, task
        assert task["outputs"]["node_id"] and task["started"] <= task["finished"]
        assert task["suite_file"] == str(out / "suites" / f"smoke-s{task['seed']}.yaml")
    train = [t for t in tasks if t["kind"] == "train"]
    # One CPU per node: the two training runs could only run side by side, one on each node.
    assert len({t["outputs"]["node_id"] for t in train}) == 2
    for t in train:
        summary = json.loads((Path(t["run_dir"]) / "summary.json").read_text())
        assert summary["suite_hash"] == t["suite_hash"] and summary["seed"] == t["seed"]
    table = pd.read_csv(out / "table1_seeds.csv")
    assert table["row"].tolist() == ["seed 0", "seed 1", "mean", "std", "ci95_low", "ci95_high"]
