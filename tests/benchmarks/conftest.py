"""The benchmarks' figures (``benchmark.extra_info``: ratios, rates, overheads, bytes) as a table at
the end of the session, after pytest-benchmark's table of seconds (``tox -e bench``)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

HEADLINES = {
    "ratio_env_over_bare": "env steps/s over a bare pybullet loop",
    "ratio_vector_over_vecenv": "Gymnasium vector form over the rsl-rl VecEnv (steps/s)",
    "single_arm_steps_per_s": "Gymnasium single-arm steps/s",
    "env_steps_per_s": "env steps/s",
    "bare_loop_steps_per_s": "bare pybullet loop steps/s",
    "training_env_steps_per_s": "training env-steps/s (PPO)",
    "steps_per_s_logging_off": "training steps/s, logging off",
    "steps_per_s_logging_on": "training steps/s, logging on",
    "slowdown": "training slowdown from logging",
    "bytes_per_robot_step": "bytes per robot-step",
    "trials_per_s": "protocol trials/s",
    "inside_log_cpu_us": "log() CPU per step (us)",
    "caller_process_cpu_us": "caller process CPU per step (us)",
    "writer_process_cpu_us": "writer process CPU per step (us)",
}
"""Figures shown first and under a readable name; the other ``extra_info`` entries follow as they are."""


def _value(value) -> str:
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def figure_rows(benchmarks) -> list[tuple[str, str, str]]:
    """(benchmark, figure, value) for every ``extra_info`` entry of every benchmark that ran,
    headline figures first."""
    rows = []
    for bench in benchmarks:
        info = dict(getattr(bench, "extra_info", {}) or {})
        keys = [k for k in HEADLINES if k in info] + sorted(k for k in info if k not in HEADLINES)
        rows += [(bench.name, HEADLINES.get(k, k), _value(info[k])) for k in keys]
    return rows


def format_table(rows: list[tuple[str, str, str]]) -> list[str]:
    """Aligned text lines of :func:`figure_rows`."""
    header = ("benchmark", "figure", "value")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(3)]
    def line(cells) -> str:
        return f"{cells[0]:<{widths[0]}}  {cells[1]:<{widths[1]}}  {cells[2]:>{widths[2]}}"

    return [line(header), line(["-" * w for w in widths]), *(line(r) for r in rows)]


@pytest.hookimpl(trylast=True)
def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    session = getattr(config, "_benchmarksession", None)
    rows = figure_rows(getattr(session, "benchmarks", []) or [])
    if not rows:
        return
    terminalreporter.write_sep("-", "benchmark figures (extra_info)")
    for text in format_table(rows):
        terminalreporter.write_line(text)
