"""The paper's section 3, claim by claim: the paper's figure, the measured one, whether it holds."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from rcforce_gym.agents.analytic import NOMINAL_STIFFNESS

from .statistics import aggregates

#: the §3.2–3.3 claims are checked on the paper's scenarios and again with realistic actuators and sensors
CLAIM_VARIANTS = (
    ("", "regulation", "tracking"),
    ("100 N m torque limit", "torque_limited_regulation", "torque_limited_tracking"),
    ("realistic sensor and 500 Hz loop", "sensor_regulation", "sensor_tracking"),
)


def _find(aggs, policy, scenario, metric, stat="mean"):
    for a in aggs:
        if a["policy"] == policy and a["scenario"] == scenario:
            return a["metrics"][metric][stat]
    return None


def _record(rows, policy, scenario):
    for r in rows:
        if r["policy"] == policy and r["scenario"] == scenario and "record" in r:
            return r["record"]
    return None


def paper_claims(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each claim of the paper's §3: the paper's figure, the measured one, whether it holds."""
    aggs = aggregates(rows)
    claims = []

    def terminated(policy, scenario):
        return bool(_find(aggs, policy, scenario, "terminated") or 0.0)

    def failure(policy, scenario) -> str:
        """Why a claim has no measurement: the episode ended unstable, or no contact was sensed."""
        what = "ended terminated" if terminated(policy, scenario) else "never sensed contact"
        return f"{policy.replace('_', ' ')}'s episode {what}"

    for label, regulation, tracking in CLAIM_VARIANTS:
        where = "" if not label else f" ({label})"
        if _find(aggs, "parallel", regulation, "terminated") is not None:
            for section, claim, metric, paper, unit in (
                (
                    "3.2",
                    "overshoot reduced by 47 % ((A - B)/A, A parallel, B reaction compensation)",
                    "overshoot_pct",
                    0.47,
                    "%",
                ),
                ("3.2", "force error one second after contact reduced by 6 %", "force_error_1s_N", 0.06, "N"),
            ):
                a, b = (
                    _find(aggs, "parallel", regulation, metric),
                    _find(aggs, "reaction_compensation", regulation, metric),
                )
                if terminated("reaction_compensation", regulation) or b is None or a in (None, 0):
                    claims.append(
                        {
                            "section": section,
                            "claim": claim + where,
                            "paper": paper,
                            "measured": None,
                            "detail": failure("reaction_compensation", regulation),
                            "holds": False,
                        }
                    )
                    continue
                red = (a - b) / a
                claims.append(
                    {
                        "section": section,
                        "claim": claim + where,
                        "paper": paper,
                        "measured": red,
                        "detail": f"A = {a:.4g} {unit}, B = {b:.4g} {unit}",
                        "holds": bool(red >= paper),
                    }
                )
        a = _find(aggs, "parallel", tracking, "rms_force_error_N")
        b = _find(aggs, "reaction_compensation", tracking, "rms_force_error_N")
        if a is not None:
            claim = "reaction compensation tracks the force better than parallel (Figs. 5, 6)" + where
            if terminated("reaction_compensation", tracking) or b is None:
                claims.append(
                    {
                        "section": "3.3",
                        "claim": claim,
                        "paper": None,
                        "measured": None,
                        "detail": failure("reaction_compensation", tracking),
                        "holds": False,
                    }
                )
            else:
                claims.append(
                    {
                        "section": "3.3",
                        "claim": claim,
                        "paper": None,
                        "measured": (a - b) / a,
                        "detail": f"RMS force error: parallel {a:.3f} N, RC {b:.3f} N",
                        "holds": bool(b < a),
                    }
                )

    nominal = _record(rows, "reaction_compensation", "regulation")
    sens = {r["scenario"]: r for r in rows if r["policy"] == "reaction_compensation" and r["group"] == "sensitivity"}
    small = [s for s in sens.values() if abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) < 0.2 - 1e-9]
    if nominal is not None and small:
        fd = float(np.max(nominal["force_desired"]))
        dev = max(float(np.max(np.abs(s["record"]["force"] - nominal["force"]))) for s in small)
        claims.append(
            {
                "section": "3.4",
                "claim": "below 20 % stiffness error the difference in the force trajectory is too small to record",
                "paper": None,
                "measured": dev,
                "detail": f"largest |f - f_nominal| over the episode: {dev:.3f} N "
                f"({100 * dev / fd:.2f} % of fd; 'too small' taken as under 1 %)",
                "holds": bool(dev < 0.01 * fd),
            }
        )
    at40 = [s for s in sens.values() if abs(abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) - 0.4) < 1e-9]
    if at40:
        worst = max(s["overshoot_pct"] for s in at40)
        detail = ", ".join(f"{s['scenario']}: {s['overshoot_pct']:.1f} %" for s in at40)
        claims.append(
            {
                "section": "3.4",
                "claim": "at 40 % stiffness error the overshoot does not exceed 15 %",
                "paper": 15.0,
                "measured": worst,
                "detail": detail,
                "holds": bool(worst <= 15.0),
            }
        )
    tilted = [r for r in rows if r["policy"] == "reaction_compensation" and r["group"] == "tilted"]
    if tilted:
        worst_force = max(
            abs(r["steady_state_error_pct"] or math.inf) if not r["terminated"] else math.inf for r in tilted
        )
        tangential = {r["scenario"]: r["rms_tangential_error_m"] for r in tilted}
        straight = {
            task: _find(aggs, "reaction_compensation", task, "rms_tangential_error_m")
            for task in ("regulation", "tracking")
        }
        worst_tan = max(tangential.values())
        ratio = max(v / (straight[k.split("_")[1]] or math.inf) for k, v in tangential.items())
        claims.append(
            {
                "section": "3",
                "claim": "RC controls the force along the constrained direction without being told it "
                "(walls tilted ±0.2, ±0.4 rad: normal force within 1 % in steady state)",
                "paper": None,
                "measured": worst_force,
                "detail": f"largest steady-state error {worst_force:.3g} % of fd",
                "holds": bool(worst_force < 1.0),
            }
        )
        claims.append(
            {
                "section": "3",
                "claim": "... and the position along the unconstrained direction (tangential error "
                "within twice the paper's wall's)",
                "paper": None,
                "measured": ratio,
                "detail": f"RMS tangential error up to {1000 * worst_tan:.1f} mm, {ratio:.1f} x the untilted wall's: "
                "σ per world axis puts the force damping kfv K̂e on the tangent once the force has a y component",
                "holds": bool(ratio <= 2.0),
            }
        )
    nominal_settle = _find(aggs, "reaction_compensation", "regulation", "settling_time_s")
    for sign, label in ((-1, "underestimated"), (1, "overestimated")):
        seq = sorted(
            (abs(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1), s["settling_time_s"])
            for s in sens.values()
            if np.sign(s["stiffness_estimate"] / NOMINAL_STIFFNESS - 1) == sign
        )
        if nominal_settle is None or len(seq) < 2 or any(t is None for _, t in seq):
            continue
        times = [nominal_settle] + [t for _, t in seq]
        # non-increasing within one 1 ms control step, the resolution of the settling time
        faster = all(b_ <= a_ + 1e-3 + 1e-9 for a_, b_ in itertools.pairwise(times))
        detail = ", ".join([f"0 %: {nominal_settle:.3f} s"] + [f"{100 * e:.0f} %: {t:.3f} s" for e, t in seq])
        claims.append(
            {
                "section": "3.4",
                "claim": f"convergence is faster as the stiffness error grows (K̂e {label}; 1 ms tolerance)",
                "paper": None,
                "measured": times[-1] - times[0],
                "detail": f"settling times {detail}",
                "holds": bool(faster),
            }
        )
    return claims
