"""What a benchmark run writes: the run's document (metrics.json), metrics.csv, summary.md (its sections:
:mod:`rcforce_gym.outputs.markdown`) and the budget of its time (budget.json)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from rcforce_gym.ceiling.cache import headroom
from rcforce_gym.measurement.claims import paper_claims
from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES, ROW_KEYS
from rcforce_gym.measurement.statistics import (
    aggregates,
    configuration_of,
    configurations,
    gap_closed,
    paired_comparisons,
    terminated_cells,
)
from rcforce_gym.outputs.markdown import markdown_report
from rcforce_gym.outputs.text import learned_policies
from rcforce_gym.protocol.scenarios import PAPER_GROUPS

#: the files every run writes (the figures beside them are drawn by :mod:`rcforce_gym.outputs.plots`)
RESULT_FILES = ("metrics.json", "metrics.csv", "summary.md")


def _json_value(value):
    """``value`` as JSON takes it: a NaN or infinity as None (null), a NumPy scalar as a Python number."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (np.floating, np.integer)):
        return _json_value(value.item())
    return value


def summary(rows: list[dict[str, Any]], config: dict[str, Any]) -> dict[str, Any]:
    """The JSON document of a benchmark run (no NaN anywhere)."""
    episodes = [{k: _json_value(v) for k, v in r.items() if k != "record"} for r in rows]
    ran = {configuration_of(e["policy"]) for e in episodes}
    learned = [c for c in dict.fromkeys(configuration_of(p["name"]) for p in learned_policies(config)) if c in ran]
    # the references and the pairs are the rated benchmark's, on its headline
    rated = [e for e in episodes if e["group"] not in PAPER_GROUPS]
    return {
        "config": config,
        "metric_names": list(METRIC_NAMES),
        "episodes": episodes,
        "aggregates": aggregates(episodes),
        "configurations": configurations(episodes),
        "paired_comparisons": paired_comparisons(rated, learned, metric=HEADLINE),
        "gap_closed": gap_closed(rated, learned, metric=HEADLINE),
        "ceiling_headroom": headroom(rated),
        "terminated_cells": terminated_cells(episodes, PAPER_GROUPS),
        "paper_claims": paper_claims(rows),
    }


def _cell(v):
    return "" if v is None else v


def write_outputs(doc: dict[str, Any], out: Path) -> None:
    """metrics.json (the whole document), metrics.csv (one row per episode, per seed (its mean
    over episodes) and per configuration (mean over seeds, interval bounds, median)) and
    summary.md (:func:`markdown_report`)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False))
    (out / "summary.md").write_text(markdown_report(doc))
    # metrics.csv's columns: the row schema with each row's configuration first and its episode count after its seed
    after_seed = ROW_KEYS.index("seed") + 1
    cols = ["configuration", *ROW_KEYS[:after_seed], "episodes", *ROW_KEYS[after_seed:]]
    with open(out / "metrics.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["row", *cols], extrasaction="ignore")
        w.writeheader()
        for e in doc["episodes"]:
            w.writerow(
                {
                    "row": "episode",
                    "configuration": configuration_of(e["policy"]),
                    "episodes": 1,
                    **{k: _cell(e.get(k)) for k in cols if k not in ("configuration", "episodes")},
                }
            )
        for a in doc["aggregates"]:
            w.writerow(
                {
                    "row": "seed_mean",
                    "configuration": configuration_of(a["policy"]),
                    "policy": a["policy"],
                    "env_id": _cell(a.get("env_id")),
                    "scenario": a["scenario"],
                    "episodes": a["episodes"],
                    **{m: _cell(a["metrics"][m]["mean"]) for m in METRIC_NAMES},
                }
            )
        for c in doc["configurations"]:
            for stat in ("mean", "ci_low", "ci_high", "median"):
                w.writerow(
                    {
                        "row": f"configuration_{stat}",
                        "configuration": c["configuration"],
                        "env_id": _cell(c.get("env_id")),
                        "scenario": c["scenario"],
                        "group": c["group"],
                        "episodes": c["n_episodes"],
                        **{m: _cell(c["metrics"][m][stat]) for m in METRIC_NAMES},
                    }
                )


def budget_report(fixed: float, rollouts: float, budget: Any, reports: float, figures: float,
                  workers: int = 1) -> dict[str, Any]:  # fmt: skip
    """Where a run's time went (s): the fixed cost (imports, loading the agents), the rollouts (wall time)
    and their work split into MuJoCo's stepping, the policies, the rest of the core's control steps,
    recording and metrics (summed over the ``workers`` processes that ran them side by side), the reports
    and the figures; with MuJoCo's share of that work and the control steps per wall second."""
    parts = {"mujoco_s": budget.mujoco, "policies_s": budget.policies, "core_s": budget.core,
             "recording_s": budget.recording, "metrics_s": budget.metrics, "batch_setup_s": budget.setup}  # fmt: skip
    work = sum(parts.values())
    return {
        "fixed_s": fixed,
        "rollouts_s": rollouts,
        "workers": workers,
        **parts,
        "rollouts_other_s": max(0.0, rollouts - work) if workers == 1 else None,
        "reports_s": reports,
        "figures_s": figures,
        "total_s": fixed + rollouts + reports + figures,
        "mujoco_share_of_rollouts": budget.mujoco / work if work > 0 else None,
        "control_steps": budget.control_steps,
        "control_steps_per_s": budget.control_steps / rollouts if rollouts > 0 else None,
    }
