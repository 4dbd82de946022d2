"""The force figure of one scenario (the paper's Figs. 3, 5 and 6 on the ideal arm, and the rated arm's
regulation and tracking): the normal force over the whole episode and over the first 100 ms after contact."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D

from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.measurement.statistics import TERMINATED_RMS
from rcforce_gym.outputs.plots import common  # common.save by its module: one patch of it reaches every figure
from rcforce_gym.outputs.plots.common import (
    BAND_NOTE,
    also_label,
    draw_configuration,
    drop_shared,
    episode_rows,
    is_baseline,
    legend_below,
    median_entries,
    median_label,
    median_line_kw,
    on_grid,
    policy_order,
    terminated_note,
    tidy,
)
from rcforce_gym.policies import registry
from rcforce_gym.policies.registry import configuration_of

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
#: the height (in) of a force figure above its legend's rows (and its title)
FORCE_PANELS_HEIGHT = 4.2
#: the target fd's line (under the curves that reach it)
TARGET_KW = dict(color="k", lw=1.0, alpha=0.8, zorder=1.5)
#: the zoomed panel's line at 0 ms, each record's first contact sample (labelled on the panel)
CONTACT_KW = dict(color="saddlebrown", lw=1.0, alpha=0.6)
CONTACT_LABEL = "first contact"


def readme_policies(rows, scenario: str, learned: int = README_LEARNED, metric: str = HEADLINE) -> list[str]:
    """The configurations of the README's force figure of ``scenario``: the README_BASELINES that ran and
    the ``learned`` learned configurations with the lowest mean ``metric`` over their seeds there (a
    terminated episode counts as TERMINATED_RMS, as in the training curves; a base law is no learned
    configuration)."""
    episode = episode_rows(rows, scenario)
    ran = {configuration_of(r["policy"]) for r in episode}
    scores: dict[str, list[float]] = {}
    for r in episode:
        if is_baseline(r["policy"]) or registry.kind_of(r["policy"]) != "learned":
            continue
        value = TERMINATED_RMS if r.get("terminated") else r.get(metric)
        scores.setdefault(configuration_of(r["policy"]), []).append(np.inf if value is None else float(value))
    best = sorted(scores, key=lambda c: (float(np.mean(scores[c])), c))[: max(0, int(learned))]
    return [b for b in README_BASELINES if b in ran] + best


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


def _configurations(rows, scenario: str, policies: Sequence[str] | None) -> dict[str, list[dict[str, Any]]]:
    """The rows of ``scenario``'s recorded episode by configuration, those of ``policies`` (configurations or
    seeds' names) where given."""
    wanted = None if policies is None else set(policies)
    configs: dict[str, list[dict[str, Any]]] = {}
    for r in episode_rows(rows, scenario):
        config = configuration_of(r["policy"])
        if wanted is None or config in wanted or r["policy"] in wanted:
            configs.setdefault(config, []).append(r)
    return configs


def _zoom_stack(members, zoom_grid: np.ndarray) -> tuple[list[np.ndarray], list[str], int]:
    """Each member's force on ``zoom_grid`` in time from its own first contact; the names of those that
    touched; and how many never did."""
    stack, touched, lost = [], [], 0
    for r in members:
        rec, k = r["record"], _first_contact(r["record"])
        if k is None:
            lost += 1
            continue
        stack.append(on_grid(zoom_grid, rec["time"] - rec["time"][k], rec["force"]))
        touched.append(r["policy"])
    return stack, touched, lost


def _mark_force_ends(whole, zoom, ended, color) -> None:
    """The × where each terminated seed's episode ended, in both panels (the zoom's where within its window)."""
    for r in ended:
        rec = r["record"]
        whole.plot(rec["time"][-1], rec["force"][-1], "x", color=color, ms=9, mew=2.2)
        k = _first_contact(rec)
        if k is not None and rec["time"][-1] - rec["time"][k] <= ZOOM_WINDOW_S[1]:
            zoom.plot(1e3 * (rec["time"][-1] - rec["time"][k]), rec["force"][-1], "x", color=color, ms=9, mew=2.2)


def _draw_force_configuration(whole, zoom, grids, config: str, members, order, scenario: str, also=None):
    """One configuration's force in both panels (``grids``: the whole episode's and the zoom's, s); returns its
    legend entries (handles, labels; the base laws it stands for, ``also``, named in its label) and the values
    drawn in each panel (the thin lines too)."""
    whole_grid, zoom_grid = grids
    policy = members[0]["policy"]
    line_kw = median_line_kw(policy, config, order)
    ended = [r for r in members if r["record"].get("terminated")]
    whole_stack = np.array([on_grid(whole_grid, r["record"]["time"], r["record"]["force"]) for r in members])
    zoom_stack, touched, lost = _zoom_stack(members, zoom_grid)
    n = len(members)
    drawn: dict[str, list[np.ndarray]] = {"whole": [], "zoom": []}
    ran_on = 0
    panels = (("whole", whole, whole_grid, whole_stack, 1.0, [r["policy"] for r in members]),
              ("zoom", zoom, zoom_grid, zoom_stack, 1e3, touched))  # fmt: skip
    for key, ax, grid, stack, scale, names in panels:
        if len(stack) == 0:
            continue
        stack = np.asarray(stack)
        thin = draw_configuration(ax, scale * grid, stack, n, line_kw, names)
        if key == "whole":
            ran_on = len(thin)
        drawn[key].append(stack.ravel())
    _mark_force_ends(whole, zoom, ended, line_kw["color"])
    label = also_label(median_label(policy, config, n, order), config, also or {})
    label += terminated_note(len(ended), n) + (", no contact" if lost == n else "")
    handles, labels = median_entries(line_kw, label, config, n, {scenario: ran_on})
    return handles, labels, drawn


def _draw_target(whole, zoom, zoom_grid: np.ndarray, records, first) -> tuple[float, str]:
    """The target fd from contact on, in both panels; returns its largest value (N) and its legend label.

    One constant for every record of a regulation (a line across the episode); a tracking's sine starts at each
    record's own contact, so the whole-episode panel shows one record's (the first that touched) and the zoomed
    panel, in time from contact, is every record's."""
    target_max = float(max(np.max(rec["force_desired"]) for rec in records))
    touched = [(rec, k) for rec in records if (k := _first_contact(rec)) is not None]
    constant = bool(touched) and all(np.allclose(rec["force_desired"][k:], target_max) for rec, k in touched)
    if constant:
        whole.axhline(target_max, **TARGET_KW)
        target = f"target fd = {target_max:g} N"
    elif touched:
        rec, k = touched[0]
        whole.plot(rec["time"][k:], rec["force_desired"][k:], **TARGET_KW)
        target = f"target fd\n(left: for contact at {rec['time'][k]:.3f} s)"
    else:
        whole.plot(first["time"], first["force_desired"], **TARGET_KW)
        target = "target fd"
    if touched:
        rec, k = touched[0]
        zoom.plot(1e3 * zoom_grid, on_grid(zoom_grid, rec["time"] - rec["time"][k], rec["force_desired"]), **TARGET_KW)
    return target_max, target


def _finish_force_axes(whole, zoom, drawn: dict[str, list[np.ndarray]], target_max: float, span: float) -> None:
    """Both panels' limits (the whole episode's cut at FORCE_AXIS_CAP × the target, and saying so), labels and titles."""
    limits, capped = _force_ylim(drawn["whole"], target_max, FORCE_AXIS_CAP)
    whole.set_ylim(*limits)
    if capped:
        whole.text(0.99, 0.98, f"axis cut at {FORCE_AXIS_CAP:g} × the target", transform=whole.transAxes,
                   ha="right", va="top", fontsize=8, color="0.35")  # fmt: skip
    if drawn["zoom"]:
        zoom.set_ylim(*_force_ylim(drawn["zoom"], target_max, None)[0])
    zoom.axvline(0.0, **CONTACT_KW)
    zoom.text(1.0, 0.97, CONTACT_LABEL, transform=zoom.get_xaxis_transform(), rotation=90, ha="left", va="top",
              fontsize=8, color=CONTACT_KW["color"], bbox=dict(fc="white", ec="none", alpha=0.8, pad=0.5))  # fmt: skip
    whole.set(xlim=(0.0, span), xlabel="time (s)", ylabel="normal force f (N)", title="Whole episode")
    zoom.set(xlim=(1e3 * ZOOM_WINDOW_S[0], 1e3 * ZOOM_WINDOW_S[1]), xlabel="time after first contact (ms)",
             ylabel="normal force f (N)", title=f"The first {1e3 * ZOOM_WINDOW_S[1]:.0f} ms after contact")  # fmt: skip
    for ax in (whole, zoom):
        tidy(ax)
        ax.title.set_fontsize(10.5)


def force_figure(rows, scenario: str, policies: Sequence[str] | None = None, title: str | None = None):
    """The normal force of ``scenario``: one line per configuration (a learned configuration's median over
    its seeds, a band from their min to their max, drawn while at least :func:`~.common.median_quorum` of them
    run, then each seed that runs on a thin line of its colour; a baseline its own line), over the whole episode
    and, beside it, over the first 100 ms after contact (each record's time from its own first contact
    sample, so every impact lines up at 0 ms, its first contact marked), the target fd in black.  A base law
    whose every row an earlier configuration's equals is drawn once, as that one, named in its label.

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
    configs, also = drop_shared(_configurations(rows, scenario, policies), episode_rows(rows, scenario))
    if not configs:
        return None
    order = policy_order(rows)
    # the panels keep their height above the legend's rows (:func:`legend_below` sets the figure's)
    fig, (whole, zoom) = plt.subplots(1, 2, figsize=(12, FORCE_PANELS_HEIGHT), layout="constrained",
                                      gridspec_kw=dict(width_ratios=(1.25, 1.0)))  # fmt: skip
    first = next(iter(configs.values()))[0]["record"]
    dt = float(np.median(np.diff(first["time"])))
    span = max(float(r["record"]["time"][-1]) for members in configs.values() for r in members)
    grids = (np.arange(0.0, span + 0.5 * dt, dt), np.arange(ZOOM_WINDOW_S[0], ZOOM_WINDOW_S[1] + 0.5 * dt, dt))
    handles, labels, drawn = [], [], {"whole": [], "zoom": []}
    for config, members in configs.items():
        entries, names, values = _draw_force_configuration(whole, zoom, grids, config, members, order, scenario, also)
        handles += entries
        labels += names
        for key in drawn:
            drawn[key] += values[key]
    records = [r["record"] for members in configs.values() for r in members]
    target_max, target = _draw_target(whole, zoom, grids[1], records, first)
    handles.append(Line2D([], [], color="k", lw=1.0, alpha=0.8))
    labels.append(target)
    _finish_force_axes(whole, zoom, drawn, target_max, span)
    seeds = {int(r.get("seed") or 0) for r in rows if r["scenario"] == scenario and "record" in r}
    suffix = f" (episode seed {min(seeds)})" if len(seeds) > 1 else ""
    fig.suptitle((title or FORCE_TITLES.get(scenario, scenario)) + suffix, fontsize=12)
    # below the panels: they keep the figure's width, and the title above cannot meet the legend
    banded = any(len(members) > 1 for members in configs.values())
    legend_below(fig, handles, labels, 3, FORCE_PANELS_HEIGHT, handler_map={tuple: HandlerTuple(ndivide=1)},
                 title=BAND_NOTE if banded else None, title_fontsize=8.5)  # fmt: skip
    return fig


def plot_force(rows, out: Path, scenario: str, filename: str | None = None, policies: Sequence[str] | None = None,
               title: str | None = None) -> Path | None:  # fmt: skip
    """:func:`force_figure` of ``scenario`` into ``out/filename`` (default ``{scenario}_force.png``), or None
    when the scenario has no records."""
    fig = force_figure(rows, scenario, policies, title)
    return None if fig is None else common.save(fig, out, filename or f"{scenario}_force.png")
