"""The figures' tests' synthetic rows (a first-order force rise per policy) and their checks of a laid-out figure:
every legend and text inside the image, the outside legends clear of the axes."""

import numpy as np
from matplotlib.text import Text

from rcforce_gym.policies import registry

# the learned configurations of these tests' rows, declared as loading their agents would
for _config in ("ppo_x", "ppo_y"):
    registry.declare_learned(_config)

FD = 20.0  # N, the synthetic target
DT = 0.002  # s, the synthetic records' sample period
BASELINES = ("position_only", "parallel", "reaction_compensation", "stable_poles", "impedance")
#: (contact time (s), time constant of the force's rise (s)) per synthetic policy
RESPONSES = {
    "position_only": (0.14, 0.2),
    "parallel": (0.14, 0.05),
    "reaction_compensation": (0.13, 0.005),
    "stable_poles": (0.15, 0.004),
    "impedance": (0.14, 0.003),
    "ppo_x_s0": (0.10, 0.004),
    "ppo_x_s1": (0.12, 0.008),
    "ppo_x_s2": (0.11, 0.006),
}


def step_record(policy, task="regulation", end=0.6, terminated_at=None, responses=RESPONSES):
    """A first-order rise to the target from the policy's contact time (fd = 20 N, or a tracking's sine
    from contact), the tip moving right until contact; cut and terminated at ``terminated_at`` (s)."""
    tc, tau = responses[policy]
    t = np.arange(0.0, end + 0.5 * DT, DT)
    if terminated_at is not None:
        t = t[t <= terminated_at + 1e-9]
    contact = t >= tc - 1e-9
    since = np.where(contact, t - tc, 0.0)
    fd = FD + (5.0 * np.sin(2 * np.pi * since) if task == "tracking" else 0.0)
    desired = np.where(contact, fd, 0.0)
    force = np.where(contact, desired * (1.0 - np.exp(-since / tau)), 0.0)
    x = 1.0 + 0.2 * np.minimum(t, tc) / tc + 0.001 * since
    position = np.column_stack([x, 1.0 - 0.1 * t])
    return {
        "time": t,
        "force": force,
        "force_desired": desired,
        "contact": contact,
        "position": position,
        "position_desired": np.tile([1.5, 0.9], (t.size, 1)),
        "terminated": terminated_at is not None,
    }


def rows_for(scenario, group, task, terminated=(), end=0.6, responses=RESPONSES):
    """One row per synthetic policy (of ``responses``); ``terminated`` the policies cut at 0.3 s, or a mapping
    policy -> its end (s); the headline a made-up number per policy (no two policies' alike)."""
    ends = terminated if isinstance(terminated, dict) else dict.fromkeys(terminated, 0.3)
    return [
        {
            "policy": p,
            "scenario": scenario,
            "group": group,
            "seed": 0,
            "terminated": float(p in ends),
            "rms_error_after_contact_N": 1.0 + k,
            "record": step_record(p, task, end=end, terminated_at=ends.get(p), responses=responses),
        }
        for k, p in enumerate(responses)
    ]


def randomized_rows(group, episodes=3, responses=RESPONSES):
    """Per policy ``episodes`` rows with an RMS error that grows with the response's time constant (the
    learned seeds apart), one None (no contact) and one terminated episode."""
    rows = []
    for p, (_, tau) in responses.items():
        for e in range(episodes):
            value = 100.0 * tau * (1.0 + 0.1 * e)
            rows.append(
                {
                    "policy": p,
                    "scenario": group,
                    "group": group,
                    "seed": 1000 + e,
                    "rms_force_error_N": None if (p == "parallel" and e == 0) else value,
                    "peak_force_N": FD + 10 * tau,
                    "terminated": float(p == "impedance" and e == 1),
                }
            )
    return rows


def drawn_tick_labels_off_view(fig):
    """The tick labels of ticks outside their axis' view (matplotlib keeps them, undrawn, at stale places)."""
    off = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            for tick in [*axis.get_major_ticks(), *axis.get_minor_ticks()]:
                if not low - 1e-9 * (abs(low) + 1) <= tick.get_loc() <= high + 1e-9 * (abs(high) + 1):
                    off.update({id(tick.label1), id(tick.label2)})
    return off


def figure_legends(fig):
    """The legends of the figure and of its subfigures (a block of panels with its own legend)."""
    return [*fig.legends, *(legend for sub in fig.subfigs for legend in figure_legends(sub))]


def assert_laid_out_inside(fig, name):
    """After the layout the save uses: every legend, and every drawn text, within the image (a pixel's
    tolerance); a figure legend outside every axes (covering no curve)."""
    fig.canvas.draw()  # runs the constrained layout, as savefig does
    renderer = fig.canvas.get_renderer()
    box = fig.bbox

    def inside(extent):
        return (
            extent.x0 >= box.x0 - 1 and extent.y0 >= box.y0 - 1 and extent.x1 <= box.x1 + 1 and extent.y1 <= box.y1 + 1
        )

    legends = [*figure_legends(fig), *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    for legend in legends:
        assert inside(legend.get_window_extent(renderer)), f"{name}: a legend leaves the image"
    for legend in figure_legends(fig):
        extent = legend.get_window_extent(renderer)
        for ax in fig.axes:
            if ax.get_visible():
                assert not extent.overlaps(ax.bbox), f"{name}: the figure legend covers {ax.get_title()!r}"
    off = drawn_tick_labels_off_view(fig)
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip() and id(t) not in off]
    for text in texts:
        assert inside(text.get_window_extent(renderer)), f"{name}: {text.get_text()!r} leaves the image"
    for legend in figure_legends(fig):  # nor over a title, label or tick label
        extent, own = legend.get_window_extent(renderer), {id(t) for t in legend.findobj(Text)}
        for text in texts:
            if id(text) not in own:
                assert not extent.overlaps(text.get_window_extent(renderer)), f"{name}: legend over {text.get_text()!r}"
    tight = fig.get_tightbbox(renderer)  # inches: every drawn artist
    assert tight.x0 >= -0.01 and tight.y0 >= -0.01, name
    assert tight.x1 <= fig.bbox_inches.x1 + 0.01 and tight.y1 <= fig.bbox_inches.y1 + 0.01, name
    return renderer


def configuration_lines(ax):
    return sorted(line.get_gid() for line in ax.lines if line.get_gid())


def legend_labels(fig):
    """The entries of every legend outside the axes (the figure's, its subfigures')."""
    return [t.get_text() for legend in figure_legends(fig) for t in legend.get_texts()]


def lines_by_gid(ax, gid):
    return [line for line in ax.lines if line.get_gid() == gid]
