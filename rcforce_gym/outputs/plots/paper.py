"""The paper's figures on the ideal arm: the tip's paths (Figs. 2 and 4), the contact force of regulation and
tracking (Figs. 3, 5 and 6, drawn by :mod:`~rcforce_gym.outputs.plots.force`) and the sensitivity to the
stiffness estimate (Fig. 7)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import (
    LEGEND_INSIDE_MAX,
    also_label,
    labelled_once,
    mark_end,
    outside_legend,
    policy_order,
    records_of,
    seed_counts,
    shared_laws_of,
    style_of,
    terminated_over_tasks,
    tidy,
)
from rcforce_gym.outputs.plots.force import plot_force
from rcforce_gym.policies.registry import configuration_of


def paths_figure(rows, wall_position: float = 1.2):
    """Figs. 2 and 4: the tip's path in the plane, regulation and tracking (a configuration's seeds share
    a colour and one legend entry; a base law whose every row an earlier configuration's equals is drawn as
    that one, named in its entry)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True, layout="constrained")
    order = policy_order(rows)
    handles: dict[str, Any] = {}
    recorded = [r for r in rows if r["scenario"] in ("regulation", "tracking") and "record" in r]
    shared = shared_laws_of(recorded)
    also = {c: [a for a, of in shared.items() if of == c] for c in set(shared.values())}
    scenarios = {s: {p: rec for p, rec in records_of(rows, s).items() if configuration_of(p) not in shared}
                 for s in ("regulation", "tracking")}  # fmt: skip
    # a configuration's entry counts its terminated episodes over both panels (one entry, whatever each ended)
    counts = {c: max(k.get(c, 0) for k in map(seed_counts, scenarios.values())) for c in map(configuration_of, order)}
    episodes = seed_counts(p for recs in scenarios.values() for p in recs)
    ended = seed_counts(p for recs in scenarios.values() for p, rec in recs.items() if rec.get("terminated"))
    tasks = {c: sum(any(configuration_of(p) == c for p in recs) for recs in scenarios.values()) for c in counts}
    seen: set[str] = set()
    for ax, recs, title in zip(axes, scenarios.values(), ("Regulation (Fig. 2)", "Tracking (Fig. 4)")):
        for policy, rec in recs.items():
            st = labelled_once(policy, order, counts, seen)
            config = configuration_of(policy)
            if st["label"] is not None:
                st["label"] = also_label(st["label"], config, also)
                st["label"] += terminated_over_tasks(ended.get(config, 0), episodes[config], tasks[config])
            (line,) = ax.plot(rec["position"][:, 0], rec["position"][:, 1], gid=config, **st)
            mark_end(ax, rec, rec["position"][:, 0], rec["position"][:, 1], st["color"])
            if st["label"] is not None:
                handles.setdefault(st["label"], line)
        if recs:
            ref = next(iter(recs.values()))["position_desired"]
            handles.setdefault("reference", ax.plot(ref[:, 0], ref[:, 1], "k+", ms=9, mew=1.5,
                                                    markevery=max(1, len(ref) // 40))[0])  # fmt: skip
            start = next(iter(recs.values()))["position"][0]
            handles.setdefault("start", ax.plot(*start, "ko", ms=5)[0])
        wall = ax.axvline(wall_position, color="saddlebrown", lw=3, alpha=0.6)
        handles.setdefault(f"wall x0 = {wall_position} m", wall)
        ax.set(title=title, xlabel="x (m)", xlim=(0.95, 1.6))
        tidy(ax)
    axes[0].set_ylabel("y (m)")
    outside_legend(fig, list(handles.values()), list(handles), fontsize=8)
    return fig


def plot_paths(rows, out: Path, wall_position: float = 1.2) -> Path:
    """Figs. 2 and 4 into ``out/path.png``."""
    return common.save(paths_figure(rows, wall_position), out, "path.png")


def plot_regulation_force(rows, out: Path, policies: Sequence[str] | None = None) -> Path | None:
    """Fig. 3: the contact force in regulation (every configuration, or ``policies``)."""
    return plot_force(rows, out, "regulation", "regulation_force.png", policies)


def plot_tracking_force(rows, out: Path, policies: Sequence[str] | None = None) -> Path | None:
    """Figs. 5 and 6: force tracking (every configuration, or ``policies``)."""
    return plot_force(rows, out, "tracking", "tracking_force.png", policies)


def sensitivity_figure(rows, policy: str = "reaction_compensation"):
    """Fig. 7: the policy's normal force for erroneous K̂e, magnified on the transient after contact."""
    sens = sorted(
        (r for r in rows if r["group"] == "sensitivity" and r["policy"] == policy and "record" in r),
        key=lambda r: r["stiffness_estimate"],
    )
    nominal = records_of(rows, "regulation").get(policy)
    fig, ax = plt.subplots(figsize=(9.5, 4.6), layout="constrained")
    cmap = plt.get_cmap("coolwarm")
    tc = None
    for r in sens:
        err = r["stiffness_estimate"] / 150.0 - 1.0
        rec = r["record"]
        # the colour runs blue (underestimate) to red (overestimate); small errors get thick dashes
        style = dict(ls="--", lw=2.2) if abs(err) < 0.15 else dict(ls="-", lw=1.4)
        ax.plot(
            rec["time"],
            rec["force"],
            color=cmap(0.5 + 0.5 * np.sign(err) * (0.35 + abs(err))),
            **style,
            label=f"K̂e {100 * err:+.0f} % ({r['stiffness_estimate']:g} N/m)",
        )
        tc = r["contact_time_s"] if tc is None else tc
    if nominal is not None:
        ax.plot(nominal["time"], nominal["force"], color="k", lw=2.0, label="exact K̂e (150 N/m)")
        fd = float(np.max(nominal["force_desired"]))
        ax.axhline(fd, color="k", lw=0.8, ls=":", label=f"desired force fd = {fd:g} N")
        ax.set_ylim(0.7 * fd, 1.3 * fd)
    if tc is not None:
        ax.set_xlim(tc, tc + 0.3)
    name = style_of(policy, [policy])["label"].split(" (")[0]  # a baseline's label, else the policy's name
    ax.set(
        title=f"Sensitivity of {name} to its stiffness estimate (Fig. 7), 0.3 s after contact",
        xlabel="time (s)",
        ylabel="normal force f (N)",
    )
    tidy(ax)
    handles, labels = ax.get_legend_handles_labels()
    if len(labels) > LEGEND_INSIDE_MAX:
        outside_legend(fig, handles, labels, fontsize=8.5)
    elif labels:
        ax.legend(fontsize=8.5)
    return fig


def plot_sensitivity(rows, out: Path, policy: str = "reaction_compensation") -> Path:
    """Fig. 7 into ``out/sensitivity.png``."""
    return common.save(sensitivity_figure(rows, policy), out, "sensitivity.png")
