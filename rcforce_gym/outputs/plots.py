"""Figures a reader of the paper recognises (Figs. 2–7), plus the randomized benchmark.

Each figure has a builder, ``*_figure(rows, ...)``, that returns the laid-out :class:`~matplotlib.figure.Figure`
(or None when its scenarios were not run), and a ``plot_*(rows, out, ...)`` that saves it into ``out``; the
tests check the builders' figures (every legend and label inside the image).  Every figure uses matplotlib's
constrained layout, so what a draw lays out is what the file holds, and a legend of more than a handful of
entries sits outside the axes.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.measurement.statistics import TERMINATED_RMS, configuration_of
from rcforce_gym.tasks import NOMINAL_WALL_POINT

#: line style per baseline; learned agents get solid lines in other colours
STYLES = {
    "position_only": dict(color="0.55", ls=":", lw=1.5, label="position only"),
    "parallel": dict(color="tab:blue", ls="--", lw=1.8, label="parallel (dashed)"),
    "reaction_compensation": dict(color="tab:red", ls="-", lw=1.8, label="reaction compensation (solid)"),
    "stable_poles": dict(color="darkred", ls=":", lw=1.6, label="stable poles (RC's law, fixed poles)"),
    "impedance": dict(color="tab:olive", ls="-.", lw=1.4, label="impedance"),
    "admittance": dict(color="tab:pink", ls="-.", lw=1.4, label="admittance"),
    "hybrid": dict(color="tab:gray", ls="--", lw=1.4, label="hybrid (told the normal is x)"),
    "adaptive_poles": dict(color="navy", ls="--", lw=1.4, label="adaptive poles (wall identified online)"),
    "hindsight_best": dict(color="black", ls=":", lw=1.2, label="hindsight-best law (told the wall, picked after)"),
}
LEARNED_COLORS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan", "goldenrod", "crimson")

#: the baselines of the README's force figures (``readme_policies``), beside at most README_LEARNED learned
#: configurations
README_BASELINES = ("position_only", "parallel", "reaction_compensation", "stable_poles", "impedance", "hybrid")
README_LEARNED = 3
#: the scenarios that get force figures (``{scenario}_force.png`` and ``{scenario}_force_all.png``), with titles
FORCE_TITLES = {
    "regulation": "Contact force regulation (the paper's Fig. 3)",
    "tracking": "Force tracking (the paper's Figs. 5 and 6)",
    "rated_regulation": "Contact force regulation on the rated arm",
    "rated_tracking": "Force tracking on the rated arm",
}
#: the zoomed panel of a force figure: from 10 ms before to 100 ms after each record's first contact (s)
ZOOM_WINDOW_S = (-0.01, 0.1)
#: the whole-episode panel's force axis ends at this multiple of the largest target (a diverging force
#: would otherwise flatten every other curve)
FORCE_AXIS_CAP = 3.0
#: a legend with more entries than this goes outside the axes
LEGEND_INSIDE_MAX = 6
#: the height (in) of a force figure, and of a tilted figure, above its legend's rows (and its title)
FORCE_PANELS_HEIGHT = 4.2
TILTED_PANELS_HEIGHT = 6.9
#: the dpi of the saved PNGs
DPI = 120


def _learned_configurations(policies) -> list[str]:
    return sorted({configuration_of(p) for p in policies if p not in STYLES})


def _style(policy: str, order: list[str]) -> dict[str, Any]:
    """A baseline's own style; learned agents one colour per configuration (its seeds share it), in
    the sorted order of the configurations in ``order`` (every policy of the run, so that a
    configuration keeps its colour in every figure)."""
    if policy in STYLES:
        return dict(STYLES[policy])
    configs = _learned_configurations(order)
    config = configuration_of(policy)
    index = configs.index(config) if config in configs else len(configs)
    return dict(color=LEARNED_COLORS[index % len(LEARNED_COLORS)], ls="-", lw=1.6, label=policy)


def _order(rows) -> list[str]:
    """Every policy of the rows, in their order (the runner's: baselines first)."""
    return list(dict.fromkeys(r["policy"] for r in rows))


def _save(fig, out: Path, name: str) -> Path:
    """Write the figure (laid out by its own layout engine, else tight) and close it."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _outside_legend(fig, handles, labels, where: str = "right", **kwargs):
    """A figure legend outside the axes (constrained layout reserves its room): ``right`` in one column (a
    figure without a suptitle: a right legend starts at the top), ``below`` in up to four."""
    if where == "right":
        kwargs.setdefault("ncol", 1)
        loc = "outside right upper"
    else:
        kwargs.setdefault("ncol", max(1, min(4, len(labels))))
        loc = "outside lower center"
    kwargs.setdefault("fontsize", 9)
    return fig.legend(handles, labels, loc=loc, frameon=False, **kwargs)


def _legend_below(fig, handles, labels, ncol: int, panels_height: float, row_height: float = 0.22, **kwargs):
    """A legend below the panels in at most ``ncol`` columns, as many as fit the figure's width (a long label
    widens its column: the legend would run off the image), the figure ``panels_height`` (in) tall plus
    ``row_height`` (in) for each of the legend's rows and its title's lines."""
    title_lines = len(kwargs["title"].splitlines()) if kwargs.get("title") else 0
    renderer = fig.canvas.get_renderer()
    for columns in range(max(1, ncol), 0, -1):
        rows = -(-len(labels) // columns) + title_lines
        fig.set_figheight(panels_height + row_height * rows)
        legend = _outside_legend(fig, handles, labels, "below", ncol=columns, **kwargs)
        if columns == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            return legend
        legend.remove()


def _tidy(ax) -> None:
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=9)


def _mark_end(ax, rec, x, y, color) -> None:
    """An × where a terminated episode ended (unsafe force or unstable simulation)."""
    if rec.get("terminated"):
        ax.plot(x[-1], y[-1], "x", color=color, ms=11, mew=2.5)


def _records(rows, scenario):
    return {r["policy"]: r["record"] for r in rows if r["scenario"] == scenario and "record" in r}


def _labelled_once(policy: str, order: list[str], counts: dict[str, int], seen: set[str]) -> dict[str, Any]:
    """``_style``, labelled on a configuration's first seed only ("ppo_gains (3 seeds)"), so that a
    legend has one entry per configuration."""
    st = _style(policy, order)
    config = configuration_of(policy)
    if policy not in STYLES:
        st.update(lw=1.1, label=f"{config} ({counts[config]} seeds)" if counts[config] > 1 else policy)
    if config in seen:
        st["label"] = None
    seen.add(config)
    return st


def _seed_counts(policies) -> dict[str, int]:
    counts: dict[str, int] = {}
    for p in policies:
        counts[configuration_of(p)] = counts.get(configuration_of(p), 0) + 1
    return counts


def _terminated_note(n_terminated: int, n: int) -> str:
    if not n_terminated:
        return ""
    return ", terminated ×" if n == 1 else f", {n_terminated} of {n} terminated ×"


def paths_figure(rows, wall_position: float = 1.2):
    """Figs. 2 and 4: the tip's path in the plane, regulation and tracking (a configuration's seeds share
    a colour and one legend entry)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True, layout="constrained")
    order = _order(rows)
    handles: dict[str, Any] = {}
    scenarios = {s: _records(rows, s) for s in ("regulation", "tracking")}
    # a configuration's entry counts its terminated episodes over both panels (one entry, whatever each ended)
    counts = {c: max(k.get(c, 0) for k in map(_seed_counts, scenarios.values())) for c in map(configuration_of, order)}
    episodes = _seed_counts(p for recs in scenarios.values() for p in recs)
    ended = _seed_counts(p for recs in scenarios.values() for p, rec in recs.items() if rec.get("terminated"))
    tasks = {c: sum(any(configuration_of(p) == c for p in recs) for recs in scenarios.values()) for c in counts}
    seen: set[str] = set()
    for ax, recs, title in zip(axes, scenarios.values(), ("Regulation (Fig. 2)", "Tracking (Fig. 4)")):
        for policy, rec in recs.items():
            st = _labelled_once(policy, order, counts, seen)
            config = configuration_of(policy)
            if st["label"] is not None:
                st["label"] += _terminated_over_tasks(ended.get(config, 0), episodes[config], tasks[config])
            (line,) = ax.plot(rec["position"][:, 0], rec["position"][:, 1], **st)
            _mark_end(ax, rec, rec["position"][:, 0], rec["position"][:, 1], st["color"])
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
        _tidy(ax)
    axes[0].set_ylabel("y (m)")
    _outside_legend(fig, list(handles.values()), list(handles), fontsize=8)
    return fig


def plot_paths(rows, out: Path, wall_position: float = 1.2) -> Path:
    """Figs. 2 and 4 into ``out/path.png``."""
    return _save(paths_figure(rows, wall_position), out, "path.png")


def _episode_rows(rows, scenario: str) -> list[dict[str, Any]]:
    """The rows of ``scenario`` that carry a record, of one episode: the lowest env seed (the same episode
    for every policy, when a scenario records several)."""
    recorded = [r for r in rows if r["scenario"] == scenario and "record" in r]
    if not recorded:
        return []
    first = min(int(r.get("seed") or 0) for r in recorded)
    return [r for r in recorded if int(r.get("seed") or 0) == first]


def readme_policies(rows, scenario: str, learned: int = README_LEARNED, metric: str = HEADLINE) -> list[str]:
    """The configurations of the README's force figure of ``scenario``: the README_BASELINES that ran and
    the ``learned`` learned configurations with the lowest mean ``metric`` over their seeds there (a
    terminated episode counts as TERMINATED_RMS, as in the training curves)."""
    episode = _episode_rows(rows, scenario)
    ran = {configuration_of(r["policy"]) for r in episode}
    scores: dict[str, list[float]] = {}
    for r in episode:
        if r["policy"] in STYLES:
            continue
        value = TERMINATED_RMS if r.get("terminated") else r.get(metric)
        scores.setdefault(configuration_of(r["policy"]), []).append(np.inf if value is None else float(value))
    best = sorted(scores, key=lambda c: (float(np.mean(scores[c])), c))[: max(0, int(learned))]
    return [b for b in README_BASELINES if b in ran] + best


def _on_grid(grid: np.ndarray, t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``f(t)`` interpolated onto ``grid``, NaN outside the record's time span (a terminated record ends early)."""
    inside = (grid >= t[0] - 1e-9) & (grid <= t[-1] + 1e-9)
    return np.where(inside, np.interp(grid, t, f), np.nan)


def _spread(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, min and max over seeds (axis 0), ignoring the NaN after a record's end (a column with no
    value stays NaN: matplotlib leaves a gap; nothing here is saved as a number)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns past every seed's end
        return np.nanmedian(stack, axis=0), np.nanmin(stack, axis=0), np.nanmax(stack, axis=0)


def median_quorum(n: int) -> int:
    """How many of a configuration's ``n`` seeds must still run for its median to be drawn: half of them,
    rounded up, and never fewer than two (a median of one seed is that seed)."""
    return 1 if n <= 1 else max(2, -(-n // 2))


def _quorum_curves(stack: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """A configuration's median, min and max over its seeds (the rows of ``stack``, NaN where a seed has no
    value), each NaN wherever fewer than :func:`median_quorum` of its ``n`` seeds run; and, for each seed
    that runs on after the median's last column, that seed's values from that column on (NaN before), so
    that its thin line continues the median where the median stops."""
    stack = np.atleast_2d(np.asarray(stack, dtype=float))
    running = np.isfinite(stack).sum(axis=0)
    quorum = running >= median_quorum(n)
    middle, low, high = (np.where(quorum, v, np.nan) for v in _spread(stack))
    # after the median's last column (a record that starts late, in time from contact, leaves a gap at the
    # start instead: nothing drawn there runs on)
    last = int(np.flatnonzero(quorum)[-1]) if quorum.any() else -1
    columns = np.arange(stack.shape[1])
    after = columns > last
    thin = {
        i: np.where(columns >= max(last, 0), row, np.nan)
        for i, row in enumerate(stack)
        if np.isfinite(row[after]).any()
    }
    return middle, low, high, thin


#: a seed that runs on after its configuration's median stops: a thin line of the configuration's colour
THIN_LINE = dict(ls="-", lw=0.9, alpha=0.85)
#: the title of a legend whose figure draws a configuration's median and band
BAND_NOTE = "band: min to max over seeds; a median only while at least half of them (and two) run"


def _ran_on_label(config: str, ran_on: dict[str, int], n: int) -> str:
    """The legend's entry for a configuration's seeds that ran on after its median stopped: ``ran_on`` is how
    many did in each task's panel (of a figure of one task, or of several: "in each task" when equal)."""
    counts = set(ran_on.values())
    if len(ran_on) == 1 or len(counts) == 1:
        where = " in each task" if len(ran_on) > 1 else ""
        return f"{config}: {counts.pop()} of {n} seeds ran on{where} (thin)"
    (task, k), *rest = [(task, k) for task, k in ran_on.items() if k]
    return f"{config}: {k} of {n} seeds ran on in {task}" + "".join(f", {k} in {t}" for t, k in rest) + " (thin)"


def _draw_configuration(
    ax, x: np.ndarray, stack: np.ndarray, n: int, line_kw: dict[str, Any], names: Sequence[str] | None = None
) -> dict[int, np.ndarray]:
    """One configuration's curve on ``ax`` against ``x``: its seeds' median (``line_kw``) and a band from their
    min to their max while at least :func:`median_quorum` of its ``n`` seeds run (:func:`_quorum_curves`),
    then each seed that runs on as a thin line of its colour (gid: the seed's name in ``names``, where
    given).  Returns those seeds' curves by their row."""
    middle, low, high, thin = _quorum_curves(stack, n)
    if n > 1 and np.isfinite(low).any():
        ax.fill_between(x, low, high, color=line_kw["color"], alpha=0.18, lw=0)
    ax.plot(x, middle, **line_kw)
    for i, curve in thin.items():
        gid = names[i] if names is not None else None
        ax.plot(x, curve, color=line_kw["color"], gid=gid, **THIN_LINE)
    return thin


def _first_contact(rec) -> int | None:
    """The record's first contact sample, or None where it never touched.  A record without a ``contact``
    array is taken to touch where its target turns on (the env sets fd at contact)."""
    touching = rec.get("contact")
    if touching is None:
        touching = np.asarray(rec["force_desired"]) != 0.0
    touching = np.asarray(touching, dtype=bool)
    return int(np.argmax(touching)) if touching.any() else None


def _force_ylim(curves, target_max: float, cap: float | None) -> tuple[tuple[float, float], bool]:
    """Limits (N) that hold every curve's finite values (and zero), the top cut at ``cap`` × the target;
    and whether the cut hid anything."""
    values = np.concatenate([c[np.isfinite(c)] for c in curves] + [np.array([0.0, target_max])])
    low, high = float(values.min()), float(values.max())
    capped = cap is not None and target_max > 0 and high > cap * target_max
    if capped:
        high = cap * target_max
    pad = 0.06 * max(high - low, 1e-6)
    return (low - pad, high + pad), capped


def force_figure(rows, scenario: str, policies: Sequence[str] | None = None, title: str | None = None):
    """The normal force of ``scenario``: one line per configuration (a learned configuration's median over
    its seeds, a band from their min to their max, drawn while at least :func:`median_quorum` of them run,
    then each seed that runs on a thin line of its colour; a baseline its own line), over the whole episode
    and, beside it, over the first 100 ms after contact (each record's time from its own first contact
    sample, so every impact lines up at 0 ms), the target fd in black.

    Args:
        rows: the runner's rows; those of ``scenario`` with a ``record`` (time (s), force (N),
            force_desired (N), contact) are drawn, of one episode (the lowest env seed).
        scenario: a scenario name, e.g. "regulation", "rated_tracking".
        policies: the configurations (or baselines) to draw, by name (a seed's name draws its whole
            configuration); None draws every one.
        title: the figure's title (default: FORCE_TITLES', else the scenario's name).

    Returns:
        The figure, or None when ``scenario`` has no records (or none of ``policies``).
    """
    order = _order(rows)
    wanted = None if policies is None else set(policies)
    configs: dict[str, list[dict[str, Any]]] = {}
    for r in _episode_rows(rows, scenario):
        config = configuration_of(r["policy"])
        if wanted is None or config in wanted or r["policy"] in wanted:
            configs.setdefault(config, []).append(r)
    if not configs:
        return None
    # the panels keep their height above the legend's rows (:func:`_legend_below` sets the figure's)
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(12, FORCE_PANELS_HEIGHT), layout="constrained",
                                      gridspec_kw=dict(width_ratios=(1.25, 1.0)))  # fmt: skip
    first = next(iter(configs.values()))[0]["record"]
    dt = float(np.median(np.diff(first["time"])))
    span = max(float(r["record"]["time"][-1]) for members in configs.values() for r in members)
    whole_grid = np.arange(0.0, span + 0.5 * dt, dt)
    zoom_grid = np.arange(ZOOM_WINDOW_S[0], ZOOM_WINDOW_S[1] + 0.5 * dt, dt)
    handles, labels, drawn_whole, drawn_zoom, banded = [], [], [], [], False
    for config, members in configs.items():
        st = _style(members[0]["policy"], order)
        learned = members[0]["policy"] not in STYLES
        color = st["color"]
        line_kw = dict(color=color, ls=st["ls"], lw=st["lw"] if not learned else 1.7, gid=config)
        ended = [r for r in members if r["record"].get("terminated")]
        whole_stack = np.array([_on_grid(whole_grid, r["record"]["time"], r["record"]["force"]) for r in members])
        zoom_stack, touched, lost = [], [], 0
        for r in members:
            rec, k = r["record"], _first_contact(r["record"])
            if k is None:
                lost += 1
                continue
            zoom_stack.append(_on_grid(zoom_grid, rec["time"] - rec["time"][k], rec["force"]))
            touched.append(r["policy"])
        ran_on: set[int] = set()
        panels = ((whole, whole_grid, whole_stack, 1.0, [r["policy"] for r in members]),
                  (zoom, zoom_grid, zoom_stack, 1e3, touched))  # fmt: skip
        for ax, grid, stack, scale, names in panels:
            if len(stack) == 0:
                continue
            stack = np.asarray(stack)
            thin = _draw_configuration(ax, scale * grid, stack, len(members), line_kw, names)
            banded |= len(members) > 1
            if ax is whole:
                ran_on = set(thin)
            (drawn_whole if ax is whole else drawn_zoom).append(stack.ravel())  # the thin lines too
        for r in ended:  # the × where each terminated seed's episode ended
            rec = r["record"]
            whole.plot(rec["time"][-1], rec["force"][-1], "x", color=color, ms=9, mew=2.2)
            k = _first_contact(rec)
            if k is not None and rec["time"][-1] - rec["time"][k] <= ZOOM_WINDOW_S[1]:
                zoom.plot(1e3 * (rec["time"][-1] - rec["time"][k]), rec["force"][-1], "x", color=color, ms=9, mew=2.2)
        n = len(members)
        label = st["label"] if not learned else (f"{config}: median of {n} seeds" if n > 1 else members[0]["policy"])
        label += _terminated_note(len(ended), n) + (", no contact" if lost == n else "")
        proxy = Line2D([], [], color=color, ls=line_kw["ls"], lw=line_kw["lw"])
        handles.append((Patch(color=color, alpha=0.18, lw=0), proxy) if n > 1 else proxy)
        labels.append(label)
        if ran_on and n > 1:
            handles.append(Line2D([], [], color=color, **THIN_LINE))
            labels.append(_ran_on_label(config, {scenario: len(ran_on)}, n))
    # the target from contact on: one constant for every record of a regulation (a line across the episode);
    # a tracking's sine starts at each record's own contact, so the whole-episode panel shows one record's
    # (the first that touched) and the zoomed panel, in time from contact, is every record's
    records = [r["record"] for members in configs.values() for r in members]
    target_max = float(max(np.max(rec["force_desired"]) for rec in records))
    touched = [(rec, k) for rec in records if (k := _first_contact(rec)) is not None]
    target_kw = dict(color="k", lw=1.0, alpha=0.8, zorder=1.5)  # under the curves that reach it
    constant = bool(touched) and all(np.allclose(rec["force_desired"][k:], target_max) for rec, k in touched)
    if constant:
        whole.axhline(target_max, **target_kw)
        target = f"target fd = {target_max:g} N"
    elif touched:
        rec, k = touched[0]
        whole.plot(rec["time"][k:], rec["force_desired"][k:], **target_kw)
        target = f"target fd\n(left: for contact at {rec['time'][k]:.3f} s)"
    else:
        whole.plot(first["time"], first["force_desired"], **target_kw)
        target = "target fd"
    if touched:
        rec, k = touched[0]
        zoom.plot(1e3 * zoom_grid, _on_grid(zoom_grid, rec["time"] - rec["time"][k], rec["force_desired"]), **target_kw)
    handles.append(Line2D([], [], color="k", lw=1.0, alpha=0.8))
    labels.append(target)
    limits, capped = _force_ylim(drawn_whole, target_max, FORCE_AXIS_CAP)
    whole.set_ylim(*limits)
    if capped:
        whole.text(0.99, 0.98, f"axis cut at {FORCE_AXIS_CAP:g} × the target", transform=whole.transAxes,
                   ha="right", va="top", fontsize=8, color="0.35")  # fmt: skip
    if drawn_zoom:
        zoom.set_ylim(*_force_ylim(drawn_zoom, target_max, None)[0])
    zoom.axvline(0.0, color="saddlebrown", lw=1.0, alpha=0.6)
    whole.set(xlim=(0.0, span), xlabel="time (s)", ylabel="normal force f (N)", title="Whole episode")
    zoom.set(xlim=(1e3 * ZOOM_WINDOW_S[0], 1e3 * ZOOM_WINDOW_S[1]), xlabel="time after first contact (ms)",
             ylabel="normal force f (N)", title=f"The first {1e3 * ZOOM_WINDOW_S[1]:.0f} ms after contact")  # fmt: skip
    for ax in (whole, zoom):
        _tidy(ax)
        ax.title.set_fontsize(10.5)
    seeds = {int(r.get("seed") or 0) for r in rows if r["scenario"] == scenario and "record" in r}
    suffix = f" (episode seed {min(seeds)})" if len(seeds) > 1 else ""
    fig.suptitle((title or FORCE_TITLES.get(scenario, scenario)) + suffix, fontsize=12)
    # below the panels: they keep the figure's width, and the title above cannot meet the legend
    _legend_below(fig, handles, labels, 3, FORCE_PANELS_HEIGHT, handler_map={tuple: HandlerTuple(ndivide=1)},
                  title=BAND_NOTE if banded else None, title_fontsize=8.5)  # fmt: skip
    return fig


def plot_force(rows, out: Path, scenario: str, filename: str | None = None, policies: Sequence[str] | None = None,
               title: str | None = None) -> Path | None:  # fmt: skip
    """:func:`force_figure` of ``scenario`` into ``out/filename`` (default ``{scenario}_force.png``), or None
    when the scenario has no records."""
    fig = force_figure(rows, scenario, policies, title)
    return None if fig is None else _save(fig, out, filename or f"{scenario}_force.png")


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
    nominal = _records(rows, "regulation").get(policy)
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
    name = STYLES.get(policy, {}).get("label", policy).split(" (")[0]
    ax.set(
        title=f"Sensitivity of {name} to its stiffness estimate (Fig. 7), 0.3 s after contact",
        xlabel="time (s)",
        ylabel="normal force f (N)",
    )
    _tidy(ax)
    handles, labels = ax.get_legend_handles_labels()
    if len(labels) > LEGEND_INSIDE_MAX:
        _outside_legend(fig, handles, labels, fontsize=8.5)
    elif labels:
        ax.legend(fontsize=8.5)
    return fig


def plot_sensitivity(rows, out: Path, policy: str = "reaction_compensation") -> Path:
    """Fig. 7 into ``out/sensitivity.png``."""
    return _save(sensitivity_figure(rows, policy), out, "sensitivity.png")


#: Which scenario and group names the figures below know: the evaluation's (:func:`rcforce_gym.evaluation.
#: scenarios.benchmark_scenarios`: the paper's ``regulation``, ``tracking`` and ``sensitivity_*`` on the ideal
#: arm, every other one ``rated_*``).  The ideal arm's old randomized, torque-limited, sensor and tilted
#: names are dropped: the evaluation no longer runs them, and train.py's comparison reaches no figure
#: (``compare_with_baselines`` runs one scenario named "training_scenario" into evaluation.json; the
#: validation runs CONDITIONS' names, "regulation" ... "randomized_hardware", into curve.csv).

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


def metric_label(metric: str) -> str:
    """An axis label for a metric: METRIC_LABELS', else its name with the unit its suffix names
    ("settling_time_s" → "settling time (s)")."""
    if metric in METRIC_LABELS:
        return METRIC_LABELS[metric]
    for suffix, unit in sorted(UNIT_SUFFIXES.items(), key=lambda kv: -len(kv[0])):
        if metric.endswith(suffix):
            return f"{metric[: -len(suffix)].replace('_', ' ')} ({unit})"
    return metric.replace("_", " ")


def randomized_figure(rows, metric: str = "rms_force_error_N"):
    """The randomized benchmark as a dot plot, one panel per group of RANDOMIZED_GROUPS present: one row per
    configuration, best (the fewest terminated episodes, then the lowest mean ``metric``) at the top; each
    seed's mean over the episodes a small
    ring, the configuration's mean over its seeds a large dot.  Episodes whose ``metric`` is None (no
    contact sensed) are left out; a row names how many of its episodes terminated.  None when no group ran."""
    groups = [g for g in RANDOMIZED_GROUPS if any(r["group"] == g for r in rows)]
    if not groups:
        return None
    order = _order(rows)
    panels = []
    for group in groups:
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
        panels.append((group, ranked, means, notes, episodes))
    rows_max = max(len(p[1]) for p in panels)
    fig, axes = plt.subplots(1, len(groups), figsize=(5.3 * len(groups) + 0.4, 0.3 * rows_max + 1.9),
                             layout="constrained", squeeze=False)  # fmt: skip
    for ax, (group, ranked, means, notes, episodes) in zip(axes[0], panels):
        values = [v for c in ranked for v in means[c]]
        for y, config in enumerate(ranked):
            color = _style(config, order)["color"]
            seed_means = means[config]
            if len(seed_means) > 1:
                ax.plot([min(seed_means), max(seed_means)], [y, y], color=color, lw=1.0, alpha=0.5)
                ax.plot(seed_means, np.full(len(seed_means), y), "o", mfc="none", mec=color, ms=5, mew=1.2)
            ax.plot(float(np.mean(seed_means)), y, "o", color=color, mec="k", mew=0.6, ms=8.5)
        ax.set_yticks(range(len(ranked)), [c + notes[c] for c in ranked], fontsize=8.5)
        ax.set_ylim(max(len(ranked), 1) - 0.5, -0.5)  # the best at the top (a panel with no metric keeps one row)
        positive = [v for v in values if v > 0]
        if positive and len(positive) == len(values) and max(positive) > 20.0 * min(positive):
            ax.set_xscale("log")  # position only's hundreds beside the others' tenths
            # ticks at 1, 2, 5 per decade, written plainly: a range under a decade still gets a few, and
            # matplotlib's own minor labels (2×10⁰, 3×10⁰, ...) run into each other
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(metric_label(metric) + (", log scale" if ax.get_xscale() == "log" else ""), fontsize=9.5)
        per_seed = f"{episodes} episode{'s' if episodes != 1 else ''} per seed"
        ax.set_title(f"{GROUP_TITLES.get(group, group)}\n{group}, {per_seed}", fontsize=9.5)
        _tidy(ax)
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
    return None if fig is None else _save(fig, out, "randomized.png")


#: the tilted groups, each the prefix of its scenarios' names ("rated_tilted_regulation_+0.4") and its figure's
#: file: the rated arm's (the ideal arm's "tilted" group is no longer evaluated)
TILTED_GROUPS = ("rated_tilted",)


def _terminated_over_tasks(k: int, n: int, tasks: int) -> str:
    """The legend's note on a configuration's ``k`` terminated episodes of ``n`` (its seeds on each of ``tasks``;
    a baseline's one episode per task: "terminated ×" when every one ended)."""
    if k and k == n == tasks:
        return ", terminated ×"
    return _terminated_note(k, n)


def tilted_figure(rows, angle: float = 0.4, group: str = "rated_tilted"):
    """Force and path on a wall tilted by ``angle`` (rad), scenarios ``{group}_{task}_{angle:+.1f}``: one line
    per configuration, as in :func:`force_figure` (a learned configuration's median over its seeds with a
    band from their min to their max in force, while at least half of them run, then each seed that runs on
    thin; its path the median of its seeds' positions at each instant), one legend entry per configuration
    with its terminated episodes over both tasks; None when neither task ran at that angle.  The wall's
    pose is a known fixture: the references (fd along its normal, xd along it) use its normal."""
    order = _order(rows)
    ran = {task: _episode_rows(rows, f"{group}_{task}_{angle:+.1f}") for task in ("regulation", "tracking")}
    ran = {task: every for task, every in ran.items() if any(r["policy"] != "position_only" for r in every)}
    if not ran:
        return None
    # one task alone gets a wider column than half of two: the legend below needs two columns of labels
    fig, axes = plt.subplots(2, len(ran), figsize=(13.0 if len(ran) > 1 else 8.0, TILTED_PANELS_HEIGHT),
                             layout="constrained", squeeze=False)  # fmt: skip
    members: dict[str, dict[str, list[dict[str, Any]]]] = {}  # configuration -> task -> its rows
    for task, every in ran.items():
        for r in every:
            if r["policy"] != "position_only":  # 45 N: off the force axis
                members.setdefault(configuration_of(r["policy"]), {}).setdefault(task, []).append(r)
    ran_on: dict[str, dict[str, int]] = {}  # configuration -> task -> its seeds drawn thin
    head: dict[str, Any] = {}
    along = np.array([-np.sin(angle), np.cos(angle)])  # the wall's tangent, its normal turned by +90°
    line = np.asarray(NOMINAL_WALL_POINT) + np.outer(np.linspace(-0.5, 0.5, 2), along)
    for col, task in enumerate(ran):
        path_ax, force_ax = axes[0, col], axes[1, col]
        head.setdefault(f"wall, normal at {angle:+.1f} rad", path_ax.plot(line[:, 0], line[:, 1], color="saddlebrown",
                                                                        lw=3, alpha=0.6)[0])  # fmt: skip
        records = [r["record"] for by_task in members.values() for r in by_task.get(task, [])]
        if not records:
            continue
        dt = float(np.median(np.diff(records[0]["time"])))
        grid = np.arange(0.0, max(float(rec["time"][-1]) for rec in records) + 0.5 * dt, dt)
        for config, by_task in members.items():
            seeds = by_task.get(task, [])
            if not seeds:
                continue
            st = _style(seeds[0]["policy"], order)
            line_kw = dict(color=st["color"], ls=st["ls"], lw=st["lw"] if seeds[0]["policy"] in STYLES else 1.7,
                           gid=config)  # fmt: skip
            k = len(seeds)
            recs = [r["record"] for r in seeds]
            names = [r["policy"] for r in seeds]
            force = np.array([_on_grid(grid, rec["time"], rec["force"]) for rec in recs])
            thin = _draw_configuration(force_ax, grid, force, k, line_kw, names)
            ran_on.setdefault(config, {})[task] = len(thin)
            # the path: the median of the seeds' x and of their y at each instant, on the force's rule
            xs, ys = (np.array([_on_grid(grid, rec["time"], rec["position"][:, j]) for rec in recs]) for j in (0, 1))
            (mx, *_, thin_x), (my, *_, thin_y) = _quorum_curves(xs, k), _quorum_curves(ys, k)
            path_ax.plot(mx, my, **line_kw)
            for i in thin_x:
                path_ax.plot(thin_x[i], thin_y[i], color=st["color"], gid=names[i], **THIN_LINE)
            for rec in recs:
                _mark_end(path_ax, rec, rec["position"][:, 0], rec["position"][:, 1], st["color"])
                _mark_end(force_ax, rec, rec["time"], rec["force"], st["color"])
        # the references of the task's longest record (position only's, where it ran: a terminated one's end early)
        ref = max((r["record"] for r in ran[task]), key=lambda rec: float(rec["time"][-1]))
        marks = path_ax.plot(ref["position_desired"][:, 0], ref["position_desired"][:, 1], "k+", ms=8,
                             markevery=max(1, len(ref["time"]) // 30))[0]  # fmt: skip
        head.setdefault("reference", marks)
        desired = force_ax.plot(ref["time"], ref["force_desired"], color="k", lw=0.8, alpha=0.7)[0]
        head.setdefault("desired normal force", desired)
        path_ax.set(title=f"{task}: tip path", xlabel="x (m)", ylabel="y (m)")
        path_ax.set_aspect("equal", adjustable="datalim")  # true geometry, the panel filled
        force_ax.set(title=f"{task}: force along the wall's normal", xlabel="time (s)", ylabel="f·n (N)",
                     ylim=(0, 40))  # fmt: skip
        for ax in (path_ax, force_ax):
            _tidy(ax)
    # one entry per configuration: its terminated episodes counted over the tasks it ran (the legend's title says)
    handles, labels, banded = list(head.values()), list(head), False
    for config, by_task in members.items():
        policy = next(iter(by_task.values()))[0]["policy"]
        st = _style(policy, order)
        seeds = max(len(v) for v in by_task.values())
        episodes = sum(len(v) for v in by_task.values())
        ended = sum(bool(r["record"].get("terminated")) for v in by_task.values() for r in v)
        learned = policy not in STYLES
        label = st["label"] if not learned else (f"{config}: median of {seeds} seeds" if seeds > 1 else policy)
        labels.append(label + _terminated_over_tasks(ended, episodes, len(by_task)))
        proxy = Line2D([], [], color=st["color"], ls=st["ls"], lw=st["lw"] if not learned else 1.7)
        handles.append((Patch(color=st["color"], alpha=0.18, lw=0), proxy) if seeds > 1 else proxy)
        banded |= seeds > 1
        if any(ran_on.get(config, {}).values()) and seeds > 1:
            handles.append(Line2D([], [], color=st["color"], **THIN_LINE))
            labels.append(_ran_on_label(config, ran_on[config], seeds))
    notes = [BAND_NOTE] if banded else []
    if len(ran) > 1:
        notes.append("k of n terminated: of a configuration's episodes on both tasks")
    # below, clear of the title
    _legend_below(fig, handles, labels, 1 + len(ran), TILTED_PANELS_HEIGHT, fontsize=8.5,
                    handler_map={tuple: HandlerTuple(ndivide=1)}, title_fontsize=8.5,
                    title="\n".join(notes) or None)  # fmt: skip
    arm = ", the rated arm" if group.startswith("rated") else ""
    fig.suptitle(f"A wall tilted {angle:+.1f} rad (its pose known to the references){arm}")
    return fig


def plot_tilted(rows, out: Path, angle: float = 0.4, group: str = "rated_tilted") -> Path | None:
    """:func:`tilted_figure` into ``out/{group}.png`` (None when the group's scenarios did not run)."""
    fig = tilted_figure(rows, angle, group)
    return None if fig is None else _save(fig, out, f"{group}.png")


#: the upright scenarios of the paired figure, top to bottom (the names note above RANDOMIZED_GROUPS says
#: which)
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
    fig, axes = plt.subplots(
        nrows,
        ncols,
        figsize=(6.2 * ncols, (0.55 * len(scenarios) + 1.6) * nrows + 0.6),
        sharey=True,
        layout="constrained",
        squeeze=False,
    )
    for ax in axes.flat[len(baselines) :]:
        ax.set_visible(False)
    step = 0.8 / len(configs)
    handles = {}
    for ax, baseline in zip(axes.flat, baselines):
        for ci, config in enumerate(configs):
            color = _style(config, configs)["color"]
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
                ax.text(
                    0.0,
                    si,
                    f"no common contact with {baseline.replace('_', ' ')}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="0.4",
                )
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xscale("symlog", linthresh=10.0)  # a few per cent and the from-scratch agents' hundreds
        low, high = ax.get_xlim()
        ticks = [v for v in (-50, -10, -5, 0, 5, 10, 100, 1000) if low <= v <= high]
        ax.set_xticks(ticks, [f"{v:+d} %" if v else "0" for v in ticks], fontsize=7)
        ax.set(title=f"against {baseline.replace('_', ' ')}", xlabel="RMS force error, learned against baseline")
        ax.grid(alpha=0.3, axis="x")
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
    return None if fig is None else _save(fig, out, "paired.png")


def plot_all(rows, out: Path, run_dirs=(), paired=None, gaps=None, workers: int = 1,
             metric: str = HEADLINE) -> list[Path]:  # fmt: skip
    """Every figure whose scenarios were run, the training curves of the agents' ``run_dirs`` and,
    given a run's ``paired_comparisons`` and ``gap_closed``, the paired and the gap figures; drawn on
    ``workers`` forked processes side by side (each figure whole in one).

    Each scenario of FORCE_TITLES with records gets two force figures: ``{scenario}_force.png``, the
    README's handful (:func:`readme_policies`), and ``{scenario}_force_all.png``, every configuration.
    The randomized figure plots ``metric``."""
    out.mkdir(parents=True, exist_ok=True)
    groups = {r["group"] for r in rows}
    recorded = {r["scenario"] for r in rows if "record" in r}
    figures = []  # the most panels first, so that the workers finish together
    if set(RANDOMIZED_GROUPS) & groups:
        figures.append(lambda: plot_randomized(rows, out, metric))
    figures.append(lambda: plot_paired(paired or [], out))
    for group in (g for g in TILTED_GROUPS if g in groups):
        figures.append(lambda g=group: plot_tilted(rows, out, group=g))
    for scenario in (s for s in FORCE_TITLES if s in recorded):
        figures.append(lambda s=scenario: plot_force(rows, out, s, f"{s}_force_all.png"))
        figures.append(lambda s=scenario: plot_force(rows, out, s, f"{s}_force.png", readme_policies(rows, s)))
    if {"regulation", "tracking"} & groups:
        figures.append(lambda: plot_paths(rows, out))
    if "sensitivity" in groups:
        figures.append(lambda: plot_sensitivity(rows, out))
    figures.append(lambda: plot_training_curves(run_dirs, out))
    figures.append(lambda: plot_gap(gaps or [], out))
    global _FIGURES
    workers = max(1, min(int(workers), len(figures)))
    if workers == 1:
        made = [draw() for draw in figures]
    else:
        _FIGURES = figures  # the children inherit them at the fork: nothing is pickled but the paths back
        try:
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                made = pool.map(_draw, range(len(figures)), chunksize=1)
        finally:
            _FIGURES = []
    return [path for path in made if path is not None]


_FIGURES: list = []


def _draw(index: int) -> Path | None:
    return _FIGURES[index]()


#: the scenarios of the gap figure, top to bottom (the names note above RANDOMIZED_GROUPS says which)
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


def gap_figure(gaps: list[dict[str, Any]]):
    """The fraction of the headroom from the best classical baseline to the ceiling that each configuration closes, per scenario,
    with its paired 95 % interval (:func:`rcforce_gym.measurement.statistics.gap_closed`); None without one."""
    entries = [g for g in gaps if g["fraction"] is not None and g["scenario"] in GAP_SCENARIOS]
    if not entries:
        return None
    scenarios = [s for s in GAP_SCENARIOS if any(g["scenario"] == s for g in entries)]
    configs = list(dict.fromkeys(g["configuration"] for g in entries))
    cell = {(g["configuration"], g["scenario"]): g for g in entries}
    fig, ax = plt.subplots(figsize=(8.5, 0.6 * len(scenarios) + 2.0), layout="constrained")
    step = 0.8 / len(configs)
    for ci, config in enumerate(configs):
        color = STYLES[config]["color"] if config in STYLES else _style(config, configs)["color"]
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
    return None if fig is None else _save(fig, out, "gap.png")


def training_figure(run_dirs, references: bool = True):
    """Per configuration: validation RMS force error and return against env steps, each seed a thin
    line, the mean over seeds bold (on a common step grid).  From each run folder's curve.csv.
    With ``references`` the analytic baselines' scores on the same validation episodes are drawn
    as horizontal lines: agent.json's ``validation_baselines`` (train.py records them), else
    nothing for a run without them.  None when no run folder has a curve."""
    curves: dict[str, list[tuple[str, np.ndarray]]] = {}
    recorded: dict[str, dict[str, float] | None] = {}  # agent.json's validation_baselines, per configuration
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
    if not curves:
        return None
    # the baselines on each configuration's validation episodes, as train.py recorded them beside the curve
    scores = {config: recorded[config] for config in curves if references and recorded[config] is not None}
    fig, axes = plt.subplots(len(curves), 2, figsize=(11, 3.2 * len(curves) + 0.6), squeeze=False, layout="constrained")
    for row, (config, seeds) in zip(axes, sorted(curves.items())):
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
    return None if fig is None else _save(fig, out, "training_curves.png")
