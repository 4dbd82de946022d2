"""What a reader of the figures must be able to tell apart: no two configurations of a figure in one colour and
style, a base law that is a baseline drawn once and named beside it, the comparison figures on even ticks with the
estimates off the scale marked and their values written, and every reference line labelled."""

import itertools

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb, to_rgba
from plot_helpers import RESPONSES, assert_laid_out_inside, legend_labels, lines_by_gid, randomized_rows, rows_for

from rcforce_gym.outputs import plots
from rcforce_gym.policies import registry
from rcforce_gym.policies.registry import configuration_of

#: every declared baseline, two learned configurations (three seeds and one) and a base law of its own
EVERYONE = {
    **{p: (0.13 + 0.002 * k, 0.003 + 0.002 * k) for k, p in enumerate(registry.names("classical"))},
    **{p: (0.15, 0.02) for p in registry.names("privileged")},
    "ppo_x_s0": (0.10, 0.004),
    "ppo_x_s1": (0.12, 0.008),
    "ppo_x_s2": (0.11, 0.006),
    "ppo_y_s0": (0.12, 0.007),
    "ppo_y_base": (0.14, 0.009),
}
#: the colours a figure may show side by side: every baseline's and the learned palette
MIN_COLOUR_DISTANCE = 0.2  # RGB, of 1.73 between black and white: position only's grey and hybrid's were 0.09 apart


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def drawn_styles(fig) -> dict[str, set[tuple]]:
    """Per configuration drawn (a line whose gid is a configuration's name, not a seed's): the (colour, line style,
    marker) of its lines and dots."""
    styles: dict[str, set[tuple]] = {}
    for ax in fig.axes:
        for line in ax.lines:
            gid = line.get_gid()
            if gid and configuration_of(gid) == gid:
                style = (to_rgba(line.get_color()), line.get_linestyle(), line.get_marker())
                styles.setdefault(gid, set()).add(style)
    return styles


def assert_told_apart(fig, name, least=2):
    styles = drawn_styles(fig)
    assert len(styles) >= least, f"{name}: {sorted(styles)}"
    for (a, sa), (b, sb) in itertools.combinations(styles.items(), 2):
        assert not sa & sb, f"{name}: {a} and {b} share a colour and a style {sa & sb}"


def test_no_two_names_share_a_colour_and_a_style_and_the_colours_stay_apart():
    learned = [f"ppo_c{k}" for k in range(2 * len(plots.LEARNED_COLORS) + 1)]  # past the palette, twice
    for config in learned:
        registry.declare_learned(config)
    order = [*registry.names("classical"), *registry.names("privileged"), *(f"{c}_s0" for c in learned),
             *(f"{c}_base" for c in learned)]  # fmt: skip
    lines = [(to_rgba(plots.style_of(p, order)["color"]), plots.style_of(p, order)["ls"]) for p in order]
    dots = [(to_rgba(plots.style_of(p, order)["color"]), plots.marker_of(p, order)) for p in order]
    assert len(set(lines)) == len(order) and len(set(dots)) == len(order)
    colours = {p: plots.style_of(p, order)["color"] for p in order if plots.is_baseline(p)}
    colours.update({f"learned {k}": c for k, c in enumerate(plots.LEARNED_COLORS)})
    for (a, ca), (b, cb) in itertools.combinations(colours.items(), 2):
        assert np.linalg.norm(np.subtract(to_rgb(ca), to_rgb(cb))) >= MIN_COLOUR_DISTANCE, (a, ca, b, cb)
    # the base law is its configuration's colour, told apart by its dotted line and its diamond
    assert plots.style_of("ppo_c0_base", order)["color"] == plots.style_of("ppo_c0_s0", order)["color"]


def comparison_entries():
    paired = [dict(configuration=c, baseline=b, scenario=s, relative_difference=d, ci_low=d - 0.02, ci_high=d + 0.02)
              for c, d in (("ppo_x", -0.05), ("ppo_y", 0.08)) for b in ("best classical", "base law")
              for s in ("rated_regulation", "rated_randomized")]  # fmt: skip
    gaps = [dict(configuration=c, scenario=s, fraction=f, ci_low=f - 0.1, ci_high=f + 0.1, reference_mean=0.8,
                 ceiling_mean=0.7) for c, f in (("adaptive_poles", -0.3), ("ppo_x", 0.4), ("ppo_y", 0.1))
            for s in ("rated_randomized", "rated_hardware")]  # fmt: skip
    return paired, gaps


def test_every_figure_tells_its_configurations_apart():
    """Every baseline beside two learned configurations and a base law of its own, in every figure that draws
    configurations: no two share a colour and a line style (or, as dots, a colour and a marker)."""
    rows = []
    for scenario, group, task in (("regulation", "regulation", "regulation"), ("tracking", "tracking", "tracking"),
                                  ("rated_regulation", "rated", "regulation"),
                                  ("rated_tilted_regulation_+0.4", "rated_tilted", "regulation"),
                                  ("rated_tilted_tracking_+0.4", "rated_tilted", "tracking")):  # fmt: skip
        rows += rows_for(scenario, group, task, responses=EVERYONE)
    rows += randomized_rows("rated_randomized", responses=EVERYONE)
    paired, gaps = comparison_entries()
    figures = {
        "force": plots.force_figure(rows, "rated_regulation"),
        "paths": plots.paths_figure(rows),
        "tilted": plots.tilted_figure(rows),
        "randomized": plots.randomized_figure(rows),
        "paired": plots.paired_figure(paired),
        "gap": plots.gap_figure(gaps),
    }
    for name, fig in figures.items():
        assert_told_apart(fig, name, least=3 if name == "gap" else 2)
    assert len(drawn_styles(figures["force"])) == len(EVERYONE) - 2  # each configuration once, its seeds in one


def test_a_base_law_that_is_a_baseline_is_drawn_once_and_named_beside_it():
    twin = dict(RESPONSES, ppo_x_base=RESPONSES["stable_poles"])
    rows = [{**r, "rms_error_after_contact_N": 99.0} if r["policy"] in ("stable_poles", "ppo_x_base") else r
            for r in rows_for("rated_regulation", "rated", "regulation", responses=twin)]  # fmt: skip
    fig = plots.force_figure(rows, "rated_regulation")
    assert not lines_by_gid(fig.axes[0], "ppo_x_base") and lines_by_gid(fig.axes[0], "stable_poles")
    assert "stable poles (RC's law, fixed poles) (= ppo_x_base)" in legend_labels(fig)
    # the README's handful takes learned configurations, never a base law
    assert "ppo_x_base" not in plots.readme_policies(rows, "rated_regulation", learned=3)
    # where the two differ, each is drawn
    apart = rows_for("rated_regulation", "rated", "regulation", responses=twin)
    assert lines_by_gid(plots.force_figure(apart, "rated_regulation").axes[0], "ppo_x_base")
    # the randomized figure: one row, its label marked, the mark explained in the title
    dots = [{**r, "policy": "ppo_x_base"} for r in randomized_rows("rated_randomized") if r["policy"] == "stable_poles"]
    fig = plots.randomized_figure(randomized_rows("rated_randomized") + dots)
    labels = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert "stable_poles¹" in labels and not any("ppo_x_base" in label for label in labels)
    assert "¹ stable_poles is ppo_x_base too" in fig.get_suptitle()


def test_the_comparison_figures_have_even_ticks_and_mark_what_is_off_their_scale():
    paired, gaps = comparison_entries()
    paired[0] = {**paired[0], "relative_difference": -0.97, "ci_low": -0.98, "ci_high": -0.95}  # a from-scratch agent
    gaps[0] = {**gaps[0], "fraction": -257.0, "ci_low": -260.0, "ci_high": -250.0}  # the anchor, hundreds of times
    for name, fig, value in (("paired", plots.paired_figure(paired), "-97 %"), ("gap", plots.gap_figure(gaps),
                                                                            "-25700 %")):  # fmt: skip
        assert_laid_out_inside(fig, name)
        for ax in (ax for ax in fig.axes if ax.get_visible()):
            assert ax.get_xscale() == "linear"
            steps = np.diff(ax.get_xticks())
            assert np.allclose(steps, steps[0]), f"{name}: ticks {ax.get_xticks()}"
        texts = [t.get_text() for ax in fig.axes for t in ax.texts]
        assert value in texts, (name, texts)
        edges = [line for ax in fig.axes for line in ax.lines if line.get_marker() == "<"]
        assert len(edges) == 1 and edges[0].get_xdata()[0] == fig.axes[0].get_xlim()[0]
        title = fig.get_suptitle() + "".join(ax.get_title() for ax in fig.axes)
        assert plots.OFF_SCALE_NOTE in title
    # nothing off the scale: no note
    paired, gaps = comparison_entries()
    assert plots.OFF_SCALE_NOTE not in plots.paired_figure(paired).get_suptitle()
    assert plots.OFF_SCALE_NOTE not in plots.gap_figure(gaps).axes[0].get_title()


def test_every_reference_line_is_labelled():
    fig = plots.force_figure(rows_for("rated_regulation", "rated", "regulation"), "rated_regulation")
    zoom = fig.axes[1]
    assert [line for line in zoom.lines if list(line.get_xdata()) == [0.0, 0.0]]  # the contact line
    assert any(t.get_text() == "first contact" for t in zoom.texts)
    paired, gaps = comparison_entries()
    for fig, names in ((plots.paired_figure(paired), ["as the baseline"]),
                       (plots.gap_figure(gaps), ["the best classical baseline", "the ceiling"])):  # fmt: skip
        texts = [t.get_text().strip() for ax in fig.axes for t in ax.texts]
        for label in names:
            assert label in texts
