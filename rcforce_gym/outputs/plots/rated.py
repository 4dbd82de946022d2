"""The rated benchmark's figures: the randomized dot plot and the tilted wall (the learned agents against the
baselines and the ceiling: :mod:`~rcforce_gym.outputs.plots.comparisons`).  The rated arm's regulation and
tracking force figures are :func:`~rcforce_gym.outputs.plots.force.force_figure`'s.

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

from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import (
    BAND_NOTE,
    THIN_LINE,
    also_label,
    draw_configuration,
    drop_shared,
    episode_rows,
    is_baseline,
    mark_end,
    marker_of,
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
#: the height (in) of each family's block of the tilted figure (its path and force panels, its title)
TILTED_FAMILY_HEIGHT = 4.0
#: most configurations one block of the tilted figure draws (a family with more takes several blocks)
TILTED_MAX_SERIES = 8


def metric_label(metric: str) -> str:
    """An axis label for a metric: METRIC_LABELS', else its name with the unit its suffix names
    ("settling_time_s" → "settling time (s)")."""
    if metric in METRIC_LABELS:
        return METRIC_LABELS[metric]
    for suffix, unit in sorted(UNIT_SUFFIXES.items(), key=lambda kv: -len(kv[0])):
        if metric.endswith(suffix):
            return f"{metric[: -len(suffix)].replace('_', ' ')} ({unit})"
    return metric.replace("_", " ")


def _randomized_panel(rows, group: str, metric: str, also: dict[str, list[str]]):
    """One randomized panel's content: its configurations ranked by their mean ``metric`` (the lowest first; a
    terminated episode is scored by the metric, the headline to its nominal end), each one's per-seed means, its
    label (the base laws it stands for, ``also``, and ✗k/n: k of its n episodes terminated), and the episodes per
    seed."""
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
    ranked = sorted(means, key=lambda c: (float(np.mean(means[c])), c))
    episodes = max((len(v) for by_seed in seeds.values() for v in by_seed.values()), default=0)
    marks = _footnote_marks(also)
    labels = {c: c + marks.get(c, "") + (f"  ✗{ended[c]}/{total[c]}" if ended.get(c) else "") for c in ranked}
    return group, ranked, means, labels, episodes


_SUPERSCRIPTS = "¹²³⁴⁵⁶⁷⁸⁹"


def _footnote_marks(also: dict[str, list[str]]) -> dict[str, str]:
    """A superscript number per configuration that stands for base laws (``also``), in their order."""
    return {c: _SUPERSCRIPTS[i % len(_SUPERSCRIPTS)] for i, c in enumerate(c for c in also if also[c])}


def _footnotes(also: dict[str, list[str]]) -> str:
    """The lines that name the base laws behind each footnote mark ("" where there is none)."""
    marks = _footnote_marks(also)
    return "".join(f"\n{marks[c]} {c} is {' and '.join(also[c])} too: the law those agents correct" for c in marks)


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
    configuration, sorted by its mean ``metric``, the lowest at the top, a row's label naming its terminated
    episodes (✗k/n); each seed's mean over the episodes a small ring, the configuration's mean over its seeds a
    large dot (a base law's a diamond).  A base law whose every row an earlier configuration's equals is that
    configuration's row, named in its label.  Episodes whose ``metric`` is None (no contact sensed) are left out.
    None when no group ran."""
    groups = [g for g in RANDOMIZED_GROUPS if any(r["group"] == g for r in rows)]
    if not groups:
        return None
    order = policy_order(rows)
    drawn = [r for r in rows if r["group"] in groups]
    kept, also = drop_shared(dict.fromkeys(configuration_of(r["policy"]) for r in drawn), drawn)
    drawn = [r for r in drawn if configuration_of(r["policy"]) in kept]
    panels = [_randomized_panel(drawn, group, metric, also) for group in groups]
    rows_max = max(len(p[1]) for p in panels)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.6 * len(groups) + 0.4, 0.3 * rows_max + 2.1),
                             layout="constrained", squeeze=False)  # fmt: skip
    for ax, (group, ranked, means, labels, episodes) in zip(axes[0], panels):
        values = [v for c in ranked for v in means[c]]
        for y, config in enumerate(ranked):
            color, marker = style_of(config, order)["color"], marker_of(config, order)
            seed_means = means[config]
            if len(seed_means) > 1:
                ax.plot([min(seed_means), max(seed_means)], [y, y], color=color, lw=1.0, alpha=0.5)
                ax.plot(seed_means, np.full(len(seed_means), y), "o", mfc="none", mec=color, ms=5, mew=1.2)
            ax.plot(float(np.mean(seed_means)), y, marker, color=color, mec="k", mew=0.6, ms=8.5, gid=config)
        ax.set_yticks(range(len(ranked)), [labels[c] for c in ranked], fontsize=8.5)
        ax.set_ylim(max(len(ranked), 1) - 0.5, -0.5)  # the best at the top (a panel with no metric keeps one row)
        _log_scale_if_wide(ax, values)
        ax.set_xlabel(metric_label(metric) + (", log scale" if ax.get_xscale() == "log" else ""), fontsize=9.5)
        per_seed = f"{episodes} episode{'s' if episodes != 1 else ''} per seed"
        ax.set_title(f"{GROUP_TITLES.get(group, group)}\n{group}, {per_seed}", fontsize=9.5)
        tidy(ax)
        ax.grid(alpha=0.3, axis="x", which="both")
        ax.grid(False, axis="y")
    scored = ", scored to its nominal end" if metric == HEADLINE else ""
    fig.suptitle(
        "Randomized benchmark (every policy keeping K̂e = 150 N/m), the lowest mean at the top\n"
        "large dot: the configuration's mean over seeds; rings: each seed's mean\n"
        f"✗k/n: k of its n episodes terminated{scored}" + _footnotes(also),
        fontsize=10,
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


def _tilted_members(ran) -> tuple[dict[str, dict[str, list[dict[str, Any]]]], dict[str, list[str]]]:
    """Configuration -> task -> its rows, position only and the base laws it stands for left out (its 45 N is off
    the force axis), and the base laws another configuration stands for (:func:`~.common.drop_shared`); and, per
    configuration, those base laws."""
    members: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for task, every in ran.items():
        for r in every:
            members.setdefault(configuration_of(r["policy"]), {}).setdefault(task, []).append(r)
    members, also = drop_shared(members, [r for every in ran.values() for r in every])
    members.pop("position_only", None)
    return members, also


def _tilted_families(members) -> list[tuple[str, dict[str, dict[str, list[dict[str, Any]]]]]]:
    """The tilted figure's blocks: the baselines, then the learned configurations (with the base laws of their own),
    each at most TILTED_MAX_SERIES configurations, titled."""
    families = {"the baselines": [c for c in members if is_baseline(c)],
                "the learned configurations": [c for c in members if not is_baseline(c)]}  # fmt: skip
    blocks = []
    for title, configs in families.items():
        chunks = [configs[i : i + TILTED_MAX_SERIES] for i in range(0, len(configs), TILTED_MAX_SERIES)]
        for k, chunk in enumerate(chunks):
            name = title if len(chunks) == 1 else f"{title} ({k + 1} of {len(chunks)})"
            blocks.append((name, {c: members[c] for c in chunk}))
    return blocks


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
    path_ax.set_aspect("equal", adjustable="box")  # true geometry
    force_ax.set(title=f"{task}: force along the normal", xlabel="time (s)", ylabel="f·n (N)", ylim=(0, 40))
    for ax in (path_ax, force_ax):
        tidy(ax)


def _tilted_legend(members, order, ran_on, head, also) -> tuple[list[Any], list[str], bool]:
    """The tilted figure's legend entries after ``head``'s: one per configuration (the base laws it stands for,
    ``also``, named), its terminated episodes counted over the tasks it ran; and whether any configuration has a
    band."""
    handles, labels, banded = list(head.values()), list(head), False
    for config, by_task in members.items():
        policy = next(iter(by_task.values()))[0]["policy"]
        seeds = max(len(v) for v in by_task.values())
        episodes = sum(len(v) for v in by_task.values())
        ended = sum(bool(r["record"].get("terminated")) for v in by_task.values() for r in v)
        label = also_label(median_label(policy, config, seeds, order), config, also)
        label += terminated_over_tasks(ended, episodes, len(by_task))
        entries, names = median_entries(median_line_kw(policy, config, order), label, config, seeds,
                                        ran_on.get(config, {}))  # fmt: skip
        handles += entries
        labels += names
        banded |= seeds > 1
    return handles, labels, banded


def _draw_tilted_block(sub, ran, members, order, angle: float, also, line) -> None:
    """One block of the tilted figure on the subfigure ``sub``: per task a path and a force panel of ``members``'
    configurations, the wall and the references; its legend on its right."""
    # one row: per task its path (true geometry, narrow) beside its force
    axes = sub.subplots(1, 2 * len(ran), squeeze=False, gridspec_kw=dict(width_ratios=(1.0, 2.0) * len(ran)))[0]
    ran_on: dict[str, dict[str, int]] = {}  # configuration -> task -> its seeds drawn thin
    head: dict[str, Any] = {}
    for col, task in enumerate(ran):
        path_ax, force_ax = axes[2 * col], axes[2 * col + 1]
        wall = path_ax.plot(line[:, 0], line[:, 1], color="saddlebrown", lw=3, alpha=0.6)[0]
        head.setdefault(f"wall, normal at {angle:+.1f} rad", wall)
        _draw_tilted_task(path_ax, force_ax, task, ran[task], members, order, ran_on, head)
    handles, labels, banded = _tilted_legend(members, order, ran_on, head, also)
    notes = [BAND_NOTE] if banded else []
    if len(ran) > 1:
        notes.append("k of n terminated: of a configuration's episodes on both tasks")
    sub.legend(handles, labels, loc="outside lower center", frameon=False, fontsize=8, ncol=1 + len(ran),
               handler_map={tuple: HandlerTuple(ndivide=1)}, title="\n".join(notes) or None,
               title_fontsize=8)  # fmt: skip


def tilted_figure(rows, angle: float = 0.4, group: str = "rated_tilted"):
    """Force and path on a wall tilted by ``angle`` (rad), scenarios ``{group}_{task}_{angle:+.1f}``, as small
    multiples: a block of a path and a force panel per task for the baselines, another for the learned
    configurations (each at most TILTED_MAX_SERIES), each with its legend.  One line per configuration, as in
    :func:`~rcforce_gym.outputs.plots.force.force_figure` (a learned configuration's median over its seeds with a
    band from their min to their max in force, while at least half of them run, then each seed that runs on thin;
    its path the median of its seeds' positions at each instant), one legend entry per configuration with its
    terminated episodes over both tasks; a base law whose every row an earlier configuration's equals drawn as that
    one; None when neither task ran at that angle.  The wall's pose is a known fixture: the references (fd along
    its normal, xd along it) use its normal."""
    order = policy_order(rows)
    ran = _tilted_tasks(rows, angle, group)
    if not ran:
        return None
    members, also = _tilted_members(ran)
    blocks = _tilted_families(members)
    fig = plt.figure(figsize=(13.0 if len(ran) > 1 else 9.0, TILTED_FAMILY_HEIGHT * len(blocks) + 0.4),
                     layout="constrained")  # fmt: skip
    subs = fig.subfigures(len(blocks), 1, squeeze=False)[:, 0]
    along = np.array([-np.sin(angle), np.cos(angle)])  # the wall's tangent, its normal turned by +90°
    line = np.asarray(NOMINAL_WALL_POINT) + np.outer(np.linspace(-0.5, 0.5, 2), along)
    for sub, (title, block) in zip(subs, blocks):
        _draw_tilted_block(sub, ran, block, order, angle, also, line)
        sub.suptitle(title, fontsize=11)
    arm = ", the rated arm" if group.startswith("rated") else ""
    fig.suptitle(f"A wall tilted {angle:+.1f} rad (its pose known to the references){arm}", fontsize=12)
    return fig


def plot_tilted(rows, out: Path, angle: float = 0.4, group: str = "rated_tilted") -> Path | None:
    """:func:`tilted_figure` into ``out/{group}.png`` (None when the group's scenarios did not run)."""
    fig = tilted_figure(rows, angle, group)
    return None if fig is None else common.save(fig, out, f"{group}.png")
