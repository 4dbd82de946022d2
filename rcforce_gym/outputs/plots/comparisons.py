"""The learned agents against the baselines on the same episodes (the paired figure) and against the ceiling (the gap
figure): per scenario each configuration's estimate (%) with its 95 % interval, on a linear axis with even ticks.

An axis spans the estimates and their intervals up to a limit either side (a few agents sit hundreds of per cent
away, which would squeeze every other point into a corner); an estimate past the limit is drawn as an arrowhead at
the edge with its value written beside, and the figure says so (:data:`OFF_SCALE_NOTE`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import style_of

#: the upright scenarios of the paired figure, top to bottom
PAIRED_SCENARIOS = (
    "regulation",
    "tracking",
    "rated_regulation",
    "rated_tracking",
    "rated_randomized",
    "rated_randomized_ood",
    "rated_hardware",
    "rated_sensor_regulation",
    "rated_sensor_tracking",
)
#: the scenarios of the gap figure, top to bottom
GAP_SCENARIOS = (
    "regulation",
    "tracking",
    "rated_randomized",
    "rated_randomized_ood",
    "rated_hardware",
    "rated_sensor_regulation",
    "rated_sensor_tracking",
    "rated_regulation",
    "rated_tracking",
)
#: the paired figure's axis reaches at most this far either side of 0 (%): the learned agents' differences from
#: their baselines are tens of per cent, a from-scratch agent's from its servo's −97 %, a failed task's hundreds
PAIRED_LIMITS_PCT = (-50.0, 50.0)
#: the gap figure's axis (%): 100 is the ceiling, 0 the best classical baseline; below −300 % an agent is four times
#: the headroom worse than the baseline, and the adaptive anchor is hundreds of times
GAP_LIMITS_PCT = (-300.0, 150.0)
#: what an arrowhead at an axis' edge means, in each figure's title
OFF_SCALE_NOTE = "◀ ▶ at an edge: an estimate off the scale, its value beside"
#: the ticks: about this many, at 1, 2, 2.5 or 5 times a power of ten apart
TICKS = MaxNLocator(nbins=8, steps=[1, 2, 2.5, 5, 10])


def even_axis(ax, values, limits: tuple[float, float]) -> tuple[float, float]:
    """Set ``ax``'s x axis to even ticks over ``values`` (the estimates and their interval ends, %) cut at ``limits``
    (and holding 0); returns the axis' ends."""
    finite = [float(v) for v in values if v is not None and np.isfinite(v)]
    low = max(min([0.0, *finite]), limits[0])
    high = min(max([0.0, *finite]), limits[1])
    ticks = TICKS.tick_values(low, high)
    ends = float(ticks[0]), float(ticks[-1])
    ax.set_xlim(*ends)
    ax.set_xticks(ticks, [f"{v:+g} %" if v else "0" for v in ticks], fontsize=7.5)
    return ends


def draw_estimate(ax, y: float, estimate: float, interval, color, ends: tuple[float, float], gid: str) -> bool:
    """One estimate (%) at height ``y`` with its interval (low, high, or None), its dot at the estimate; past the
    axis' ``ends`` an arrowhead at the edge with its value written beside (the interval cut at the edges).  Returns
    whether it was off the scale."""
    low_end, high_end = ends
    if interval is not None:
        low, high = (min(max(v, low_end), high_end) for v in interval)
        if high > low:  # none where the whole interval is past one edge
            ax.plot([low, high], [y, y], color=color, lw=1.6, solid_capstyle="butt")
    if low_end <= estimate <= high_end:
        ax.plot(estimate, y, "o", color=color, ms=4.5, gid=gid)
        return False
    left = estimate < low_end
    edge = low_end if left else high_end
    ax.plot(edge, y, "<" if left else ">", color=color, ms=7, mec="k", mew=0.5, gid=gid, clip_on=False, zorder=3)
    ax.annotate(f"{estimate:+.0f} %", (edge, y), xytext=(7 if left else -7, 0), textcoords="offset points",
                ha="left" if left else "right", va="center", fontsize=7, color=color,
                bbox=dict(fc="white", ec="none", alpha=0.85, pad=0.4))  # fmt: skip
    return True


def _line_label(ax, x: float, text: str, left: bool = False) -> None:
    """A vertical reference line at ``x`` with ``text`` along its foot, inside the axes (on its ``left``, where the
    line is the axis' right edge)."""
    ax.axvline(x, color="k", lw=0.8, ls="-" if x == 0 else ":")
    ax.text(x, 0.0, f" {text}", transform=ax.get_xaxis_transform(), rotation=90, ha="right" if left else "left",
            va="bottom", fontsize=7, color="0.3")  # fmt: skip


def _draw_paired_panel(ax, baseline: str, configs, scenarios, cell, handles) -> bool:
    """One baseline's panel of the paired figure: each configuration's relative difference and interval per
    scenario (its marker into ``handles``), a note where no pair had a common contact; whether a point was off the
    scale."""
    entries = [p for p in cell.values() if p["baseline"] == baseline and p["relative_difference"] is not None]
    values = [100.0 * p[k] for p in entries for k in ("relative_difference", "ci_low", "ci_high") if p[k] is not None]
    ends = even_axis(ax, values, PAIRED_LIMITS_PCT)
    step = 0.8 / len(configs)
    off = False
    for ci, config in enumerate(configs):
        color = style_of(config, configs)["color"]
        for si, scenario in enumerate(scenarios):
            p = cell.get((config, baseline, scenario))
            if p is None or p["relative_difference"] is None:
                continue
            y = si + (ci - (len(configs) - 1) / 2) * step
            interval = None if p["ci_low"] is None else (100.0 * p["ci_low"], 100.0 * p["ci_high"])
            off |= draw_estimate(ax, y, 100.0 * p["relative_difference"], interval, color, ends, config)
            handles.setdefault(config, Line2D([], [], color=color, marker="o", ls="", ms=4.5))
    for si, scenario in enumerate(scenarios):
        entries = [cell[c, baseline, scenario] for c in configs if (c, baseline, scenario) in cell]
        if entries and all(p["relative_difference"] is None for p in entries):
            ax.text(0.0, si, f"no common contact with {baseline.replace('_', ' ')}", ha="center", va="center",
                    fontsize=7, color="0.4")  # fmt: skip
    _line_label(ax, 0.0, "as the baseline")
    ax.set(title=f"against {baseline.replace('_', ' ')}", xlabel="RMS force error, learned against baseline (%)")
    ax.grid(alpha=0.3, axis="x")
    return off


def paired_figure(paired: list[dict[str, Any]]):
    """Each learned configuration against each paired role (the best classical baseline of the scenario, its own
    base law) on the same episodes: the relative difference of the mean headline error with its paired 95 %
    interval, per scenario (:func:`rcforce_gym.measurement.statistics.paired_comparisons`), on even ticks within
    :data:`PAIRED_LIMITS_PCT`; None when nothing upright was paired."""
    paired = [{**p, "baseline": p.get("role", p["baseline"])} for p in paired]
    baselines = list(dict.fromkeys(p["baseline"] for p in paired))
    scenarios = [s for s in PAIRED_SCENARIOS if any(p["scenario"] == s for p in paired)]
    if not baselines or not scenarios:
        return None
    configs = sorted({p["configuration"] for p in paired})
    cell = {(p["configuration"], p["baseline"], p["scenario"]): p for p in paired}
    ncols = min(2, len(baselines))
    nrows = -(-len(baselines) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.2 * ncols, (0.55 * len(scenarios) + 1.6) * nrows + 0.8),
                             sharey=True, layout="constrained", squeeze=False)  # fmt: skip
    for ax in axes.flat[len(baselines) :]:
        ax.set_visible(False)
    handles: dict[str, Any] = {}
    off = False
    for ax, baseline in zip(axes.flat, baselines):
        off |= _draw_paired_panel(ax, baseline, configs, scenarios, cell, handles)
    for row in axes:
        row[0].set_yticks(range(len(scenarios)), [s.replace("_", " ") for s in scenarios], fontsize=8)
    axes[0, 0].invert_yaxis()
    labels = [c for c in configs if c in handles]
    fig.legend([handles[c] for c in labels], labels, fontsize=8, loc="outside lower center", ncol=max(1, len(labels)))
    fig.suptitle(
        "Learned against analytic on the same episodes: below 0 the learned error is lower "
        "(95 % interval over seeds and walls)" + (f"\n{OFF_SCALE_NOTE}" if off else ""),
        fontsize=10,
    )
    return fig


def plot_paired(paired: list[dict[str, Any]], out: Path) -> Path | None:
    """:func:`paired_figure` into ``out/paired.png`` (None when nothing was paired)."""
    fig = paired_figure(paired)
    return None if fig is None else common.save(fig, out, "paired.png")


def gap_figure(gaps: list[dict[str, Any]]):
    """The fraction of the headroom from the best classical baseline to the ceiling that each configuration
    closes, per scenario, with its paired 95 % interval (:func:`rcforce_gym.measurement.statistics.gap_closed`), on
    even ticks within :data:`GAP_LIMITS_PCT`; None without one."""
    entries = [g for g in gaps if g["fraction"] is not None and g["scenario"] in GAP_SCENARIOS]
    if not entries:
        return None
    scenarios = [s for s in GAP_SCENARIOS if any(g["scenario"] == s for g in entries)]
    configs = list(dict.fromkeys(g["configuration"] for g in entries))
    cell = {(g["configuration"], g["scenario"]): g for g in entries}
    fig, ax = plt.subplots(figsize=(8.5, 0.6 * len(scenarios) + 2.2), layout="constrained")
    values = [100.0 * g[k] for g in entries for k in ("fraction", "ci_low", "ci_high") if g[k] is not None]
    ends = even_axis(ax, [*values, 100.0], GAP_LIMITS_PCT)
    step = 0.8 / len(configs)
    handles: dict[str, Any] = {}
    off = False
    for ci, config in enumerate(configs):
        color = style_of(config, configs)["color"]
        for si, scenario in enumerate(scenarios):
            g = cell.get((config, scenario))
            if g is None:
                continue
            y = si + (ci - (len(configs) - 1) / 2) * step
            interval = None if g["ci_low"] is None else (100.0 * g["ci_low"], 100.0 * g["ci_high"])
            off |= draw_estimate(ax, y, 100.0 * g["fraction"], interval, color, ends, config)
            handles.setdefault(config, Line2D([], [], color=color, marker="o", ls="", ms=4.5))
    for si, scenario in enumerate(scenarios):
        g = next(g for g in entries if g["scenario"] == scenario)
        ax.text(1.01, si, f"{g['reference_mean']:.3g} → {g['ceiling_mean']:.3g} N", transform=ax.get_yaxis_transform(),
                va="center", fontsize=7, color="0.3")  # fmt: skip
    _line_label(ax, 0.0, "the best classical baseline")
    _line_label(ax, 100.0, "the ceiling", left=ends[1] <= 100.0)
    ax.set_yticks(range(len(scenarios)), [s.replace("_", " ") for s in scenarios], fontsize=8)
    ax.set_ylim(len(scenarios) - 0.5, -0.5)
    note = f"\n{OFF_SCALE_NOTE}" if off else ""
    ax.set(xlabel="headroom closed (%): 0 = the best classical baseline, 100 = the ceiling",
           title="The headroom from the best classical baseline to the ceiling, and who closes it\n"
           f"(95 % interval over seeds and episodes; right: the two ends' errors){note}")  # fmt: skip
    fig.legend(handles.values(), handles.keys(), fontsize=8, loc="outside lower center", ncol=min(4, len(handles)))
    ax.grid(alpha=0.3, axis="x")
    return fig


def plot_gap(gaps: list[dict[str, Any]], out: Path) -> Path | None:
    """:func:`gap_figure` into ``out/gap.png`` (None when no fraction was defined)."""
    fig = gap_figure(gaps)
    return None if fig is None else common.save(fig, out, "gap.png")
