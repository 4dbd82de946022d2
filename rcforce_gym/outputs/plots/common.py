"""What every figure shares: the policies' line styles, the legends outside the axes, the saving, and a
configuration's curve over its seeds (the median and its band while a quorum of seeds runs, then thin lines).

A policy's style is its declaration's (:mod:`rcforce_gym.policies.registry`), read through :func:`is_baseline` and
:func:`style_of` alone; a name nobody declared raises :class:`~rcforce_gym.policies.registry.UndeclaredPolicy`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from rcforce_gym.measurement.metrics import METRIC_NAMES
from rcforce_gym.outputs.text import also_named, shared_laws
from rcforce_gym.policies import registry
from rcforce_gym.policies.registry import BASE_SUFFIX, configuration_of

#: the colours of the learned configurations, by their sorted order among a run's (a baseline's style is its
#: declaration's: rcforce_gym.policies.baselines); none within 0.2 (RGB distance) of another or of a baseline's
LEARNED_COLORS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "magenta", "teal", "darkgoldenrod")
#: a learned configuration's line style and dot marker, by how many times its index went round LEARNED_COLORS (so
#: that an eighth configuration differs from the first in style where it shares its colour)
LEARNED_LINES = ("-", "--", "-.")
LEARNED_MARKERS = ("o", "s", "^")
#: a learned correction's base law (``{configuration}_base``): its configuration's colour, dotted (sparser, then
#: dash-dotted, as its configuration's style goes round), a diamond dot (then a down triangle, a plus)
BASE_LAW_LINES = (":", (0, (1, 4)), (0, (3, 2, 1, 2, 1, 2)))
BASE_LAW_MARKERS = ("D", "v", "P")
BASE_LAW_LW = 1.5
#: a reference row that is no base law (the ceiling: drawn in no figure, styled all the same)
REFERENCE_STYLE = dict(color="0.2", ls="-", lw=1.0)
#: a legend with more entries than this goes outside the axes
LEGEND_INSIDE_MAX = 6
#: the dpi of the saved PNGs
DPI = 120
#: a seed that runs on after its configuration's median stops: a thin line of the configuration's colour
THIN_LINE = dict(ls="-", lw=0.9, alpha=0.85)
#: the title of a legend whose figure draws a configuration's median and band
BAND_NOTE = "band: min to max over seeds; a median only while at least half of them (and two) run"
#: the line width (pt) of a learned configuration's median, in the force and the tilted figures
LEARNED_MEDIAN_LW = 1.7


def is_baseline(policy: str) -> bool:
    """Whether ``policy`` is drawn as a baseline: a classical or privileged policy, in its declared style.  A learned
    configuration (and a learned correction's base law, a reference row of it) is drawn in a LEARNED_COLORS colour,
    its seeds' median, and may be one of the README's learned configurations
    (:func:`~rcforce_gym.outputs.plots.force.readme_policies`); an undeclared name raises."""
    return registry.declared(policy).kind in registry.DRAWN_OWN_STYLE


def learned_configurations(policies) -> list[str]:
    """The sorted learned configurations of the policies, a base law's (``{configuration}_base``) among them: the
    order their colours follow, the same in every figure of a run."""
    configs = set()
    for p in policies:
        if is_baseline(p):
            continue
        kind = registry.kind_of(p)
        if kind == "learned":
            configs.add(configuration_of(p))
        elif p.endswith(BASE_SUFFIX):
            configs.add(p[: -len(BASE_SUFFIX)])
    return sorted(configs)


def _learned_index(config: str, order: Sequence[str]) -> int:
    """``config``'s place among the learned configurations of ``order`` (past them where it is not one)."""
    configs = learned_configurations(order)
    return configs.index(config) if config in configs else len(configs)


def style_of(policy: str, order: Sequence[str]) -> dict[str, Any]:
    """A baseline's own style; learned agents one colour per configuration (its seeds share it), in the sorted order
    of the configurations in ``order`` (every policy of the run, so that a configuration keeps its colour in every
    figure), solid (dashed, then dash-dotted, once the colours went round); a learned correction's base law its
    configuration's colour, dotted.  No two names of ``order`` get the same colour and line style."""
    if is_baseline(policy):
        return dict(registry.declared(policy).style)
    kind = registry.kind_of(policy)
    if kind == "reference" and not policy.endswith(BASE_SUFFIX):
        return dict(REFERENCE_STYLE, label=policy)
    base = kind == "reference"
    index = _learned_index(policy[: -len(BASE_SUFFIX)] if base else configuration_of(policy), order)
    lines, lw = (BASE_LAW_LINES, BASE_LAW_LW) if base else (LEARNED_LINES, 1.6)
    ls = lines[index // len(LEARNED_COLORS) % len(lines)]
    return dict(color=LEARNED_COLORS[index % len(LEARNED_COLORS)], ls=ls, lw=lw, label=policy)


def marker_of(policy: str, order: Sequence[str]) -> str:
    """The dot a dot plot draws ``policy`` with: a circle; a base law's a diamond; past LEARNED_COLORS' first round a
    square, then a triangle (a base law's a down triangle, then a plus).  With :func:`style_of`'s colour, unique in
    ``order``."""
    if is_baseline(policy):
        return "o"
    if registry.kind_of(policy) == "reference" and not policy.endswith(BASE_SUFFIX):
        return "o"
    base = registry.kind_of(policy) == "reference"
    index = _learned_index(policy[: -len(BASE_SUFFIX)] if base else configuration_of(policy), order)
    markers = BASE_LAW_MARKERS if base else LEARNED_MARKERS
    return markers[index // len(LEARNED_COLORS) % len(markers)]


def shared_laws_of(rows) -> dict[str, str]:
    """The base laws whose every row of ``rows`` (every metric, episode by episode) an earlier configuration's
    equals (:func:`rcforce_gym.outputs.text.shared_laws`), with that configuration: a figure draws the two once,
    named together (:func:`also_label`)."""
    values: dict[str, dict[Any, tuple]] = {}
    kinds: dict[str, str] = {}
    for r in rows:
        config = configuration_of(r["policy"])
        kinds.setdefault(config, registry.kind_of(r["policy"]))
        key = (r["scenario"], r.get("seed"), r["policy"] if kinds[config] == "learned" else None)
        values.setdefault(config, {})[key] = tuple(_number(r.get(m)) for m in METRIC_NAMES)
    return shared_laws(values, kinds)


def _number(value) -> float | None:
    """A row's metric as a number, None where it has none (undefined, or not a number: NaN)."""
    return None if value is None or not np.isfinite(value) else float(value)


def also_label(label: str, config: str, also: dict[str, list[str]]) -> str:
    """``label`` with the base laws ``config`` stands for (:func:`shared_laws_of`, turned round) named after it."""
    return f"{label} (= {', '.join(also[config])})" if also.get(config) else label


def drop_shared(configs: dict[str, Any], rows) -> tuple[dict[str, Any], dict[str, list[str]]]:
    """``configs`` (configuration -> what a figure draws of it) without the base laws another of them stands for
    (:func:`shared_laws_of` over ``rows``), and each remaining configuration's base laws, for its label."""
    shared = {a: c for a, c in shared_laws_of(rows).items() if a in configs and c in configs}
    return {c: v for c, v in configs.items() if c not in shared}, also_named(shared)


def policy_order(rows) -> list[str]:
    """Every policy of the rows, in their order (the runner's: baselines first)."""
    return list(dict.fromkeys(r["policy"] for r in rows))


def save(fig, out: Path, name: str) -> Path:
    """Write the figure (laid out by its own layout engine, else tight) at DPI and close it."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def outside_legend(fig, handles, labels, where: str = "right", **kwargs):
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


def legend_below(fig, handles, labels, ncol: int, panels_height: float, row_height: float = 0.22, **kwargs):
    """A legend below the panels in at most ``ncol`` columns, as many as fit the figure's width (a long label
    widens its column: the legend would run off the image), the figure ``panels_height`` (in) tall plus
    ``row_height`` (in) for each of the legend's rows and its title's lines."""
    title_lines = len(kwargs["title"].splitlines()) if kwargs.get("title") else 0
    renderer = fig.canvas.get_renderer()
    for columns in range(max(1, ncol), 0, -1):
        rows = -(-len(labels) // columns) + title_lines
        fig.set_figheight(panels_height + row_height * rows)
        legend = outside_legend(fig, handles, labels, "below", ncol=columns, **kwargs)
        if columns == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            return legend
        legend.remove()


def tidy(ax) -> None:
    """The house's grid and tick labels."""
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=9)


def mark_end(ax, rec, x, y, color) -> None:
    """An × where a terminated episode ended (unsafe force or unstable simulation)."""
    if rec.get("terminated"):
        ax.plot(x[-1], y[-1], "x", color=color, ms=11, mew=2.5)


def records_of(rows, scenario: str) -> dict[str, dict[str, Any]]:
    """The record of each policy of ``scenario``, by policy (the last row's, where several carry one)."""
    return {r["policy"]: r["record"] for r in rows if r["scenario"] == scenario and "record" in r}


def episode_rows(rows, scenario: str) -> list[dict[str, Any]]:
    """The rows of ``scenario`` that carry a record, of one episode: the lowest env seed (the same episode
    for every policy, when a scenario records several)."""
    recorded = [r for r in rows if r["scenario"] == scenario and "record" in r]
    if not recorded:
        return []
    first = min(int(r.get("seed") or 0) for r in recorded)
    return [r for r in recorded if int(r.get("seed") or 0) == first]


def seed_counts(policies) -> dict[str, int]:
    """How many of the policies each configuration has."""
    counts: dict[str, int] = {}
    for p in policies:
        counts[configuration_of(p)] = counts.get(configuration_of(p), 0) + 1
    return counts


def labelled_once(policy: str, order: list[str], counts: dict[str, int], seen: set[str]) -> dict[str, Any]:
    """:func:`style_of`, labelled on a configuration's first seed only ("ppo_gains (3 seeds)"), so that a
    legend has one entry per configuration."""
    st = style_of(policy, order)
    config = configuration_of(policy)
    if not is_baseline(policy):
        st.update(lw=1.1, label=f"{config} ({counts[config]} seeds)" if counts[config] > 1 else policy)
    if config in seen:
        st["label"] = None
    seen.add(config)
    return st


def terminated_note(n_terminated: int, n: int) -> str:
    """The legend's note on ``n_terminated`` of ``n`` episodes terminated ("" when none)."""
    if not n_terminated:
        return ""
    return ", terminated ×" if n == 1 else f", {n_terminated} of {n} terminated ×"


def terminated_over_tasks(k: int, n: int, tasks: int) -> str:
    """The legend's note on a configuration's ``k`` terminated episodes of ``n`` (its seeds on each of ``tasks``;
    a baseline's one episode per task: "terminated ×" when every one ended)."""
    if k and k == n == tasks:
        return ", terminated ×"
    return terminated_note(k, n)


def on_grid(grid: np.ndarray, t: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``f(t)`` interpolated onto ``grid``, NaN outside the record's time span (a terminated record ends early)."""
    inside = (grid >= t[0] - 1e-9) & (grid <= t[-1] + 1e-9)
    return np.where(inside, np.interp(grid, t, f), np.nan)


def spread(stack: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, min and max over seeds (axis 0), ignoring the NaN after a record's end (a column with no
    value stays NaN: matplotlib leaves a gap; nothing here is saved as a number)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns past every seed's end
        return np.nanmedian(stack, axis=0), np.nanmin(stack, axis=0), np.nanmax(stack, axis=0)


def median_quorum(n: int) -> int:
    """How many of a configuration's ``n`` seeds must still run for its median to be drawn: half of them,
    rounded up, and never fewer than two (a median of one seed is that seed)."""
    return 1 if n <= 1 else max(2, -(-n // 2))


def quorum_curves(stack: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """A configuration's median, min and max over its seeds (the rows of ``stack``, NaN where a seed has no
    value), each NaN wherever fewer than :func:`median_quorum` of its ``n`` seeds run; and, for each seed
    that runs on after the median's last column, that seed's values from that column on (NaN before), so
    that its thin line continues the median where the median stops."""
    stack = np.atleast_2d(np.asarray(stack, dtype=float))
    running = np.isfinite(stack).sum(axis=0)
    quorum = running >= median_quorum(n)
    middle, low, high = (np.where(quorum, v, np.nan) for v in spread(stack))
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


def draw_configuration(
    ax, x: np.ndarray, stack: np.ndarray, n: int, line_kw: dict[str, Any], names: Sequence[str] | None = None
) -> dict[int, np.ndarray]:
    """One configuration's curve on ``ax`` against ``x``: its seeds' median (``line_kw``) and a band from their
    min to their max while at least :func:`median_quorum` of its ``n`` seeds run (:func:`quorum_curves`),
    then each seed that runs on as a thin line of its colour (gid: the seed's name in ``names``, where
    given).  Returns those seeds' curves by their row."""
    middle, low, high, thin = quorum_curves(stack, n)
    if n > 1 and np.isfinite(low).any():
        ax.fill_between(x, low, high, color=line_kw["color"], alpha=0.18, lw=0)
    ax.plot(x, middle, **line_kw)
    for i, curve in thin.items():
        gid = names[i] if names is not None else None
        ax.plot(x, curve, color=line_kw["color"], gid=gid, **THIN_LINE)
    return thin


def median_line_kw(policy: str, config: str, order: Sequence[str]) -> dict[str, Any]:
    """The line of ``config``'s median (``policy`` one of its seeds): a baseline's own style, a learned
    configuration's colour at LEARNED_MEDIAN_LW; its gid the configuration."""
    st = style_of(policy, order)
    lw = st["lw"] if is_baseline(policy) else LEARNED_MEDIAN_LW
    return dict(color=st["color"], ls=st["ls"], lw=lw, gid=config)


def median_label(policy: str, config: str, n: int, order: Sequence[str]) -> str:
    """The legend's name of ``config``'s median over ``n`` seeds (``policy`` one of them): a baseline's label,
    else "config: median of n seeds" (one seed: its name)."""
    if is_baseline(policy):
        return style_of(policy, order)["label"]
    return f"{config}: median of {n} seeds" if n > 1 else policy


def ran_on_label(config: str, ran_on: dict[str, int], n: int) -> str:
    """The legend's entry for a configuration's seeds that ran on after its median stopped: ``ran_on`` is how
    many did in each task's panel (of a figure of one task, or of several: "in each task" when equal)."""
    counts = set(ran_on.values())
    if len(ran_on) == 1 or len(counts) == 1:
        where = " in each task" if len(ran_on) > 1 else ""
        return f"{config}: {counts.pop()} of {n} seeds ran on{where} (thin)"
    (task, k), *rest = [(task, k) for task, k in ran_on.items() if k]
    return f"{config}: {k} of {n} seeds ran on in {task}" + "".join(f", {k} in {t}" for t, k in rest) + " (thin)"


def median_entries(line_kw: dict[str, Any], label: str, config: str, n: int, ran_on: dict[str, int]):
    """A configuration's legend entries, as (handles, labels): its median's line (with its band's patch when
    ``n`` > 1 seeds) under ``label``, then, when some of its seeds ran on thin (``ran_on``, per task), theirs."""
    color = line_kw["color"]
    proxy = Line2D([], [], color=color, ls=line_kw["ls"], lw=line_kw["lw"])
    handles: list[Any] = [(Patch(color=color, alpha=0.18, lw=0), proxy) if n > 1 else proxy]
    labels = [label]
    if any(ran_on.values()) and n > 1:
        handles.append(Line2D([], [], color=color, **THIN_LINE))
        labels.append(ran_on_label(config, ran_on, n))
    return handles, labels
