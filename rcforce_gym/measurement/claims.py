"""The paper's section 3, claim by claim: the paper's figure, the measured one, whether it holds.

:data:`CLAIMS` is the table of claims: each names its section and statement, how it is measured
(a function of the run's rows, :class:`Evidence`) and the threshold it must meet; :func:`paper_claims`
walks it.
"""

from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rcforce_gym.agents.analytic import NOMINAL_STIFFNESS
from rcforce_gym.measurement.statistics import aggregates

#: the §3.2–3.3 claims are checked on the paper's scenarios and again on the rated arm, with its sensor
#: clean and realistic
CLAIM_VARIANTS = (
    ("", "regulation", "tracking"),
    ("rated arm", "rated_regulation", "rated_tracking"),
    ("rated arm, realistic sensor and 500 Hz loop", "rated_sensor_regulation", "rated_sensor_tracking"),
)
RC = "reaction_compensation"
#: the comparisons a claim's threshold is met by
COMPARISONS = {"<": operator.lt, "<=": operator.le, ">=": operator.ge}


class Evidence:
    """What the claims are measured on: a run's rows (one per episode) and their aggregates per
    (policy, scenario), with RC's sensitivity and tilted-wall episodes picked out."""

    def __init__(self, rows: list[dict[str, Any]]):
        self.rows = rows
        self.aggregates = aggregates(rows)
        self.sensitivity = {r["scenario"]: r for r in rows if r["policy"] == RC and r["group"] == "sensitivity"}
        self.tilted = [r for r in rows if r["policy"] == RC and r["group"] == "rated_tilted"]

    def mean(self, policy: str, scenario: str, metric: str) -> float | None:
        """``metric``'s mean over the episodes of ``policy`` on ``scenario``; None where it did not run."""
        for a in self.aggregates:
            if a["policy"] == policy and a["scenario"] == scenario:
                return a["metrics"][metric]["mean"]
        return None

    def record(self, policy: str, scenario: str) -> dict[str, Any] | None:
        """The first kept per-step record of ``policy`` on ``scenario``, or None."""
        for r in self.rows:
            if r["policy"] == policy and r["scenario"] == scenario and "record" in r:
                return r["record"]
        return None

    def terminated(self, policy: str, scenario: str) -> bool:
        return bool(self.mean(policy, scenario, "terminated") or 0.0)

    def failure(self, policy: str, scenario: str) -> str:
        """Why a claim has no measurement: the episode ended unstable, or no contact was sensed."""
        what = "ended terminated" if self.terminated(policy, scenario) else "never sensed contact"
        return f"{policy.replace('_', ' ')}'s episode {what}"


@dataclass(frozen=True)
class Measurement:
    """A claim's measured value and its detail.  The threshold is met by ``quantity`` (default: the
    value) against ``limit`` (default: the claim's threshold)."""

    value: float
    detail: str
    quantity: float | None = None
    limit: float | None = None


#: how a claim is measured: a Measurement, the reason it could not be (str: it counts as not holding),
#: or None where the run has not its scenarios (the claim is left out)
Measure = Callable[[Evidence], Measurement | str | None]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper's §3 and how it is checked.

    Attributes:
        id: a short name; section: the paper's section; statement: the claim as the tables print it.
        measure: how it is measured (:data:`Measure`).
        comparison: how the measured quantity must compare with the threshold (a key of :data:`COMPARISONS`).
        threshold: the limit (None: the measurement names it: another policy's error, a share of fd).
        paper: the paper's own figure, where it gives one.
    """

    id: str
    section: str
    statement: str
    measure: Measure
    comparison: str
    threshold: float | None = None
    paper: float | None = None


def _reduction(regulation: str, metric: str, unit: str) -> Measure:
    """(A − B)/A of ``metric`` on ``regulation``, A parallel's and B reaction compensation's."""

    def measure(ev: Evidence) -> Measurement | str | None:
        if ev.mean("parallel", regulation, "terminated") is None:
            return None
        a, b = ev.mean("parallel", regulation, metric), ev.mean(RC, regulation, metric)
        if ev.terminated(RC, regulation) or b is None:
            return ev.failure(RC, regulation)
        if a in (None, 0):  # the reference A has nothing to reduce: name it, not RC
            if a is None or ev.terminated("parallel", regulation):
                return ev.failure("parallel", regulation)
            return f"parallel's {metric} is 0: no reduction to measure"
        return Measurement((a - b) / a, f"A = {a:.4g} {unit}, B = {b:.4g} {unit}")

    return measure


def _tracks_better(tracking: str) -> Measure:
    """(A − B)/A of the RMS force error on ``tracking`` (A parallel, B RC); it holds where B < A."""

    def measure(ev: Evidence) -> Measurement | str | None:
        a = ev.mean("parallel", tracking, "rms_force_error_N")
        b = ev.mean(RC, tracking, "rms_force_error_N")
        if a is None:
            return None
        if ev.terminated(RC, tracking) or b is None:
            return ev.failure(RC, tracking)
        return Measurement((a - b) / a, f"RMS force error: parallel {a:.3f} N, RC {b:.3f} N", quantity=b, limit=a)

    return measure


def _stiffness_error(s: dict[str, Any]) -> float:
    """An episode's K̂e error, a signed fraction of the nominal stiffness."""
    return s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1


def _small_error_deviation(ev: Evidence) -> Measurement | None:
    """The largest |f − f_nominal| over the episodes below 20 % stiffness error; it holds under 1 % of fd."""
    nominal = ev.record(RC, "regulation")
    small = [s for s in ev.sensitivity.values() if abs(_stiffness_error(s)) < 0.2 - 1e-9]
    if nominal is None or not small:
        return None
    fd = float(np.max(nominal["force_desired"]))
    dev = max(float(np.max(np.abs(s["record"]["force"] - nominal["force"]))) for s in small)
    detail = (f"largest |f - f_nominal| over the episode: {dev:.3f} N "
              f"({100 * dev / fd:.2f} % of fd; 'too small' taken as under 1 %)")  # fmt: skip
    return Measurement(dev, detail, limit=0.01 * fd)


def _overshoot_at_40(ev: Evidence) -> Measurement | None:
    """The largest overshoot (%) of the ±40 % stiffness-error episodes."""
    at40 = [s for s in ev.sensitivity.values() if abs(abs(_stiffness_error(s)) - 0.4) < 1e-9]
    if not at40:
        return None
    worst = max(s["overshoot_pct"] for s in at40)
    return Measurement(worst, ", ".join(f"{s['scenario']}: {s['overshoot_pct']:.1f} %" for s in at40))


def _tilted_force(ev: Evidence) -> Measurement | str | None:
    """The largest steady-state force error (% of fd) on the tilted walls; unmeasured (a reason) where an
    episode ended terminated or never reached a steady state."""
    if not ev.tilted:
        return None
    ended = [r["scenario"] for r in ev.tilted if r["terminated"] or r["steady_state_error_pct"] is None]
    if ended:
        return f"RC ended terminated or never sensed contact on {', '.join(ended)}"
    worst = max(abs(r["steady_state_error_pct"]) for r in ev.tilted)
    return Measurement(worst, f"largest steady-state error {worst:.3g} % of fd")


def _tilted_tangential(ev: Evidence) -> Measurement | str | None:
    """The largest ratio of a tilted wall's RMS tangential error to the untilted wall's on its task."""
    if not ev.tilted:
        return None
    if (
        any(r["terminated"] for r in ev.tilted)
        or ev.terminated(RC, "rated_regulation")
        or ev.terminated(RC, "rated_tracking")
    ):
        return "RC ended terminated on a tilted or the straight wall: no steady tangential error to compare"
    tangential = {r["scenario"]: r["rms_tangential_error_m"] for r in ev.tilted}
    # rated_tilted_<task>_<angle> against the rated arm's straight wall, rated_<task>
    straight = {task: ev.mean(RC, f"rated_{task}", "rms_tangential_error_m") for task in ("regulation", "tracking")}
    worst = max(tangential.values())
    ratio = max(v / (straight[k.split("_")[2]] or math.inf) for k, v in tangential.items())
    detail = (f"RMS tangential error up to {1000 * worst:.1f} mm, {ratio:.1f} x the untilted wall's: "
              "σ per world axis puts the force damping kfv K̂e on the tangent once the force has a y component")  # fmt: skip
    return Measurement(ratio, detail)


def _convergence(sign: int) -> Measure:
    """The settling times from the nominal K̂e out to the largest error of ``sign``: the measured value is
    the last minus the first (s); it holds where none rises by more than one 1 ms control step (the
    settling time's resolution) on the next: the quantity is the largest rise beyond that tolerance."""

    def measure(ev: Evidence) -> Measurement | None:
        nominal = ev.mean(RC, "regulation", "settling_time_s")
        seq = sorted(
            (abs(_stiffness_error(s)), s["settling_time_s"])
            for s in ev.sensitivity.values()
            if np.sign(_stiffness_error(s)) == sign
        )
        if nominal is None or len(seq) < 2 or any(t is None for _, t in seq):
            return None
        times = [nominal] + [t for _, t in seq]
        rise = max(b - (a + 1e-3 + 1e-9) for a, b in itertools.pairwise(times))
        detail = ", ".join([f"0 %: {nominal:.3f} s"] + [f"{100 * e:.0f} %: {t:.3f} s" for e, t in seq])
        return Measurement(times[-1] - times[0], f"settling times {detail}", quantity=rise)

    return measure


def _variant_claims(label: str, regulation: str, tracking: str) -> tuple[Claim, ...]:
    """The §3.2–3.3 claims on one variant's regulation and tracking scenarios."""
    where = "" if not label else f" ({label})"
    return (
        Claim(
            f"overshoot_reduction/{regulation}",
            "3.2",
            "overshoot reduced by 47 % ((A - B)/A, A parallel, B reaction compensation)" + where,
            _reduction(regulation, "overshoot_pct", "%"),
            ">=",
            0.47,
            paper=0.47,
        ),
        Claim(
            f"force_error_reduction/{regulation}",
            "3.2",
            "force error one second after contact reduced by 6 %" + where,
            _reduction(regulation, "force_error_1s_N", "N"),
            ">=",
            0.06,
            paper=0.06,
        ),
        Claim(
            f"tracks_better/{tracking}",
            "3.3",
            "reaction compensation tracks the force better than parallel (Figs. 5, 6)" + where,
            _tracks_better(tracking),
            "<",
        ),
    )


#: the paper's claims in the order the tables print them
CLAIMS: tuple[Claim, ...] = (
    *(claim for variant in CLAIM_VARIANTS for claim in _variant_claims(*variant)),
    Claim(
        "small_stiffness_error",
        "3.4",
        "below 20 % stiffness error the difference in the force trajectory is too small to record",
        _small_error_deviation,
        "<",
    ),
    Claim(
        "overshoot_at_40",
        "3.4",
        "at 40 % stiffness error the overshoot does not exceed 15 %",
        _overshoot_at_40,
        "<=",
        15.0,
        paper=15.0,
    ),
    Claim(
        "tilted_force",
        "3",
        "RC controls the force along the constrained direction of a tilted wall "
        "(the rated arm, walls tilted ±0.2, ±0.4 rad, the references on the wall's known pose: normal force within "
        "1 % in steady state)",
        _tilted_force,
        "<",
        1.0,
    ),
    Claim(
        "tilted_tangential",
        "3",
        "... and the position along the unconstrained direction (tangential error within twice the straight wall's)",
        _tilted_tangential,
        "<=",
        2.0,
    ),
    *(
        Claim(
            f"convergence_{label}",
            "3.4",
            f"convergence is faster as the stiffness error grows (K̂e {label}; 1 ms tolerance)",
            _convergence(sign),
            "<=",
            0.0,
        )
        for sign, label in ((-1, "underestimated"), (1, "overestimated"))
    ),
)


def paper_claims(rows: list[dict[str, Any]], claims: tuple[Claim, ...] = CLAIMS) -> list[dict[str, Any]]:
    """Each claim of the paper's §3 whose scenarios ran: the paper's figure, the measured one, whether it holds
    (None where it could not be measured: the reason is its detail)."""
    evidence = Evidence(rows)
    out = []
    for claim in claims:
        result = claim.measure(evidence)
        if result is None:
            continue
        entry = {"section": claim.section, "claim": claim.statement, "paper": claim.paper}
        if isinstance(result, str):
            # unmeasured (the episode it needs ended, or never touched the wall): neither holds nor fails
            out.append({**entry, "measured": None, "detail": result, "holds": None})
            continue
        quantity = result.value if result.quantity is None else result.quantity
        limit = claim.threshold if result.limit is None else result.limit
        holds = bool(COMPARISONS[claim.comparison](quantity, limit))
        out.append({**entry, "measured": result.value, "detail": result.detail, "holds": holds})
    return out
