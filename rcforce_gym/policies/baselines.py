"""The benchmark's analytic policies, each declared once (:mod:`rcforce_gym.policies.registry`): its class, its kind,
its plot style, whether it runs tuned on the rated scenarios and its rated tuning grid (with why it is where it is,
and today's gains as one more point).

The order of the declarations is the order of the default evaluation's baselines, and so of its rows.
"""

from __future__ import annotations

import numpy as np

from rcforce_gym import control
from rcforce_gym.agents import (
    Admittance,
    Hybrid,
    Impedance,
    Parallel,
    PositionOnly,
    ReactionCompensation,
    StablePoles,
    adaptive,
    classic,
)
from rcforce_gym.agents.adaptive import AdaptivePoles
from rcforce_gym.agents.analytic import FASTEST_STABLE_POLES, PARALLEL_CF, PARALLEL_CI
from rcforce_gym.policies.registry import Declaration, register

#: the name of the hindsight-best law's rows: per episode, the best of a grid of laws told the episode's wall
#: (:mod:`rcforce_gym.agents.adaptive`), chosen after the fact on the episode it is scored on.  A privileged
#: reference, not a ceiling: a causal law (or a learned one) may beat it; the ceiling is :mod:`rcforce_gym.ceiling`'s
ORACLE = "hindsight_best"
#: the policy name of the ceiling's rows (:mod:`rcforce_gym.ceiling`)
CEILING = "ceiling"


#: line style per baseline; learned agents get solid lines in other colours (rcforce_gym.outputs.plots.common:
#: none of them within 0.2, RGB distance, of another, tests/test_plots.py)
STYLES = {
    "position_only": dict(color="0.55", ls=":", lw=1.5, label="position only"),
    "parallel": dict(color="tab:blue", ls="--", lw=1.8, label="parallel (dashed)"),
    "reaction_compensation": dict(color="tab:red", ls="-", lw=1.8, label="reaction compensation (solid)"),
    "stable_poles": dict(color="darkred", ls=":", lw=1.6, label="stable poles (RC's law, fixed poles)"),
    "impedance": dict(color="tab:olive", ls="-.", lw=1.4, label="impedance"),
    "admittance": dict(color="tab:pink", ls="-.", lw=1.4, label="admittance"),
    "hybrid": dict(color="tab:cyan", ls="--", lw=1.4, label="hybrid (told the normal is x)"),
    "adaptive_poles": dict(color="navy", ls="--", lw=1.4, label="adaptive poles (wall identified online)"),
    "hindsight_best": dict(color="black", ls=":", lw=1.2, label="hindsight-best law (told the wall, picked after)"),
}


def _log(low: float, high: float, n: int) -> tuple[float, ...]:
    """n values log-spaced from 10**low to 10**high."""
    return tuple(float(v) for v in np.logspace(low, high, n))


#: The rated grids, as data: each a tuple of blocks, a block the product of its axes (every block of a policy
#: has the same axes); a point's columns are its constructor arguments, but for the poles laws, whose a0, a1, a2
#: are the ``action`` and whose ``gains_stiffness_margin`` is an interface argument (:func:`rated_entry`).
RATED_GRIDS: dict[str, tuple[dict[str, tuple[float, ...]], ...]] = {
    "stable_poles": (
        # a0 = -1 is the box's floor, ωf = 30 rad/s whatever its top: the margin does not act there (kept at 8)
        {"a0": (-1.0,), "a1": (0.0, 0.5, 1.0), "a2": (-0.6, -0.3, 0.0, 0.3), "gains_stiffness_margin": (8.0,)},
        {"a0": (-0.9, -0.75, -0.6), "a1": (1.0,), "a2": (-0.3, 0.0), "gains_stiffness_margin": (4.0, 8.0, 16.0, 32.0)},
    ),
    "reaction_compensation": ({"kfp": _log(0.25, 1, 4), "kfv": _log(-0.75, 0, 4), "kfi": _log(1, 2, 4)},),
    "parallel": ({"cf": _log(-2.5, -0.5, 6), "ci": _log(-2, 0.5, 6)},),
    "impedance": ({"md": _log(-1.25, 0.25, 5), "bd": _log(0.5, 1.75, 4), "kd": (30.0, 100.0, 300.0)},),
    "admittance": ({"ma": _log(-2.5, -0.5, 6), "ba": _log(0.5, 1.5, 6)},),
    "hybrid": ({"kf": _log(0.625, 1.125, 3), "ki": (0.3, 3.0), "kd": (50.0, 70.0, 100.0, 140.0)},),
    "adaptive_poles": (
        {"a0": (-1.0, 0.0, 1.0), "a1": (1.0,), "a2": (-1.0, -0.3, 0.3), "prior_margin": (8.0, 16.0),
         "identified_margin": (2.0, 4.0)},
    ),
}  # fmt: skip
#: why each grid is where it is (tuned.json keeps it beside the grid).  A pilot of wider grids on 2 episodes per
#: scenario placed them: at the rated speed (2.62 rad/s, reached within 0.1 s of an impact by a law that pushes
#: too hard) every law of RC's family wants a force loop near 30 rad/s on the nominal wall, where the paper's and
#: today's gains put it at hundreds.
RATED_GRID_REASONS = {
    "stable_poles": "the pilot's best was the box's slowest corner (a0 = -1: wf 30 rad/s; a1 = 1: zeta 1.2); "
    "a0 = -0.5 ended most randomized-wall episodes at the rated speed. So: the floor with zeta 0.77-1.2 and p "
    "0.75-6 1/s (a2 -0.6..0.3), and just above it (a0 -0.9..-0.6) at zeta 1.2, p 1.5-3 1/s, where the margin "
    "(4-32) sets how fast a0 climbs (a larger margin lowers the box's top)",
    "reaction_compensation": "log grid around the pilot's best (kfp 3.2, kfv 0.32, kfi 32; wider grid kfp 1-32, "
    "kfv 0.1-3.2, kfi 3-100): wf^2 ~ Ke kfp puts kfp 2-10 at 20-40 rad/s on 150 N/m; the paper's "
    "(1000, 5, 6000) is far outside and scored as today's point",
    "parallel": "log grid over the pilot's region (best cf 0.06, ci 0.16 of cf 1e-3..0.3, ci 3e-3..3); "
    "Kp cf is parallel's kfp, Kp ci its kfi; it has no damping term",
    "impedance": "log grid around the pilot's best Md 0.25 kg, Bd 10 N s/m (sqrt(Ke/Md) = 24 rad/s on 150 N/m, "
    "critically damped near Bd = 2 sqrt(Ke Md) = 12 N s/m); Kd (the stiffness across the force) 30-300 N/m",
    "admittance": "log grid around the pilot's best Ma 0.02-0.05 kg, Ba 8.5 N s/m (Ma 1e-3..1, Ba 0.3..100)",
    "hybrid": "a first grid (kf 1.3-7.5, ki 0.1-10 1/s, kd 25-70 N s/m, around the pilot's kf 3.2, kd 40) had its "
    "best at its corner kf 7.5, kd 70 (within 0.003 N of each other over ki: the force PI's integral is slow "
    "beside kf Ke): this one goes on past it, kf 4.2-13, kd 50-140 N s/m, ki 0.3 and 3 1/s",
    "adaptive_poles": "the anchor's interface sets raw gains clipped to the gains mode's ranges (kfp >= 100, "
    "kfv >= 0.5, kfi >= 600: GAIN_RANGES), far above what the rated arm tolerates (kfp ~ 3, kfi ~ 30): the pilot "
    "ended every episode whatever the action; the grid spans the action's wf and p and both margins to show it",
}
#: today's gains of each policy, one more point of its grid (the CSV's ``default`` column marks it)
DEFAULT_POINTS: dict[str, dict[str, float]] = {
    "stable_poles": {"a0": FASTEST_STABLE_POLES[0], "a1": FASTEST_STABLE_POLES[1], "a2": FASTEST_STABLE_POLES[2],
                     "gains_stiffness_margin": 8.0},
    "reaction_compensation": {"kfp": control.PAPER_KFP, "kfv": control.PAPER_KFV, "kfi": control.PAPER_KFI},
    "parallel": {"cf": PARALLEL_CF, "ci": PARALLEL_CI},
    "impedance": {"md": classic.IMPEDANCE_MD, "bd": classic.IMPEDANCE_BD, "kd": classic.IMPEDANCE_KD},
    "admittance": {"ma": classic.ADMITTANCE_MA, "ba": classic.ADMITTANCE_BA},
    "hybrid": {"kf": classic.HYBRID_KF, "ki": classic.HYBRID_KI, "kd": classic.HYBRID_KD},
    "adaptive_poles": {"a0": FASTEST_STABLE_POLES[0], "a1": FASTEST_STABLE_POLES[1], "a2": FASTEST_STABLE_POLES[2],
                       "prior_margin": adaptive.PRIOR_MARGIN, "identified_margin": adaptive.IDENTIFIED_MARGIN},
    "position_only": {},
}  # fmt: skip


def _declare(name, kind, build, tuned=True):
    register(Declaration(name, kind, build, style=STYLES[name], tuned=tuned, grid=RATED_GRIDS.get(name),
                         grid_reason=RATED_GRID_REASONS.get(name), default_point=DEFAULT_POINTS.get(name),
                         baseline=True))  # fmt: skip


_declare("position_only", "classical", PositionOnly, tuned=False)
_declare("parallel", "classical", Parallel)
_declare("reaction_compensation", "classical", ReactionCompensation)
_declare("stable_poles", "classical", StablePoles)
_declare("adaptive_poles", "classical", AdaptivePoles)
_declare(ORACLE, "privileged", None, tuned=False)
_declare("impedance", "classical", Impedance)
_declare("admittance", "classical", Admittance)
_declare("hybrid", "classical", Hybrid)
# the ceiling's rows come from its cache: a reference, drawn in no figure
register(Declaration(CEILING, "reference"))
