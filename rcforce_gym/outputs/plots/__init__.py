"""Figures a reader of the paper recognises (Figs. 2–7), plus the rated benchmark's.

Each figure has a builder, ``*_figure(rows, ...)``, that returns the laid-out :class:`~matplotlib.figure.Figure`
(or None when its scenarios were not run), and a ``plot_*(rows, out, ...)`` that saves it into ``out``; the
tests check the builders' figures (every legend and label inside the image).  Every figure uses matplotlib's
constrained layout, so what a draw lays out is what the file holds, and a legend of more than a handful of
entries sits outside the axes.

By family: :mod:`.common` (styles, legends, saving, a configuration's median over its seeds), :mod:`.force`
(the force figure of a scenario), :mod:`.paper` (paths, the paper's force figures, sensitivity), :mod:`.rated`
(randomized, tilted), :mod:`.comparisons` (paired, gap) and :mod:`.training` (the training curves);
:func:`plot_all` draws them all.
"""

from __future__ import annotations

import multiprocessing
from pathlib import Path

from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.outputs.plots.common import (
    BAND_NOTE,
    LEARNED_COLORS,
    LEGEND_INSIDE_MAX,
    THIN_LINE,
    is_baseline,
    marker_of,
    median_quorum,
    style_of,
)
from rcforce_gym.outputs.plots.comparisons import (
    GAP_SCENARIOS,
    OFF_SCALE_NOTE,
    PAIRED_SCENARIOS,
    gap_figure,
    paired_figure,
    plot_gap,
    plot_paired,
)
from rcforce_gym.outputs.plots.force import (
    FORCE_TITLES,
    README_BASELINES,
    README_LEARNED,
    ZOOM_WINDOW_S,
    force_figure,
    plot_force,
    readme_policies,
)
from rcforce_gym.outputs.plots.paper import (
    paths_figure,
    plot_paths,
    plot_regulation_force,
    plot_sensitivity,
    plot_tracking_force,
    sensitivity_figure,
)
from rcforce_gym.outputs.plots.rated import (
    GROUP_TITLES,
    RANDOMIZED_GROUPS,
    TILTED_GROUPS,
    TILTED_MAX_SERIES,
    metric_label,
    plot_randomized,
    plot_tilted,
    randomized_figure,
    tilted_figure,
)
from rcforce_gym.outputs.plots.training import plot_training_curves, training_figure

__all__ = [
    "BAND_NOTE",
    "FORCE_TITLES",
    "GAP_SCENARIOS",
    "GROUP_TITLES",
    "LEARNED_COLORS",
    "LEGEND_INSIDE_MAX",
    "OFF_SCALE_NOTE",
    "PAIRED_SCENARIOS",
    "RANDOMIZED_GROUPS",
    "README_BASELINES",
    "README_LEARNED",
    "THIN_LINE",
    "TILTED_GROUPS",
    "TILTED_MAX_SERIES",
    "ZOOM_WINDOW_S",
    "force_figure",
    "gap_figure",
    "is_baseline",
    "marker_of",
    "median_quorum",
    "metric_label",
    "paired_figure",
    "paths_figure",
    "plot_all",
    "plot_force",
    "plot_gap",
    "plot_paired",
    "plot_paths",
    "plot_randomized",
    "plot_regulation_force",
    "plot_sensitivity",
    "plot_tilted",
    "plot_tracking_force",
    "plot_training_curves",
    "randomized_figure",
    "readme_policies",
    "sensitivity_figure",
    "style_of",
    "tilted_figure",
    "training_figure",
]


def _figures(rows, out: Path, run_dirs, paired, gaps, metric: str, every_configuration: bool = True) -> list:
    """plot_all's figures, each a call that draws and saves one (or returns None), the most panels first, so
    that the workers finish together."""
    groups = {r["group"] for r in rows}
    recorded = {r["scenario"] for r in rows if "record" in r}
    figures = []
    if set(RANDOMIZED_GROUPS) & groups:
        figures.append(lambda: plot_randomized(rows, out, metric))
    figures.append(lambda: plot_paired(paired or [], out))
    for group in (g for g in TILTED_GROUPS if g in groups):
        figures.append(lambda g=group: plot_tilted(rows, out, group=g))
    for scenario in (s for s in FORCE_TITLES if s in recorded):
        if every_configuration:
            figures.append(lambda s=scenario: plot_force(rows, out, s, f"{s}_force_all.png"))
        figures.append(lambda s=scenario: plot_force(rows, out, s, f"{s}_force.png", readme_policies(rows, s)))
    if {"regulation", "tracking"} & groups:
        figures.append(lambda: plot_paths(rows, out))
    if "sensitivity" in groups:
        figures.append(lambda: plot_sensitivity(rows, out))
    figures.append(lambda: plot_training_curves(run_dirs, out))
    figures.append(lambda: plot_gap(gaps or [], out))
    return figures


def plot_all(rows, out: Path, run_dirs=(), paired=None, gaps=None, workers: int = 1,
             metric: str = HEADLINE, every_configuration: bool = True) -> list[Path]:  # fmt: skip
    """Every figure whose scenarios were run, the training curves of the agents' ``run_dirs`` and,
    given a run's ``paired_comparisons`` and ``gap_closed``, the paired and the gap figures; drawn on
    ``workers`` forked processes side by side (each figure whole in one).

    Each scenario of FORCE_TITLES with records gets two force figures: ``{scenario}_force.png``, the
    README's handful (:func:`readme_policies`), and (``every_configuration``) ``{scenario}_force_all.png``, every
    configuration.  The randomized figure plots ``metric``."""
    out.mkdir(parents=True, exist_ok=True)
    figures = _figures(rows, out, run_dirs, paired, gaps, metric, every_configuration)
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
