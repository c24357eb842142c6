"""Simulation spread over worker processes, one :class:`BulletWorld` each."""

from __future__ import annotations

import itertools
import multiprocessing as mp
import time
from multiprocessing.connection import Connection

import numpy as np

from jailer.processes import ignore_stop_signals, stop_signals_blocked
from jailer.robots import Robot
from jailer.sim.world import BulletWorld, SimState

SPIN_S = 0.005


def _serve(conn: Connection, robot: Robot, num_robots: int, kwargs: dict) -> None:
    """Worker loop. After each reply it polls for ``SPIN_S`` before blocking: during a rollout the
    next command comes within a millisecond, and a blocked process takes about that long to wake.
    Ctrl-C and SIGTERM are the learner's to handle (it stops a run after the current iteration), so
    the worker ignores both and ends when the learner closes the pipe."""
    ignore_stop_signals()
    world = BulletWorld(robot, num_robots, **kwargs)
    conn.send(("ready", world.read()))
    try:
        while True:
            deadline = time.perf_counter() + SPIN_S
            while not conn.poll() and time.perf_counter() < deadline:
                pass
            command, *args = conn.recv()
            if command == "step":
                conn.send(("ok", world.step(args[0], args[1])))
            elif command == "reset":
                conn.send(("ok", world.reset(args[0], args[1])))
            elif command == "read":
                conn.send(("ok", world.read()))
            elif command == "jacobians":
                conn.send(("ok", world.jacobians(*args)))
            elif command == "close":
                break
    except EOFError:
        pass
    finally:
        world.close()
        conn.close()


class ParallelWorld:
    """N robots split into ``workers`` contiguous blocks simulated concurrently.

    The first block lives in the calling process, every other block in a worker process of its own:
    a call sends the command to the workers, simulates the local block meanwhile, then gathers the
    replies in robot order. Waking a worker through a pipe costs about a millisecond on this
    machine; simulating a block locally hides that latency instead of waiting on it. The robots
    never interact, so the split changes nothing in the physics.
    """

    def __init__(self, robot: Robot, num_robots: int, workers: int, **kwargs) -> None:
        if not 1 <= workers <= num_robots:
            raise ValueError(f"workers must be between 1 and num_robots ({num_robots}), got {workers}")
        self.robot = robot
        self.num_robots = num_robots
        bounds = np.linspace(0, num_robots, workers + 1).round().astype(int)
        self.blocks = [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]
        ctx = mp.get_context("spawn")
        self._conns: list[Connection] = []
        self._procs = []
        for a, b in self.blocks[1:]:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(child, robot, b - a, kwargs), daemon=True)
            with stop_signals_blocked():
                proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        a, b = self.blocks[0]
        self._local = BulletWorld(robot, b - a, **kwargs)
        self._gather(self._local.read())

    def _replies(self) -> list:
        """Every worker's reply to the command just sent, in robot order."""
        replies = []
        for conn in self._conns:
            try:
                replies.append(conn.recv()[1])
            except EOFError:
                raise RuntimeError("a simulation worker process died") from None
        return replies

    def _gather(self, local: SimState) -> SimState:
        parts = [local, *self._replies()]
        return SimState(
            q=np.concatenate([p.q for p in parts]),
            q_dot=np.concatenate([p.q_dot for p in parts]),
            end_effector=np.concatenate([p.end_effector for p in parts]),
            end_effector_orientation=np.concatenate([p.end_effector_orientation for p in parts]),
            link_spheres=None if local.link_spheres is None else np.concatenate([p.link_spheres for p in parts]),
        )

    def step(self, q_dot_desired: np.ndarray, q_reference: np.ndarray | None = None) -> SimState:
        def part(a: int, b: int) -> np.ndarray | None:
            return None if q_reference is None else q_reference[a:b]

        for conn, (a, b) in zip(self._conns, self.blocks[1:]):
            conn.send(("step", q_dot_desired[a:b], part(a, b)))
        a, b = self.blocks[0]
        return self._gather(self._local.step(q_dot_desired[a:b], part(a, b)))

    def reset(self, ids: np.ndarray, q: np.ndarray) -> SimState:
        ids = np.asarray(ids, dtype=int)
        for conn, (a, b) in zip(self._conns, self.blocks[1:]):
            mask = (ids >= a) & (ids < b)
            conn.send(("reset", ids[mask] - a, q[mask]))
        a, b = self.blocks[0]
        mask = (ids >= a) & (ids < b)
        return self._gather(self._local.reset(ids[mask] - a, q[mask]))

    def read(self) -> SimState:
        for conn in self._conns:
            conn.send(("read",))
        return self._gather(self._local.read())

    def jacobians(self, q: np.ndarray, spheres: np.ndarray | None = None,
                  hand_points: np.ndarray | None = None) -> np.ndarray:
        """:meth:`BulletWorld.jacobians` of every robot, each block in its own process."""
        def rows(a: int, b: int) -> np.ndarray | None:
            return None if spheres is None else spheres[a:b]

        for conn, (a, b) in zip(self._conns, self.blocks[1:]):
            conn.send(("jacobians", q[a:b], rows(a, b), hand_points))
        a, b = self.blocks[0]
        return np.concatenate([self._local.jacobians(q[a:b], rows(a, b), hand_points), *self._replies()])

    def close(self) -> None:
        for conn in self._conns:
            try:
                conn.send(("close",))
                conn.close()
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()         # it ignores SIGTERM (see the worker loop)
        self._conns, self._procs = [], []
        self._local.close()


def make_world(robot: Robot, num_robots: int, workers: int, **kwargs) -> BulletWorld | ParallelWorld:
    """One in-process world for ``workers`` ≤ 1, otherwise ``workers`` concurrent blocks (the
    calling process simulates one of them)."""
    if workers <= 1:
        return BulletWorld(robot, num_robots, **kwargs)
    return ParallelWorld(robot, num_robots, min(workers, num_robots), **kwargs)
