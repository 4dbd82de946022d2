"""The figures: each drawn from synthetic rows, every legend and text inside the image, the outside legends
clear of the axes, one force line per configuration (a learned configuration's median over its seeds), the
zoomed panel timed from each record's own contact, the randomized dot plot sorted by its metric."""

import csv
import json

import matplotlib.pyplot as plt
import numpy as np
import pytest
from plot_helpers import (
    BASELINES,
    DT,
    FD,
    RESPONSES,
    assert_laid_out_inside,
    configuration_lines,
    figure_legends,
    legend_labels,
    lines_by_gid,
    randomized_rows,
    rows_for,
    step_record,
)

from rcforce_gym.outputs import plots
from rcforce_gym.policies import registry
from rcforce_gym.policies.registry import UndeclaredPolicy


@pytest.fixture(autouse=True)
def close_figures():
    """Each test's figures closed after it (pyplot keeps them; past 20 open, a later test's figure warns)."""
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def rows():
    out = rows_for("regulation", "regulation", "regulation")
    out += rows_for("tracking", "tracking", "tracking")
    out += rows_for("rated_regulation", "rated", "regulation", terminated=("ppo_x_s2",))
    out += rows_for("rated_tilted_regulation_+0.4", "rated_tilted", "regulation", terminated=("ppo_x_s2",))
    out += rows_for("rated_tilted_tracking_+0.4", "rated_tilted", "tracking")
    for err in (-0.4, 0.4):
        rec = step_record("reaction_compensation")
        out.append(
            {
                "policy": "reaction_compensation",
                "scenario": f"sensitivity_{round(100 * err):+d}",
                "group": "sensitivity",
                "seed": 0,
                "record": rec,
                "terminated": 0.0,
                "stiffness_estimate": 150.0 * (1 + err),
                "contact_time_s": 0.13,
            }
        )
    out += randomized_rows("rated_randomized") + randomized_rows("rated_hardware")
    return out


def paired_entries():
    out = []
    for config in ("ppo_x", "ppo_y"):
        for baseline in ("reaction_compensation", "stable_poles"):
            for k, scenario in enumerate(("regulation", "tracking", "rated_randomized")):
                d = -0.05 + 0.04 * k
                out.append(
                    {
                        "configuration": config,
                        "baseline": baseline,
                        "scenario": scenario,
                        "relative_difference": d,
                        "ci_low": d - 0.02,
                        "ci_high": d + 0.02,
                    }
                )
    return out


def gap_entries():
    return [
        {
            "configuration": c,
            "scenario": s,
            "fraction": f,
            "ci_low": f - 0.1,
            "ci_high": f + 0.1,
            "reference_mean": 0.8,
            "ceiling_mean": 0.7,
        }
        for c, f in (("adaptive_poles", 0.3), ("ppo_x", -0.5))
        for s in ("rated_randomized", "regulation")
    ]


@pytest.fixture(scope="module")
def run_dirs(tmp_path_factory):
    dirs = []
    for seed in range(2):
        run = tmp_path_factory.mktemp(f"ppo_x_s{seed}")
        with open(run / "curve.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["timesteps", "score", "episode_return"])
            for k in range(6):
                w.writerow([k * 1000, 5.0 / (1 + k + seed), 100.0 + 10 * k])
        meta = {"name": f"ppo_x_s{seed}", "validation_baselines": {"parallel": 2.5, "reaction_compensation": 0.8}}
        (run / "agent.json").write_text(json.dumps(meta))
        dirs.append(run)
    return dirs


@pytest.mark.parametrize("scenario", ["regulation", "tracking", "rated_regulation"])
def test_force_figure_draws_one_line_per_configuration_inside_the_image(rows, scenario):
    fig = plots.force_figure(rows, scenario)
    assert_laid_out_inside(fig, scenario)
    whole, zoom = fig.axes
    expected = sorted([*BASELINES, "ppo_x"])
    assert configuration_lines(whole) == expected and configuration_lines(zoom) == expected
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(labels) == len(expected) + 1  # the configurations and the target
    assert sum("ppo_x" in lab for lab in labels) == 1 and "ppo_x: median of 3 seeds" in labels[len(BASELINES)]
    if scenario == "rated_regulation":  # the terminated seed is named and marked where it ended
        assert "1 of 3 terminated" in labels[len(BASELINES)]
        ends = [line for line in whole.lines if line.get_marker() == "x"]
        assert len(ends) == 1 and np.isclose(ends[0].get_xdata()[0], 0.3)
    assert fig.get_suptitle() == plots.FORCE_TITLES[scenario]


def test_a_learned_configuration_is_the_median_of_its_seeds_and_the_zoom_starts_at_each_contact(rows):
    fig = plots.force_figure(rows, "regulation")
    whole, zoom = fig.axes
    (line,) = [line for line in whole.lines if line.get_gid() == "ppo_x"]
    seeds = np.array([step_record(f"ppo_x_s{k}")["force"] for k in range(3)])
    np.testing.assert_allclose(line.get_ydata(), np.median(seeds, axis=0), atol=1e-9)
    # 20 ms after its own contact every baseline's force is fd (1 − e^(−0.02/τ)), whatever its contact time
    for policy in ("reaction_compensation", "stable_poles", "parallel"):
        (line,) = [line for line in zoom.lines if line.get_gid() == policy]
        at = np.argmin(np.abs(line.get_xdata() - 20.0))
        assert abs(line.get_xdata()[at] - 20.0) < 1e-6  # ms
        assert line.get_ydata()[at] == pytest.approx(FD * (1 - np.exp(-0.02 / RESPONSES[policy][1])), rel=1e-6)
    assert zoom.get_xlim() == pytest.approx((-10.0, 100.0))
    assert "ms" in zoom.get_xlabel() and "(N)" in whole.get_ylabel() and "(s)" in whole.get_xlabel()


def test_policies_select_configurations_and_the_readme_takes_a_handful(rows):
    fig = plots.force_figure(rows, "regulation", policies=["reaction_compensation", "ppo_x"])
    assert configuration_lines(fig.axes[0]) == ["ppo_x", "reaction_compensation"]
    fig = plots.force_figure(rows, "regulation", policies=["ppo_x_s1"])  # a seed's name: its configuration
    assert configuration_lines(fig.axes[0]) == ["ppo_x"]
    assert plots.force_figure(rows, "regulation", policies=["nobody"]) is None
    assert plots.force_figure(rows, "rated_tracking") is None
    assert plots.readme_policies(rows, "regulation") == [*BASELINES, "ppo_x"]
    assert plots.readme_policies(rows, "regulation", learned=0) == list(BASELINES)


def test_randomized_figure_is_a_dot_plot_sorted_by_the_mean_with_the_terminated_marked(rows):
    fig = plots.randomized_figure(rows)
    renderer = assert_laid_out_inside(fig, "randomized")
    assert len(fig.axes) == 2  # rated_randomized and rated_hardware; rated_randomized_ood did not run
    assert "rated_randomized," in fig.axes[0].get_title() and "rated_hardware," in fig.axes[1].get_title()
    assert "✗k/n: k of its n episodes terminated" in fig.get_suptitle()
    for ax in fig.axes:
        labels = [t.get_text().split("  ")[0] for t in ax.get_yticklabels()]
        # the lowest mean at the top, whatever terminated (impedance ended 1 of 3 and still ranks first): τ sorted,
        # the learned configuration by its seeds' mean
        taus = {p: t for p, (_, t) in RESPONSES.items() if p in BASELINES}
        taus["ppo_x"] = np.mean([RESPONSES[f"ppo_x_s{k}"][1] for k in range(3)])
        assert labels == sorted(taus, key=lambda p: taus[p]) and labels[0] == "impedance"
        assert ax.get_ylim()[0] > ax.get_ylim()[1]  # inverted: the first label at the top
        assert all(t.get_rotation() == 0 for t in ax.get_yticklabels())
        marked = {t.get_text().split("  ")[0]: t.get_text() for t in ax.get_yticklabels()}
        assert marked["impedance"] == "impedance  ✗1/3" and "✗" not in marked["stable_poles"]
        # one large marker per configuration, three rings for the three seeds
        big = [line for line in ax.lines if line.get_markersize() > 8]
        rings = [line for line in ax.lines if line.get_marker() == "o" and line.get_markerfacecolor() == "none"]
        assert len(big) == len(labels) and len(rings) == 1 and len(rings[0].get_xdata()) == 3
    for i, ax in enumerate(fig.axes):  # no panel's labels over another panel's plot
        for j, other in enumerate(fig.axes):
            if i != j:
                assert not ax.get_tightbbox(renderer).overlaps(other.bbox)
    fig = plots.randomized_figure(rows, metric="peak_force_N")
    assert fig.axes[0].get_xlabel().startswith("peak force (N)")
    assert plots.randomized_figure([r for r in rows if r["group"] == "regulation"]) is None


@pytest.mark.parametrize("name", ["paths", "tilted", "tilted_one_task", "sensitivity", "paired", "gap", "training"])
def test_every_other_figure_is_laid_out_inside_the_image(rows, run_dirs, name):
    fig = {
        "paths": lambda: plots.paths_figure(rows),
        "tilted": lambda: plots.tilted_figure(rows),
        "tilted_one_task": lambda: plots.tilted_figure(
            [r for r in rows if r["scenario"] != "rated_tilted_tracking_+0.4"]
        ),
        "sensitivity": lambda: plots.sensitivity_figure(rows),
        "paired": lambda: plots.paired_figure(paired_entries()),
        "gap": lambda: plots.gap_figure(gap_entries()),
        "training": lambda: plots.training_figure(run_dirs),
    }[name]()
    assert_laid_out_inside(fig, name)
    if name.startswith("tilted"):  # a path and a force panel per task that ran, for the baselines and the learned
        assert len(fig.axes) == 2 * (2 if name == "tilted_one_task" else 4)
    outside = figure_legends(fig)
    labels = []
    for legend in [*outside, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]:
        texts = [t.get_text() for t in legend.get_texts()]
        assert legend in outside or len(texts) <= plots.LEGEND_INSIDE_MAX, f"{name}: a long legend inside"
        labels += texts
    if name.startswith(("paths", "tilted")):  # one entry per configuration, not per seed
        assert sum(lab.startswith("ppo_x") for lab in labels) == 1


def test_plot_all_writes_every_force_figure_and_the_rest(rows, run_dirs, tmp_path, monkeypatch):
    monkeypatch.setattr(plots.common, "DPI", 40)  # the files' existence is the point here, not their resolution
    made = plots.plot_all(rows, tmp_path, run_dirs, paired_entries(), gap_entries())
    names = {p.name for p in made}
    force = {f"{s}_force{v}.png" for s in ("regulation", "tracking", "rated_regulation") for v in ("", "_all")}
    assert names == force | {
        "randomized.png",
        "paired.png",
        "rated_tilted.png",
        "path.png",
        "sensitivity.png",
        "training_curves.png",
        "gap.png",
    }
    for path in made:
        assert path.parent == tmp_path and path.stat().st_size > 5_000, path.name
    assert plt.imread(tmp_path / "gap.png").shape[1] == round(8.5 * 40)  # 8.5 in wide: the DPI patch reached the save


def test_a_baseline_is_drawn_in_its_declared_style_and_an_undeclared_name_raises():
    order = ["reaction_compensation", "ppo_y_s0", "ppo_x_s0", "ppo_x_s1", "ppo_x_base"]
    assert plots.is_baseline("reaction_compensation") and not plots.is_baseline("ppo_x_s0")
    assert plots.style_of("reaction_compensation", order) == registry.declared("reaction_compensation").style
    # the learned configurations' colours in their sorted order: ppo_x, ppo_y; a base law its configuration's, dotted
    assert plots.style_of("ppo_x_s1", order)["color"] == plots.LEARNED_COLORS[0]
    assert plots.style_of("ppo_x_base", order) == dict(
        color=plots.LEARNED_COLORS[0], ls=":", lw=1.5, label="ppo_x_base"
    )
    assert plots.style_of("ppo_y_s0", order)["color"] == plots.LEARNED_COLORS[1]
    # a configuration keeps its colour whether or not a figure has the base laws (the paired figure has none)
    assert plots.style_of("ppo_y_s0", ["ppo_y_s0", "ppo_x_s0"]) == plots.style_of("ppo_y_s0", order)
    with pytest.raises(UndeclaredPolicy, match="unstyled_law"):
        plots.style_of("unstyled_law", [*order, "unstyled_law"])


def test_the_median_is_drawn_while_at_least_half_the_seeds_run():
    assert [plots.median_quorum(n) for n in (1, 2, 3, 4, 5, 6)] == [1, 2, 2, 2, 3, 3]


def test_a_median_stops_where_fewer_than_two_of_three_seeds_run_and_the_survivor_goes_on_thin():
    # ppo_x_s0 and ppo_x_s1 end at 0.15 s and 0.18 s (50 and 60 ms after their contacts); ppo_x_s2 runs its 0.6 s
    ends = {"ppo_x_s0": 0.15, "ppo_x_s1": 0.18}
    rows = rows_for("rated_regulation", "rated", "regulation", terminated=ends)
    fig = plots.force_figure(rows, "rated_regulation")
    assert_laid_out_inside(fig, "rated_regulation, two seeds ended")
    whole, zoom = fig.axes
    (median,) = lines_by_gid(whole, "ppo_x")
    t, f = np.asarray(median.get_xdata()), np.asarray(median.get_ydata())
    drawn = np.isfinite(f)
    # drawn up to the second seed's end (the last sample two seeds share), never after
    assert t[drawn].max() == pytest.approx(0.18, abs=1e-9) and not drawn[t > 0.18 + 1e-9].any()
    seeds = np.array([step_record(p)["force"] for p in ("ppo_x_s0", "ppo_x_s1", "ppo_x_s2")])
    two_run = t <= 0.15 + 1e-9  # the median of three
    np.testing.assert_allclose(f[two_run], np.median(seeds[:, two_run], axis=0), atol=1e-9)
    between = (t > 0.15 + 1e-9) & (t <= 0.18 + 1e-9)  # of the two still running
    np.testing.assert_allclose(f[between], np.mean(seeds[1:, between], axis=0), atol=1e-9)
    # the survivor: its own thin line of the same colour, from the median's last sample to its end
    (thin,) = lines_by_gid(whole, "ppo_x_s2")
    ts, fs = np.asarray(thin.get_xdata()), np.asarray(thin.get_ydata())
    on = np.isfinite(fs)
    assert ts[on].min() == pytest.approx(0.18, abs=1e-9) and ts[on].max() == pytest.approx(0.6, abs=1e-9)
    np.testing.assert_allclose(fs[on], seeds[2, on], atol=1e-9)
    assert thin.get_color() == median.get_color() and thin.get_linewidth() < median.get_linewidth()
    # the two seeds that ended get no line of their own
    assert not lines_by_gid(whole, "ppo_x_s0") and not lines_by_gid(whole, "ppo_x_s1")
    labels = legend_labels(fig)
    assert "ppo_x: median of 3 seeds, 2 of 3 terminated ×" in labels
    assert "ppo_x: 1 of 3 seeds ran on (thin)" in labels
    assert sum("ppo_x" in lab for lab in labels) == 2
    # in the zoomed panel (time from each contact) the median ends 60 ms after contact, where the second seed
    # ends, and the survivor goes on thin to the panel's 100 ms
    (zoomed,) = lines_by_gid(zoom, "ppo_x")
    tz, fz = np.asarray(zoomed.get_xdata()), np.asarray(zoomed.get_ydata())
    assert tz[np.isfinite(fz)].max() == pytest.approx(60.0, abs=1e-6)
    (thin,) = lines_by_gid(zoom, "ppo_x_s2")
    tz, fz = np.asarray(thin.get_xdata()), np.asarray(thin.get_ydata())
    assert tz[np.isfinite(fz)].min() == pytest.approx(60.0, abs=1e-6)
    assert tz[np.isfinite(fz)].max() == pytest.approx(100.0, abs=1e-6)


def test_a_median_of_two_seeds_never_shows_one_seed():
    rows = [
        r for r in rows_for("rated_regulation", "rated", "regulation", {"ppo_x_s0": 0.2}) if r["policy"] != "ppo_x_s2"
    ]
    whole = plots.force_figure(rows, "rated_regulation").axes[0]
    (median,) = lines_by_gid(whole, "ppo_x")
    t, f = np.asarray(median.get_xdata()), np.asarray(median.get_ydata())
    assert t[np.isfinite(f)].max() == pytest.approx(0.2, abs=1e-9)
    assert len(lines_by_gid(whole, "ppo_x_s1")) == 1


def tilted_rows(regulation_ends=(), tracking_ends=()):
    return rows_for("rated_tilted_regulation_+0.4", "rated_tilted", "regulation", regulation_ends) + rows_for(
        "rated_tilted_tracking_+0.4", "rated_tilted", "tracking", tracking_ends
    )


def test_tilted_figure_has_one_line_and_one_legend_entry_per_configuration():
    # a terminated seed on one task and a terminated baseline on the other: each still one entry
    rows = tilted_rows({"ppo_x_s2": 0.3}, {"parallel": 0.4})
    fig = plots.tilted_figure(rows)
    assert_laid_out_inside(fig, "rated_tilted")
    # small multiples: a block of the baselines, one of the learned, each a path and a force panel per task
    blocks = [sorted(["parallel", "reaction_compensation", "stable_poles", "impedance"]), ["ppo_x"]]  # no position only
    assert [sub._suptitle.get_text() for sub in fig.subfigs] == ["the baselines", "the learned configurations"]
    for sub, configs in zip(fig.subfigs, blocks, strict=True):
        assert len(sub.axes) == 4
        for ax in sub.axes:
            assert configuration_lines(ax) == configs  # no line per seed
    labels = legend_labels(fig)
    for config, label in (("ppo_x", "ppo_x"), ("parallel", "parallel (dashed)")):
        assert sum(lab.startswith(label) for lab in labels) == 1, labels
    assert "ppo_x: median of 3 seeds, 1 of 6 terminated ×" in labels
    assert "parallel (dashed), 1 of 2 terminated ×" in labels
    assert "reaction compensation (solid)" in labels  # nothing terminated: no note
    assert not any("ran on" in lab for lab in labels)
    # the force panel's median is the seeds' median, their band drawn
    force = fig.subfigs[1].axes[1]  # the learned block's regulation force (per task: path, then force)
    assert "regulation" in force.get_title() and "force" in force.get_title()
    (median,) = lines_by_gid(force, "ppo_x")
    t, f = np.asarray(median.get_xdata()), np.asarray(median.get_ydata())
    seeds = np.array([step_record(f"ppo_x_s{k}")["force"] for k in range(3)])
    early = t <= 0.3 + 1e-9
    np.testing.assert_allclose(f[early], np.median(seeds[:, early], axis=0), atol=1e-9)
    np.testing.assert_allclose(f[~early], np.mean(seeds[:2, ~early], axis=0), atol=1e-9)
    assert force.collections  # the min-max bands
    # the wall's pose is known to the references: the title says so, and no longer that it is not told
    title = fig.get_suptitle()
    assert "not told" not in title and "known to the references" in title and "+0.4 rad" in title
    assert "tared" not in registry.declared("adaptive_poles").style["label"]


def test_tilted_figure_draws_at_most_eight_configurations_a_panel():
    """Every declared baseline and nine learned configurations: a block of at most eight configurations each (the
    learned in two)."""
    responses = {p: (0.14, 0.004) for p in registry.names("classical") + registry.names("privileged")}
    learned = [f"ppo_many{k}" for k in range(9)]
    for config in learned:
        registry.declare_learned(config)
    responses.update({f"{c}_s0": (0.12, 0.005) for c in learned})
    rows = [r for task in ("regulation", "tracking")
            for r in rows_for(f"rated_tilted_{task}_+0.4", "rated_tilted", task, responses=responses)]  # fmt: skip
    fig = plots.tilted_figure(rows)
    assert_laid_out_inside(fig, "rated_tilted, 18 configurations")
    baselines = len(responses) - len(learned) - 1  # position only is off the force axis
    assert len(fig.subfigs) == -(-baselines // plots.TILTED_MAX_SERIES) + 2
    for ax in fig.axes:
        assert 1 <= len(configuration_lines(ax)) <= plots.TILTED_MAX_SERIES
    drawn = {c for ax in fig.axes for c in configuration_lines(ax)}
    assert drawn == (set(responses) - {"position_only"} - {f"{c}_s0" for c in learned}) | set(learned)


def test_tilted_figure_draws_a_survivor_thin_in_path_and_force():
    rows = tilted_rows({"ppo_x_s0": 0.2, "ppo_x_s1": 0.25}, {"ppo_x_s0": 0.2, "ppo_x_s1": 0.25})
    fig = plots.tilted_figure(rows)
    assert_laid_out_inside(fig, "rated_tilted, two seeds ended")
    for ax in fig.subfigs[1].axes:  # the learned block
        (median,) = lines_by_gid(ax, "ppo_x")
        (thin,) = lines_by_gid(ax, "ppo_x_s2")
        assert np.isfinite(median.get_ydata()).sum() == round(0.25 / DT) + 1  # samples 0 … 0.25 s
        assert np.isfinite(thin.get_ydata()).sum() == round((0.6 - 0.25) / DT) + 1  # 0.25 s … 0.6 s
    labels = legend_labels(fig)
    assert "ppo_x: median of 3 seeds, 4 of 6 terminated ×" in labels
    assert "ppo_x: 1 of 3 seeds ran on in each task (thin)" in labels


def test_every_name_the_figures_know_is_one_the_evaluation_runs():
    from rcforce_gym.protocol.scenarios import benchmark_scenarios

    scenarios = benchmark_scenarios("full", episodes=1)
    names, groups = {s.name for s in scenarios}, {s.group for s in scenarios}
    for known in (plots.PAIRED_SCENARIOS, plots.GAP_SCENARIOS, plots.FORCE_TITLES):
        assert set(known) <= names, set(known) - names
    assert set(plots.RANDOMIZED_GROUPS) <= groups and set(plots.GROUP_TITLES) <= set(plots.RANDOMIZED_GROUPS)
    for group in plots.TILTED_GROUPS:
        assert group in groups and any(n.startswith(f"{group}_regulation_") for n in names)
