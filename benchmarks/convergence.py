"""Convergence of the physics step: RK4 and Euler at 1, 0.5, 0.25 and 0.125 ms against a converged run.

The controller runs at the default 1 kHz (servo once per control step, its torque held); only
MuJoCo's step changes.  Measured, for each integrator and step:

- reaction compensation (paper's gains) on the regulation scenario with K̂e 40 % low, exact and
  40 % high: overshoot (%) and settling time (s), against RK4 at 1/64 ms;
- the free-motion deviation: plain position control (residual action 0) against the closed-form
  error dynamics Ka ëp + Kv ėp + Kp ep = 0, largest |x − x_ideal| up to contact (mm).

    python benchmarks/convergence.py [--out benchmarks/results/convergence]

Prints a markdown table (the README's) and writes convergence.json and convergence.csv.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from rcforce_gym.agents import PositionOnly, ReactionCompensation
from rcforce_gym.agents.analytic import ENV_KWARGS
from rcforce_gym.running.rollout import BatchMember, evaluate_batch
from rcforce_gym.tasks import START_POSITION, TARGET_POSITION

STEPS_MS = (1.0, 0.5, 0.25, 0.125)
REFERENCE = ("RK4", 1.0 / 64)
STIFFNESS_ERRORS = (-0.4, 0.0, 0.4)
NOMINAL_KE = 150.0


def free_motion_deviation(record) -> float:
    """Largest |x − x_ideal| (m) before contact: x_ideal = xd − ep0 (1 + ω t) e^(−ω t), ω = 10 rad/s."""
    t, pos = record["time"], record["position"]
    before = ~np.cumsum(record["contact"]).astype(bool)
    ep0 = np.subtract(TARGET_POSITION, START_POSITION)
    w = 10.0  # rad/s: kp/ka = 100, kv/ka = 20, critically damped
    ideal = np.asarray(TARGET_POSITION) - ep0 * ((1.0 + w * t) * np.exp(-w * t))[:, None]
    return float(np.max(np.linalg.norm(pos[before] - ideal[before], axis=1)))


def run_setting(integrator: str, step_ms: float) -> dict:
    """One integrator and physics step: RC at the three K̂e and the free-motion run."""
    kwargs = {"task": "regulation", "integrator": integrator, "physics_timestep": step_ms / 1000.0, **ENV_KWARGS}
    members = [
        BatchMember(lambda env, e=e: ReactionCompensation(env, stiffness_estimate=NOMINAL_KE * (1 + e)), [0])
        for e in STIFFNESS_ERRORS
    ]
    members.append(BatchMember(PositionOnly, [0]))
    results = evaluate_batch(kwargs, members, nthread=1)
    row = {"integrator": integrator, "step_ms": step_ms}
    for e, res in zip(STIFFNESS_ERRORS, results):
        m = res[0].metrics
        row[f"overshoot_{round(100 * e):+d}"] = m["overshoot_pct"]
        row[f"settling_{round(100 * e):+d}"] = m["settling_time_s"]
    row["free_motion_mm"] = 1000.0 * free_motion_deviation(results[-1][0].record)
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="benchmarks/results/convergence", help="output folder (default: %(default)s)")
    args = ap.parse_args(argv)
    reference = run_setting(*REFERENCE)
    rows = [run_setting(integ, dt) for integ in ("RK4", "Euler") for dt in STEPS_MS]
    for row in rows:
        for e in STIFFNESS_ERRORS:
            key = f"overshoot_{round(100 * e):+d}"
            row[f"overshoot_error_{round(100 * e):+d}"] = row[key] - reference[key]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "convergence.json").write_text(json.dumps({"reference": reference, "rows": rows}, indent=2))
    with open(out / "convergence.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    labels = [f"{round(100 * e):+d} %" for e in STIFFNESS_ERRORS]
    print(
        "| integrator | step (ms) | "
        + " | ".join(f"overshoot K̂e {lab}" for lab in labels)
        + " | "
        + " | ".join(f"settling K̂e {lab} (s)" for lab in labels)
        + " | largest overshoot error (points) | free motion (mm) |"
    )
    print("|---" * (4 + 2 * len(labels)) + "|")

    def line(row, name):
        over = " | ".join(f"{row[f'overshoot_{round(100 * e):+d}']:.3f} %" for e in STIFFNESS_ERRORS)
        settle = " | ".join(f"{row[f'settling_{round(100 * e):+d}']:.3f}" for e in STIFFNESS_ERRORS)
        worst = max((abs(row.get(f"overshoot_error_{round(100 * e):+d}", 0.0)) for e in STIFFNESS_ERRORS), default=0.0)
        return f"| {name} | {row['step_ms']:g} | {over} | {settle} | {worst:.4f} | {row['free_motion_mm']:.4f} |"

    print(line(reference, f"{reference['integrator']} (converged)"))
    for row in rows:
        print(line(row, row["integrator"]))
    print(f"\nwrote {out / 'convergence.json'}, {out / 'convergence.csv'}")


if __name__ == "__main__":
    main()
