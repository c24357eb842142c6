"""The curriculum plot (the paper's Fig. 3) from a run's ``curriculum_eval.csv``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from bench.io import atomic_path


def plot_curriculum(evals: pd.DataFrame, switches: list[dict], suite, path: Path) -> None:
    """Mean evaluation error on every region against training steps, with the region switches."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for region, rows in evals.groupby("eval_region"):
        ax.plot(rows["env_steps"] / 1e6, rows["mean_error_cm"], marker=".", label=f"evaluated on R{region}")
    for switch in switches:
        ax.axvline(switch["env_steps"] / 1e6, color="grey", linestyle=":", linewidth=1)
    ax.axhline(suite.curriculum.threshold_cm, color="black", linestyle="--", linewidth=1, label="threshold")
    ax.set_yscale("log")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("mean final error (cm)")
    ax.set_title(f"{suite.name}: curriculum progress (dotted: region switches)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
