"""The rated benchmark's figures: the randomized dot plot, the tilted wall, and the learned agents against the
baselines on the same episodes (the paired figure) and against the ceiling (the gap figure).  The rated arm's
regulation and tracking force figures are :func:`~rcforce_gym.outputs.plots.force.force_figure`'s.

Which scenario and group names they know: the evaluation's (:func:`rcforce_gym.protocol.scenarios.
benchmark_scenarios`: the paper's ``regulation``, ``tracking`` and ``sensitivity_*`` on the ideal arm, every
other one ``rated_*``).  The ideal arm's old randomized, torque-limited, sensor and tilted names are dropped:
the evaluation no longer runs them, and train.py's comparison reaches no figure (``compare_with_baselines``
runs one scenario named "training_scenario" into evaluation.json; the validation runs CONDITIONS' names,
"regulation" ... "randomized_hardware", into curve.csv).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.legend_handler import HandlerTuple
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import (
    BAND_NOTE,
    THIN_LINE,
    draw_configuration,
    episode_rows,
    legend_below,
    mark_end,
    median_entries,
    median_label,
    median_line_kw,
    on_grid,
    policy_order,
    quorum_curves,
    style_of,
    terminated_over_tasks,
    tidy,
)
from rcforce_gym.policies.registry import configuration_of
from rcforce_gym.tasks import NOMINAL_WALL_POINT

#: the randomized splits, in the order the randomized figure draws them (those present in the rows)
RANDOMIZED_GROUPS = ("rated_randomized", "rated_randomized_ood", "rated_hardware")
#: the randomized figure's panel titles (a group not named here is titled by its name)
GROUP_TITLES = {
    "rated_randomized": "rated arm: held-out walls",
    "rated_randomized_ood": "rated arm: out of the training range",
    "rated_hardware": "rated arm: hardware drawn",
}
#: axis labels of the metrics the randomized figure is drawn for; another metric gets its name with its unit
METRIC_LABELS = {
    "rms_force_error_N": "RMS force error (N)",
    "rms_error_after_contact_N": "RMS force error after contact (N)",
    "overshoot_pct": "overshoot (%)",
    "peak_force_N": "peak force (N)",
}
UNIT_SUFFIXES = {"_N": "N", "_pct": "%", "_s": "s", "_m": "m", "_Nm": "N m", "_N2m2s": "N² m² s"}
#: the tilted groups, each the prefix of its scenarios' names ("rated_tilted_regulation_+0.4") and its figure's
#: file: the rated arm's (the ideal arm's "tilted" group is no longer evaluated)
TILTED_GROUPS = ("rated_tilted",)
#: the height (in) of a tilted figure above its legend's rows (and its title)
TILTED_PANELS_HEIGHT = 6.9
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


def metric_label(metric: str) -> str:
    """An axis label for a metric: METRIC_LABELS', else its name with the unit its suffix names
    ("settling_time_s" → "settling time (s)")."""
    if metric in METRIC_LABELS:
        return METRIC_LABELS[metric]
    for suffix, unit in sorted(UNIT_SUFFIXES.items(), key=lambda kv: -len(kv[0])):
        if metric.endswith(suffix):
            return f"{metric[: -len(suffix)].replace('_', ' ')} ({unit})"
    return metric.replace("_", " ")


def _randomized_panel(rows, group: str, metric: str):
    """One randomized panel's content: its configurations ranked (the fewest terminated episodes, then the lowest
    mean ``metric``), each one's per-seed means, its note on terminated episodes, and the episodes per seed."""
    seeds: dict[str, dict[str, list[float]]] = {}
    ended: dict[str, int] = {}
    total: dict[str, int] = {}
    for r in rows:
        if r["group"] != group:
            continue
        config = configuration_of(r["policy"])
        ended[config] = ended.get(config, 0) + bool(r.get("terminated"))
        total[config] = total.get(config, 0) + 1
        if r.get(metric) is not None:
            seeds.setdefault(config, {}).setdefault(r["policy"], []).append(float(r[metric]))
    means = {c: [float(np.mean(v)) for v in by_seed.values()] for c, by_seed in seeds.items()}
    # a terminated episode is a failure: fewer terminations rank first, then the lower mean
    ranked = sorted(means, key=lambda c: (ended.get(c, 0) / total[c], float(np.mean(means[c])), c))
    episodes = max((len(v) for by_seed in seeds.values() for v in by_seed.values()), default=0)
    notes = {c: f"  ({ended[c]} of {total[c]} terminated)" if ended.get(c) else "" for c in ranked}
    return group, ranked, means, notes, episodes


def _log_scale_if_wide(ax, values) -> None:
    """A log x axis where the values span more than a factor of 20 (position only's hundreds beside the others'
    tenths), ticked at 1, 2, 5 per decade, written plainly: a range under a decade still gets a few, and
    matplotlib's own minor labels (2×10⁰, 3×10⁰, ...) run into each other."""
    positive = [v for v in values if v > 0]
    if positive and len(positive) == len(values) and max(positive) > 20.0 * min(positive):
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())


def randomized_figure(rows, metric: str = "rms_force_error_N"):
    """The randomized benchmark as a dot plot, one panel per group of RANDOMIZED_GROUPS present: one row per
    configuration, best (the fewest terminated episodes, then the lowest mean ``metric``) at the top; each
    seed's mean over the episodes a small
    ring, the configuration's mean over its seeds a large dot.  Episodes whose ``metric`` is None (no
    contact sensed) are left out; a row names how many of its episodes terminated.  None when no group ran."""
    groups = [g for g in RANDOMIZED_GROUPS if any(r["group"] == g for r in rows)]
    if not groups:
        return None
    order = policy_order(rows)
    panels = [_randomized_panel(rows, group, metric) for group in groups]
    rows_max = max(len(p[1]) for p in panels)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.3 * len(groups) + 0.4, 0.3 * rows_max + 1.9),
                             layout="constrained", squeeze=False)  # fmt: skip
    for ax, (group, ranked, means, notes, episodes) in zip(axes[0], panels):
        values = [v for c in ranked for v in means[c]]
        for y, config in enumerate(ranked):
            color = style_of(config, order)["color"]
            seed_means = means[config]
            if len(seed_means) > 1:
                ax.plot([min(seed_means), max(seed_means)], [y, y], color=color, lw=1.0, alpha=0.5)
                ax.plot(seed_means, np.full(len(seed_means), y), "o", mfc="none", mec=color, ms=5, mew=1.2)
            ax.plot(float(np.mean(seed_means)), y, "o", color=color, mec="k", mew=0.6, ms=8.5)
        ax.set_yticks(range(len(ranked)), [c + notes[c] for c in ranked], fontsize=8.5)
        ax.set_ylim(max(len(ranked), 1) - 0.5, -0.5)  # the best at the top (a panel with no metric keeps one row)
        _log_scale_if_wide(ax, values)
        ax.set_xlabel(metric_label(metric) + (", log scale" if ax.get_xscale() == "log" else ""), fontsize=9.5)
        per_seed = f"{episodes} episode{'s' if episodes != 1 else ''} per seed"
        ax.set_title(f"{GROUP_TITLES.get(group, group)}\n{group}, {per_seed}", fontsize=9.5)
        tidy(ax)
        ax.grid(alpha=0.3, axis="x", which="both")
        ax.grid(False, axis="y")
    fig.suptitle(
        "Randomized benchmark, every policy keeping K̂e = 150 N/m: large dot the configuration's mean "
        "over seeds, rings each seed's mean",
        fontsize=11,
    )
    return fig


def plot_randomized(rows, out: Path, metric: str = "rms_force_error_N") -> Path | None:
    """:func:`randomized_figure` into ``out/randomized.png`` (None when no randomized group ran)."""
    fig = randomized_figure(rows, metric)
    return None if fig is None else common.save(fig, out, "randomized.png")


def _tilted_tasks(rows, angle: float, group: str) -> dict[str, list[dict[str, Any]]]:
    """The recorded episode's rows of each task of ``group`` at ``angle`` that ran more than position only."""
    ran = {task: episode_rows(rows, f"{group}_{task}_{angle:+.1f}") for task in ("regulation", "tracking")}
    return {task: every for task, every in ran.items() if any(r["policy"] != "position_only" for r in every)}


def _tilted_members(ran) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Configuration -> task -> its rows, position only left out (its 45 N is off the force axis)."""
    members: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for task, every in ran.items():
        for r in every:
            if r["policy"] != "position_only":
                members.setdefault(configuration_of(r["policy"]), {}).setdefault(task, []).append(r)
    return members


def _draw_tilted_configuration(path_ax, force_ax, grid: np.ndarray, config: str, seeds, order) -> int:
    """One configuration's force (median, band, thin seeds) and path (the median of its seeds' x and of their y
    at each instant, on the force's rule) on one task; returns how many of its seeds ran on thin."""
    line_kw = median_line_kw(seeds[0]["policy"], config, order)
    color = line_kw["color"]
    k = len(seeds)
    recs = [r["record"] for r in seeds]
    names = [r["policy"] for r in seeds]
    force = np.array([on_grid(grid, rec["time"], rec["force"]) for rec in recs])
    thin = draw_configuration(force_ax, grid, force, k, line_kw, names)
    xs, ys = (np.array([on_grid(grid, rec["time"], rec["position"][:, j]) for rec in recs]) for j in (0, 1))
    (mx, *_, thin_x), (my, *_, thin_y) = quorum_curves(xs, k), quorum_curves(ys, k)
    path_ax.plot(mx, my, **line_kw)
    for i in thin_x:
        path_ax.plot(thin_x[i], thin_y[i], color=color, gid=names[i], **THIN_LINE)
    for rec in recs:
        mark_end(path_ax, rec, rec["position"][:, 0], rec["position"][:, 1], color)
        mark_end(force_ax, rec, rec["time"], rec["force"], color)
    return len(thin)


def _draw_tilted_task(path_ax, force_ax, task: str, every, members, order, ran_on, head) -> None:
    """One task's column: each configuration (its seeds that ran on counted into ``ran_on``), the references of
    the task's longest record (position only's, where it ran: a terminated one's end early; into ``head``)."""
    records = [r["record"] for by_task in members.values() for r in by_task.get(task, [])]
    if not records:
        return
    dt = float(np.median(np.diff(records[0]["time"])))
    grid = np.arange(0.0, max(float(rec["time"][-1]) for rec in records) + 0.5 * dt, dt)
    for config, by_task in members.items():
        if by_task.get(task):
            thin = _draw_tilted_configuration(path_ax, force_ax, grid, config, by_task[task], order)
            ran_on.setdefault(config, {})[task] = thin
    ref = max((r["record"] for r in every), key=lambda rec: float(rec["time"][-1]))
    marks = path_ax.plot(ref["position_desired"][:, 0], ref["position_desired"][:, 1], "k+", ms=8,
                         markevery=max(1, len(ref["time"]) // 30))[0]  # fmt: skip
    head.setdefault("reference", marks)
    desired = force_ax.plot(ref["time"], ref["force_desired"], color="k", lw=0.8, alpha=0.7)[0]
    head.setdefault("desired normal force", desired)
    path_ax.set(title=f"{task}: tip path", xlabel="x (m)", ylabel="y (m)")
    path_ax.set_aspect("equal", adjustable="datalim")  # true geometry, the panel filled
    force_ax.set(title=f"{task}: force along the wall's normal", xlabel="time (s)", ylabel="f·n (N)", ylim=(0, 40))
    for ax in (path_ax, force_ax):
        tidy(ax)


def _tilted_legend(members, order, ran_on, head) -> tuple[list[Any], list[str], bool]:
    """The tilted figure's legend entries after ``head``'s: one per configuration, its terminated episodes counted
    over the tasks it ran; and whether any configuration has a band."""
    handles, labels, banded = list(head.values()), list(head), False
    for config, by_task in members.items():
        policy = next(iter(by_task.values()))[0]["policy"]
        seeds = max(len(v) for v in by_task.values())
        episodes = sum(len(v) for v in by_task.values())
        ended = sum(bool(r["record"].get("terminated")) for v in by_task.values() for r in v)
        label = median_label(policy, config, seeds, order) + terminated_over_tasks(ended, episodes, len(by_task))
        entries, names = median_entries(median_line_kw(policy, config, order), label, config, seeds,
                                        ran_on.get(config, {}))  # fmt: skip
        handles += entries
        labels += names
        banded |= seeds > 1
    return handles, labels, banded


def tilted_figure(rows, angle: float = 0.4, group: str = "rated_tilted"):
    """Force and path on a wall tilted by ``angle`` (rad), scenarios ``{group}_{task}_{angle:+.1f}``: one line
    per configuration, as in :func:`~rcforce_gym.outputs.plots.force.force_figure` (a learned configuration's
    median over its seeds with a band from their min to their max in force, while at least half of them run,
    then each seed that runs on thin; its path the median of its seeds' positions at each instant), one legend
    entry per configuration with its terminated episodes over both tasks; None when neither task ran at that
    angle.  The wall's pose is a known fixture: the references (fd along its normal, xd along it) use its normal."""
    order = policy_order(rows)
    ran = _tilted_tasks(rows, angle, group)
    if not ran:
        return None
    # one task alone gets a wider column than half of two: the legend below needs two columns of labels
    fig, axes = plt.subplots(2, len(ran), figsize=(13.0 if len(ran) > 1 else 8.0, TILTED_PANELS_HEIGHT),
                             layout="constrained", squeeze=False)  # fmt: skip
    members = _tilted_members(ran)
    ran_on: dict[str, dict[str, int]] = {}  # configuration -> task -> its seeds drawn thin
    head: dict[str, Any] = {}
    along = np.array([-np.sin(angle), np.cos(angle)])  # the wall's tangent, its normal turned by +90°
    line = np.asarray(NOMINAL_WALL_POINT) + np.outer(np.linspace(-0.5, 0.5, 2), along)
    for col, task in enumerate(ran):
        path_ax, force_ax = axes[0, col], axes[1, col]
        wall = path_ax.plot(line[:, 0], line[:, 1], color="saddlebrown", lw=3, alpha=0.6)[0]
        head.setdefault(f"wall, normal at {angle:+.1f} rad", wall)
        _draw_tilted_task(path_ax, force_ax, task, ran[task], members, order, ran_on, head)
    handles, labels, banded = _tilted_legend(members, order, ran_on, head)
    notes = [BAND_NOTE] if banded else []
    if len(ran) > 1:
        notes.append("k of n terminated: of a configuration's episodes on both tasks")
    # below, clear of the title
    legend_below(fig, handles, labels, 1 + len(ran), TILTED_PANELS_HEIGHT, fontsize=8.5,
                 handler_map={tuple: HandlerTuple(ndivide=1)}, title_fontsize=8.5,
                 title="\n".join(notes) or None)  # fmt: skip
    arm = ", the rated arm" if group.startswith("rated") else ""
    fig.suptitle(f"A wall tilted {angle:+.1f} rad (its pose known to the references){arm}")
    return fig


def plot_tilted(rows, out: Path, angle: float = 0.4, group: str = "rated_tilted") -> Path | None:
    """:func:`tilted_figure` into ``out/{group}.png`` (None when the group's scenarios did not run)."""
    fig = tilted_figure(rows, angle, group)
    return None if fig is None else common.save(fig, out, f"{group}.png")


def _symlog_ticks(ax) -> None:
    """The paired figure's ticks on its symlog axis, in per cent, those within its limits."""
    low, high = ax.get_xlim()
    ticks = [v for v in (-50, -10, -5, 0, 5, 10, 100, 1000) if low <= v <= high]
    ax.set_xticks(ticks, [f"{v:+d} %" if v else "0" for v in ticks], fontsize=7)


def _draw_paired_panel(ax, baseline: str, configs, scenarios, cell, handles) -> None:
    """One baseline's panel of the paired figure: each configuration's relative difference and interval per
    scenario (its marker into ``handles``), a note where no pair had a common contact."""
    step = 0.8 / len(configs)
    for ci, config in enumerate(configs):
        color = style_of(config, configs)["color"]
        for si, scenario in enumerate(scenarios):
            p = cell.get((config, baseline, scenario))
            y = si + (ci - (len(configs) - 1) / 2) * step
            if p is None or p["relative_difference"] is None:
                continue
            if p["ci_low"] is not None:
                ax.plot([100.0 * p["ci_low"], 100.0 * p["ci_high"]], [y, y], color=color, lw=1.6)
            (handles[config],) = ax.plot(100.0 * p["relative_difference"], y, "o", color=color, ms=4.5)
    for si, scenario in enumerate(scenarios):
        entries = [cell[c, baseline, scenario] for c in configs if (c, baseline, scenario) in cell]
        if entries and all(p["relative_difference"] is None for p in entries):
            ax.text(0.0, si, f"no common contact with {baseline.replace('_', ' ')}", ha="center", va="center",
                    fontsize=7, color="0.4")  # fmt: skip
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xscale("symlog", linthresh=10.0)  # a few per cent and the from-scratch agents' hundreds
    _symlog_ticks(ax)
    ax.set(title=f"against {baseline.replace('_', ' ')}", xlabel="RMS force error, learned against baseline")
    ax.grid(alpha=0.3, axis="x")


def paired_figure(paired: list[dict[str, Any]]):
    """Each learned configuration against each paired role (the best classical baseline of the scenario, its own
    base law) on the same episodes: the relative difference of the mean headline error with its paired 95 %
    interval, per scenario (:func:`rcforce_gym.measurement.statistics.paired_comparisons`); None when nothing
    upright was paired."""
    paired = [{**p, "baseline": p.get("role", p["baseline"])} for p in paired]
    baselines = list(dict.fromkeys(p["baseline"] for p in paired))
    scenarios = [s for s in PAIRED_SCENARIOS if any(p["scenario"] == s for p in paired)]
    if not baselines or not scenarios:
        return None
    configs = sorted({p["configuration"] for p in paired})
    cell = {(p["configuration"], p["baseline"], p["scenario"]): p for p in paired}
    ncols = min(2, len(baselines))
    nrows = -(-len(baselines) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.2 * ncols, (0.55 * len(scenarios) + 1.6) * nrows + 0.6),
                             sharey=True, layout="constrained", squeeze=False)  # fmt: skip
    for ax in axes.flat[len(baselines) :]:
        ax.set_visible(False)
    handles: dict[str, Any] = {}
    for ax, baseline in zip(axes.flat, baselines):
        _draw_paired_panel(ax, baseline, configs, scenarios, cell, handles)
    for row in axes:
        row[0].set_yticks(range(len(scenarios)), [s.replace("_", " ") for s in scenarios], fontsize=8)
    axes[0, 0].invert_yaxis()
    labels = [c for c in configs if c in handles]
    fig.legend([handles[c] for c in labels], labels, fontsize=8, loc="outside lower center", ncol=max(1, len(labels)))
    fig.suptitle(
        "Learned against analytic on the same episodes: below 0 the learned error is lower "
        "(95 % interval over seeds and walls)",
        fontsize=10,
    )
    return fig


def plot_paired(paired: list[dict[str, Any]], out: Path) -> Path | None:
    """:func:`paired_figure` into ``out/paired.png`` (None when nothing was paired)."""
    fig = paired_figure(paired)
    return None if fig is None else common.save(fig, out, "paired.png")


def gap_figure(gaps: list[dict[str, Any]]):
    """The fraction of the headroom from the best classical baseline to the ceiling that each configuration
    closes, per scenario, with its paired 95 % interval (:func:`rcforce_gym.measurement.statistics.gap_closed`);
    None without one."""
    entries = [g for g in gaps if g["fraction"] is not None and g["scenario"] in GAP_SCENARIOS]
    if not entries:
        return None
    scenarios = [s for s in GAP_SCENARIOS if any(g["scenario"] == s for g in entries)]
    configs = list(dict.fromkeys(g["configuration"] for g in entries))
    cell = {(g["configuration"], g["scenario"]): g for g in entries}
    fig, ax = plt.subplots(figsize=(8.5, 0.6 * len(scenarios) + 2.0), layout="constrained")
    step = 0.8 / len(configs)
    for ci, config in enumerate(configs):
        color = style_of(config, configs)["color"]
        for si, scenario in enumerate(scenarios):
            g = cell.get((config, scenario))
            if g is None:
                continue
            y = si + (ci - (len(configs) - 1) / 2) * step
            if g["ci_low"] is not None:
                ax.plot([100.0 * g["ci_low"], 100.0 * g["ci_high"]], [y, y], color=color, lw=1.6)
            ax.plot(100.0 * g["fraction"], y, "o", color=color, ms=4.5, label=config if si == 0 or ci == 0 else None)
    for si, scenario in enumerate(scenarios):
        g = next(g for g in entries if g["scenario"] == scenario)
        ax.text(1.01, si, f"{g['reference_mean']:.3g} → {g['ceiling_mean']:.3g} N", transform=ax.get_yaxis_transform(),
                va="center", fontsize=7, color="0.3")  # fmt: skip
    ax.axvline(0.0, color="k", lw=0.8)
    ax.axvline(100.0, color="k", lw=0.8, ls=":")
    ax.set_xscale("symlog", linthresh=100.0)
    ax.set_yticks(range(len(scenarios)), [s.replace("_", " ") for s in scenarios], fontsize=8)
    ax.invert_yaxis()
    ax.set(xlabel="headroom closed (%): 0 = the best classical baseline, 100 = the ceiling",
           title="The headroom from the best classical baseline to the ceiling, and who closes it\n"
           "(95 % interval over seeds and episodes; right: the two ends' errors)")  # fmt: skip
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    fig.legend(unique.values(), unique.keys(), fontsize=8, loc="outside lower center", ncol=min(4, len(unique)))
    ax.grid(alpha=0.3, axis="x")
    return fig


def plot_gap(gaps: list[dict[str, Any]], out: Path) -> Path | None:
    """:func:`gap_figure` into ``out/gap.png`` (None when no fraction was defined)."""
    fig = gap_figure(gaps)
    return None if fig is None else common.save(fig, out, "gap.png")
