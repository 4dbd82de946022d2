"""The training curves of the agents' run folders: the validation error and return against env steps."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from rcforce_gym.measurement.statistics import TERMINATED_RMS
from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import LEARNED_COLORS
from rcforce_gym.policies.registry import configuration_of


def _read_curves(run_dirs) -> tuple[dict[str, list[tuple[str, np.ndarray]]], dict[str, dict[str, float] | None]]:
    """Each configuration's seeds' curves, (name, rows of (timesteps, score (N), episode return)) from each run
    folder's curve.csv, and its agent.json's ``validation_baselines`` (the first seed's; None without)."""
    curves: dict[str, list[tuple[str, np.ndarray]]] = {}
    recorded: dict[str, dict[str, float] | None] = {}
    for run in map(Path, run_dirs):
        if not (run / "curve.csv").exists():
            continue
        with open(run / "curve.csv") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            continue
        meta = json.loads((run / "agent.json").read_text()) if (run / "agent.json").exists() else {}
        name = meta.get("name", run.name)
        data = np.array([[float(r["timesteps"]), float(r["score"]), float(r["episode_return"])] for r in rows])
        curves.setdefault(configuration_of(name), []).append((name, data))
        recorded.setdefault(configuration_of(name), meta.get("validation_baselines"))
    return curves, recorded


def training_figure(run_dirs, references: bool = True):
    """Per configuration: validation RMS force error and return against env steps, each seed a thin
    line, the mean over seeds bold (on a common step grid).  From each run folder's curve.csv.
    With ``references`` the analytic baselines' scores on the same validation episodes are drawn
    as horizontal lines: agent.json's ``validation_baselines`` (train.py records them), else
    nothing for a run without them.  None when no run folder has a curve."""
    curves, recorded = _read_curves(run_dirs)
    if not curves:
        return None
    # the baselines on each configuration's validation episodes, as train.py recorded them beside the curve
    scores = {config: recorded[config] for config in curves if references and recorded[config] is not None}
    fig, axes = plt.subplots(len(curves), 2, figsize=(11, 3.2 * len(curves) + 0.6), squeeze=False, layout="constrained")
    for row, (config, seeds) in zip(axes, sorted(curves.items())):
        # one colour per configuration, in their sorted order (every run folder here is a learned agent's)
        color = LEARNED_COLORS[sorted(curves).index(config) % len(LEARNED_COLORS)]
        end = min(d[-1, 0] for _, d in seeds)
        grid = np.linspace(0.0, end, 60)
        for ax, col, label in ((row[0], 1, "validation RMS force error (N)"), (row[1], 2, "validation return")):
            for name, d in seeds:
                ax.plot(d[:, 0], d[:, col], color=color, lw=0.8, alpha=0.5)
            mean = np.mean([np.interp(grid, d[:, 0], d[:, col]) for _, d in seeds], axis=0)
            ax.plot(grid, mean, color=color, lw=2.4, label=f"{config}: mean of {len(seeds)} seeds")
            ax.set(xlabel="env steps", ylabel=label)
            ax.grid(alpha=0.3)
        for (baseline, score), style in zip(sorted(scores.get(config, {}).items()), ("--", ":", "-.")):
            row[0].axhline(score, color="0.3", ls=style, lw=1.2, label=f"{baseline} (same episodes)")
        row[0].set_yscale("log")
        row[0].legend(fontsize=8, loc="best")  # three entries at most: inside, where the curves are not
        row[0].set_title(f"{config} (thin: each seed)")
    fig.suptitle(
        "Training curves: the benchmark's metrics on validation seeds of every condition\n"
        f"(a terminated episode counts as {TERMINATED_RMS:g} N)"
    )
    return fig


def plot_training_curves(run_dirs, out: Path, references: bool = True) -> Path | None:
    """:func:`training_figure` into ``out/training_curves.png`` (None when no run folder has a curve)."""
    fig = training_figure(run_dirs, references)
    return None if fig is None else common.save(fig, out, "training_curves.png")
