"""Figures a reader of the paper recognises (Figs. 2–7), plus the randomized benchmark."""

from __future__ import annotations

import csv
import json
import multiprocessing
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from rcforce_gym.tasks import NOMINAL_WALL_POINT

from .statistics import TERMINATED_RMS, configuration_of

#: line style per baseline; learned agents get thin solid lines in other colours
STYLES = {
    "position_only": dict(color="0.55", ls=":", lw=1.5, label="position only"),
    "parallel": dict(color="tab:blue", ls="--", lw=1.8, label="parallel (dashed)"),
    "reaction_compensation": dict(color="tab:red", ls="-", lw=1.8, label="reaction compensation (solid)"),
    "stable_poles": dict(color="darkred", ls=":", lw=1.6, label="stable poles (RC's law, fixed poles)"),
    "impedance": dict(color="tab:olive", ls="-.", lw=1.4, label="impedance"),
    "admittance": dict(color="tab:pink", ls="-.", lw=1.4, label="admittance"),
    "hybrid": dict(color="tab:gray", ls="--", lw=1.4, label="hybrid (told the normal is x)"),
    "adaptive_poles": dict(color="navy", ls="--", lw=1.4, label="adaptive poles (wall identified, sensor tared)"),
    "oracle": dict(color="black", ls=":", lw=1.2, label="oracle (best fixed law told the wall)"),
}
LEARNED_COLORS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:cyan", "goldenrod", "crimson")


def _style(policy: str, order: list[str]) -> dict[str, Any]:
    """A baseline's own style; learned agents one colour per configuration (its seeds share it), in
    the sorted order of the configurations, as in :func:`plot_training_curves`."""
    if policy in STYLES:
        return dict(STYLES[policy])
    configs = sorted({configuration_of(p) for p in order if p not in STYLES})
    color = LEARNED_COLORS[configs.index(configuration_of(policy)) % len(LEARNED_COLORS)]
    return dict(color=color, ls="-", lw=1.1, label=policy)


def _save(fig, out: Path, name: str, fixed: bool = False) -> Path:
    """Write the figure (laid out tight unless it has a layout engine or a ``fixed`` grid)."""
    if fig.get_layout_engine() is None and not fixed:
        fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _mark_end(ax, rec, x, y, color) -> None:
    """An × where a terminated episode ended (unsafe force or unstable simulation)."""
    if rec.get("terminated"):
        ax.plot(x[-1], y[-1], "x", color=color, ms=11, mew=2.5)


def _records(rows, scenario):
    return {r["policy"]: r["record"] for r in rows if r["scenario"] == scenario and "record" in r}


def plot_paths(rows, out: Path, wall_position: float = 1.2) -> Path:
    """Figs. 2 and 4: the tip's path in the plane, regulation and tracking."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True, layout="constrained")
    order = list(dict.fromkeys(r["policy"] for r in rows))
    for ax, scenario, title in zip(axes, ("regulation", "tracking"), ("Regulation (Fig. 2)", "Tracking (Fig. 4)")):
        recs = _records(rows, scenario)
        for policy, rec in recs.items():
            st = _style(policy, order)
            if rec.get("terminated"):
                st["label"] += " (terminated ×)"
            ax.plot(rec["position"][:, 0], rec["position"][:, 1], **st)
            _mark_end(ax, rec, rec["position"][:, 0], rec["position"][:, 1], st["color"])
        if recs:
            ref = next(iter(recs.values()))["position_desired"]
            ax.plot(ref[:, 0], ref[:, 1], "k+", ms=9, mew=1.5, label="reference", markevery=max(1, len(ref) // 40))
            start = next(iter(recs.values()))["position"][0]
            ax.plot(*start, "ko", ms=5, label="start")
        ax.axvline(wall_position, color="saddlebrown", lw=3, alpha=0.6, label=f"wall x0 = {wall_position} m")
        ax.set(title=title, xlabel="x (m)", xlim=(0.95, 1.6))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y (m)")
    fig.legend(*axes[1].get_legend_handles_labels(), fontsize=8, loc="outside right upper")
    return _save(fig, out, "path.png")


def plot_regulation_force(rows, out: Path) -> Path:
    """Fig. 3: contact force in regulation, parallel dashed, reaction compensation solid."""
    recs = _records(rows, "regulation")
    order = list(dict.fromkeys(r["policy"] for r in rows))
    fig, ax = plt.subplots(figsize=(8, 4.6))
    for policy, rec in recs.items():
        if policy == "position_only":
            continue  # 45 N: off the scale of the comparison
        st = _style(policy, order)
        if rec.get("terminated"):
            st["label"] += " (terminated ×)"
        ax.plot(rec["time"], rec["force"], **st)
        _mark_end(ax, rec, rec["time"], rec["force"], st["color"])
    if recs:
        rec = next(iter(recs.values()))
        fd = float(np.max(rec["force_desired"]))
        ax.plot(rec["time"], rec["force_desired"], color="k", lw=0.8, alpha=0.6, label=f"desired force fd = {fd:g} N")
    ax.set(title="Contact force regulation (Fig. 3)", xlabel="time (s)", ylabel="normal force f (N)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, out, "regulation_force.png")


def plot_tracking_force(rows, out: Path) -> Path:
    """Figs. 5 and 6: force tracking, one panel per controller (a learned configuration's seeds share one)."""
    recs = {p: r for p, r in _records(rows, "tracking").items() if p != "position_only"}
    order = list(dict.fromkeys(r["policy"] for r in rows))
    panels: dict[str, list[str]] = {}
    for policy in recs:
        panels.setdefault(policy if policy in STYLES else configuration_of(policy), []).append(policy)
    n = max(1, len(panels))
    cols = 1 if n < 4 else 3
    nrows = -(-n // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(5.2 * cols + 1, 2.3 * nrows + 0.8), sharex=True, sharey=True,
                             squeeze=False)  # fmt: skip
    # a fixed grid: a layout engine spends seconds on panels that share their axes
    height = 2.3 * nrows + 0.8  # inches
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.5 / height, top=1 - 0.75 / height, hspace=0.45, wspace=0.08)
    for ax, (panel, policies) in zip(axes.flat, panels.items()):
        first = recs[policies[0]]
        ax.plot(first["time"], first["force_desired"], color="k", lw=0.9, alpha=0.7)
        ended = []
        for k, policy in enumerate(policies):
            rec, st = recs[policy], _style(policy, order)
            if len(policies) > 1:  # the seeds of one configuration: one colour, solid, dashed, dotted
                st.update(ls=("-", "--", ":")[k % 3], label=None)
            ax.plot(rec["time"], rec["force"], **st)
            _mark_end(ax, rec, rec["time"], rec["force"], st["color"])
            if rec.get("terminated"):
                ended.append(policy)
        title = STYLES[panel]["label"] if panel in STYLES else f"{panel} ({len(policies)} seeds)"
        ax.set_title(title + (f" — {', '.join(ended)} terminated ×" if ended else ""), fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("f (N)")
    for ax in axes[-1, :]:
        ax.set_xlabel("time (s)")
        ax.xaxis.set_tick_params(labelbottom=True)
    fig.suptitle("Force tracking (Figs. 5 and 6); thin black: desired fd = 20 + 5 sin(2π(t − tc)) N",
                 y=1 - 0.2 / height)  # fmt: skip
    return _save(fig, out, "tracking_force.png", fixed=True)


def plot_sensitivity(rows, out: Path, policy: str = "reaction_compensation") -> Path:
    """Fig. 7: the policy's normal force for erroneous K̂e, magnified on the transient after contact."""
    sens = sorted(
        (r for r in rows if r["group"] == "sensitivity" and r["policy"] == policy and "record" in r),
        key=lambda r: r["stiffness_estimate"],
    )
    nominal = _records(rows, "regulation").get(policy)
    fig, ax = plt.subplots(figsize=(8, 4.8))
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
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, out, "sensitivity.png")


#: the randomized splits, in the order the randomized figure draws them
RANDOMIZED_GROUPS = ("randomized", "randomized_ood", "randomized_hardware")


def plot_randomized(rows, out: Path) -> Path:
    """Randomized benchmark: RMS force error and overshoot per policy, held-out, out-of-range and hardware."""
    order = list(dict.fromkeys(r["policy"] for r in rows))
    groups = [g for g in RANDOMIZED_GROUPS if any(r["group"] == g for r in rows)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    width = 0.8 / max(1, len(groups))
    for ax, metric, label in zip(
        axes, ("rms_force_error_N", "overshoot_pct"), ("RMS force error (N)", "overshoot (%)")
    ):
        for gi, group in enumerate(groups):
            for pi, policy in enumerate(order):
                vals = [
                    r[metric] for r in rows if r["group"] == group and r["policy"] == policy and r[metric] is not None
                ]
                if not vals:
                    continue
                x = pi + (gi - (len(groups) - 1) / 2) * width
                ax.bar(
                    x,
                    np.mean(vals),
                    width * 0.9,
                    color=_style(policy, order)["color"],
                    alpha=(1.0, 0.45, 0.75)[gi % 3],
                    hatch=("", "", "//")[gi % 3],
                    edgecolor="k",
                    lw=0.5,
                )
                ax.plot(np.full(len(vals), x), vals, "k.", ms=3, alpha=0.6)
        ax.set_xticks(range(len(order)), [p.replace("_", " ") for p in order], fontsize=8, rotation=40, ha="right")
        ax.set_ylabel(label)
        ax.set_yscale("symlog", linthresh=1.0)  # position only reaches hundreds; keep the rest readable
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_title("held-out walls (solid) · out of range (pale) · hardware (hatched)")
    axes[1].set_title("dots: single episodes, bars: means")
    fig.suptitle("Randomized benchmark: every policy keeps K̂e = 150 N/m")
    return _save(fig, out, "randomized.png")


def plot_tilted(rows, out: Path, angle: float = 0.4) -> Path | None:
    """Force and path on a wall tilted by ``angle`` (rad), every policy drawn."""

    order = list(dict.fromkeys(r["policy"] for r in rows))
    fig, axes = plt.subplots(2, 2, figsize=(14, 8.4), layout="constrained")
    drew = False
    for col, task in enumerate(("regulation", "tracking")):
        recs = _records(rows, f"tilted_{task}_{angle:+.1f}")
        if not recs:
            continue
        drew = True
        path_ax, force_ax = axes[0, col], axes[1, col]
        n = np.array([np.cos(angle), np.sin(angle)])
        t = np.array([-n[1], n[0]])
        line = np.asarray(NOMINAL_WALL_POINT) + np.outer(np.linspace(-0.5, 0.5, 2), t)
        path_ax.plot(
            line[:, 0], line[:, 1], color="saddlebrown", lw=3, alpha=0.6, label=f"wall, normal at {angle:+.1f} rad"
        )
        for policy, rec in recs.items():
            if policy == "position_only":
                continue
            st = _style(policy, order)
            if rec.get("terminated"):
                st["label"] += " (terminated ×)"
            path_ax.plot(rec["position"][:, 0], rec["position"][:, 1], **st)
            _mark_end(path_ax, rec, rec["position"][:, 0], rec["position"][:, 1], st["color"])
            force_ax.plot(rec["time"], rec["force"], **st)
            _mark_end(force_ax, rec, rec["time"], rec["force"], st["color"])
        ref = next(iter(recs.values()))
        path_ax.plot(
            ref["position_desired"][:, 0],
            ref["position_desired"][:, 1],
            "k+",
            ms=8,
            markevery=max(1, len(ref["time"]) // 30),
            label="reference",
        )
        force_ax.plot(ref["time"], ref["force_desired"], color="k", lw=0.8, alpha=0.7, label="desired normal force")
        path_ax.set(title=f"{task}: tip path", xlabel="x (m)", ylabel="y (m)")
        path_ax.set_aspect("equal", adjustable="datalim")  # true geometry, the panel filled
        force_ax.set(title=f"{task}: force along the true normal", xlabel="time (s)", ylabel="f·n (N)", ylim=(0, 40))
        for ax in (path_ax, force_ax):
            ax.grid(alpha=0.3)
    if not drew:
        plt.close(fig)
        return None
    fig.legend(*axes[0, 0].get_legend_handles_labels(), fontsize=8, loc="outside right upper")
    fig.suptitle(f"A wall tilted {angle} rad that the controllers are not told about")
    return _save(fig, out, "tilted.png")


#: the upright scenarios of the paired figure, top to bottom
PAIRED_SCENARIOS = (
    "regulation",
    "tracking",
    "randomized",
    "randomized_ood",
    "randomized_hardware",
    "torque_limited_regulation",
    "torque_limited_tracking",
    "sensor_regulation",
    "sensor_tracking",
)


def plot_paired(paired: list[dict[str, Any]], out: Path) -> Path | None:
    """Each learned configuration against RC and against ``stable_poles`` on the same episodes: the
    relative difference of the mean RMS force error with its paired 95 % interval, per scenario
    (:func:`rcforce_gym.evaluation.statistics.paired_comparisons`)."""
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
        ticks = [v for v in (-50, -20, -10, -5, 0, 5, 10, 100, 1000) if low <= v <= high]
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
    return _save(fig, out, "paired.png")


def plot_all(rows, out: Path, run_dirs=(), paired=None, gaps=None, workers: int = 1) -> list[Path]:
    """Every figure whose scenarios were run, the training curves of the agents' ``run_dirs`` and,
    given a run's ``paired_comparisons`` and ``gap_closed``, the paired and the gap figures; drawn on
    ``workers`` forked processes side by side (each figure whole in one)."""
    out.mkdir(parents=True, exist_ok=True)
    groups = {r["group"] for r in rows}
    figures = []  # the most panels first, so that the workers finish together
    if "tracking" in groups:
        figures.append(lambda: plot_tracking_force(rows, out))
    if set(RANDOMIZED_GROUPS) & groups:
        figures.append(lambda: plot_randomized(rows, out))
    figures.append(lambda: plot_paired(paired or [], out))
    if "tilted" in groups:
        figures.append(lambda: plot_tilted(rows, out))
    if {"regulation", "tracking"} & groups:
        figures.append(lambda: plot_paths(rows, out))
    if "regulation" in groups:
        figures.append(lambda: plot_regulation_force(rows, out))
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


#: the scenarios of the gap figure, top to bottom
GAP_SCENARIOS = ("randomized", "randomized_ood", "randomized_hardware", "sensor_regulation", "sensor_tracking",
                 "torque_limited_regulation", "torque_limited_tracking", "regulation", "tracking")  # fmt: skip


def plot_gap(gaps: list[dict[str, Any]], out: Path) -> Path | None:
    """The fraction of the gap from ``stable_poles`` to the oracle that each configuration closes, per scenario,
    with its paired 95 % interval (:func:`rcforce_gym.evaluation.statistics.gap_closed`)."""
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
    ax.set(xlabel="gap closed (%): 0 = stable_poles, 100 = oracle", title="The gap from the fixed law to the oracle, "
           "and who closes it\n(95 % interval over seeds and episodes; right: the two ends' errors)")  # fmt: skip
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    fig.legend(unique.values(), unique.keys(), fontsize=8, loc="outside lower center", ncol=min(4, len(unique)))
    ax.grid(alpha=0.3, axis="x")
    return _save(fig, out, "gap.png")


def plot_training_curves(run_dirs, out: Path, references: bool = True) -> Path | None:
    """Per configuration: validation RMS force error and return against env steps, each seed a thin
    line, the mean over seeds bold (on a common step grid).  From each run folder's curve.csv.
    With ``references`` the analytic baselines' scores on the same validation episodes are drawn
    as horizontal lines: agent.json's ``validation_baselines`` (train.py records them), else
    nothing for a run without them."""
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
    fig, axes = plt.subplots(len(curves), 2, figsize=(11, 3.2 * len(curves) + 0.6), squeeze=False)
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
        row[0].legend(fontsize=8)
        row[0].set_title(f"{config} (thin: each seed)")
    fig.suptitle(
        "Training curves: the benchmark's metrics on validation seeds of every condition\n"
        f"(a terminated episode counts as {TERMINATED_RMS:g} N)"
    )
    return _save(fig, out, "training_curves.png")
