"""Rendering a logged rollout to a GIF or PNG with pybullet's CPU renderer."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

from bench.io import atomic_path
from bench.logging.reader import EXIT_BAD_INPUT, LogFileError, read_log
from bench.logging.records import StepLog
from jailer.robots import Robot
from jailer.sim.render import render_frames


def rollout_rows(log: StepLog, robot_index: int, rollout: int | None) -> np.ndarray:
    """Rows of ``log`` in robot ``robot_index``'s rollout ``rollout`` (None: the first in the file)."""
    if len(log) == 0:
        raise LogFileError("the file holds no step records")
    n_rob = log.q.shape[1]
    if not 0 <= robot_index < n_rob:
        raise LogFileError(f"robot {robot_index} is not in this file (robots 0..{n_rob - 1})")
    counters = log.rollout[:, robot_index]
    wanted = int(counters[0]) if rollout is None else rollout
    rows = np.flatnonzero(counters == wanted)
    if len(rows) == 0:
        raise LogFileError(
            f"robot {robot_index} has no rollout {wanted} in this file "
            f"(rollouts {counters.min()}..{counters.max()})"
        )
    return rows


def render_rollout(
    mcap_path: Path | str,
    robot_index: int = 0,
    rollout: int | None = None,
    out_path: Path | str = "rollout.gif",
    *,
    robot: Robot | None = None,
    width: int = 320,
    height: int = 240,
    fps: float = 20.0,
) -> Path:
    """Render one robot's rollout from a run log: a .gif (``fps`` frames per simulated second, played
    in real time) or a .png (the rollout's last step). Returns ``out_path``."""
    out_path = Path(out_path)
    if out_path.suffix.lower() not in (".gif", ".png"):
        raise LogFileError(f"{out_path}: the output must be a .gif or .png")
    log, robot, _ = read_log(mcap_path, robot)
    rows = rollout_rows(log, robot_index, rollout)
    if out_path.suffix.lower() == ".png":
        rows = rows[-1:]
    else:
        dt = float(np.median(np.diff(log.time_s[rows]))) if len(rows) > 1 else 0.0
        stride = max(1, round(1.0 / (fps * dt))) if dt > 0 else 1
        rows = rows[::stride] if rows[-1] in rows[::stride] else np.r_[rows[::stride], rows[-1]]
    obstacles = None if log.obstacles is None else log.obstacles[rows, robot_index]
    frames = render_frames(
        robot, log.q[rows, robot_index], log.goal[rows, robot_index], obstacles, width, height
    )
    images = [Image.fromarray(f) for f in frames]
    with atomic_path(out_path) as tmp:
        if out_path.suffix.lower() == ".png":
            images[0].save(tmp)
        else:
            images[0].save(tmp, save_all=True, append_images=images[1:], duration=round(1000 / fps),
                           loop=0)
    return out_path


def render_command(path: str, out: str, robot_index: int = 0, rollout: int | None = None) -> int:
    """``python -m bench render FILE [--robot I] [--rollout K] --out OUT.gif|png``."""
    try:
        written = render_rollout(path, robot_index, rollout, out)
    except LogFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"wrote {written}")
    return 0
