"""The paper's tuning of the parallel controller, as code and a command (paper §3.1–3.2).

"The gains of the parallel controller have been selected over a wide range of values such that
near-optimum performance is obtained, in terms of force overshoot and force error after a period
of one time unit."  Here: a logarithmic grid over CF (m/N) and CI (m/(N s)) on the regulation
scenario, with the position loop fixed (ka = 1, kv = 20, kp = 100), and the objective

    J(CF, CI) = overshoot % / 100 + |fd − f|(tc + 1 s) / fd

(both terms are fractions of the desired force; an episode that ends early, unsafe or
unstable, or never touches the wall, scores inf).  The lowest J is chosen.

The paper names (ka, kv) = (0.001, 0.7) in [1e-4, 0.03] × [0.1, 3].  Read as the parallel force
gains (CF, CI) = (0.001, 0.7) in this loop, that pair is unstable (the third-order force dynamics
ka s³ + kv s² + kp (1 + ke CF) s + kp ke CI need CI < kv (1 + ke CF)/(ka ke) = 0.153 m/(N s));
read as position gains it contradicts "the gains of the position controller remain unaltered".
The command evaluates the paper's pair as (CF, CI) beside the grid and says so.

    python -m agents.tuning --out agents/tuning_results.csv
"""

from __future__ import annotations

import argparse
import csv
import math

import numpy as np
from tqdm import tqdm

from rcforce_gym.rollout import BatchMember, evaluate_batch

#: the paper's tuned pair, read as (CF, CI)
PAPER_PAIR = (0.001, 0.7)
CF_GRID = tuple(np.logspace(-5, -1, 17))
CI_GRID = tuple(np.logspace(-4, 0, 17))
#: parallel's stability limit on CI (m/(N s)) at the nominal stiffness, for the report
def parallel_ci_bound(cf: float, stiffness: float = 150.0, ka: float = 1.0, kv: float = 20.0) -> float:
    """CI below which ka s³ + kv s² + kp(1 + ke CF) s + kp ke CI is Hurwitz (m/(N s))."""
    return kv * (1.0 + stiffness * cf) / (ka * stiffness)


def objective(metrics: dict, force_target: float = 20.0) -> float:
    """J = overshoot/100 + |ef(tc + 1 s)|/fd; inf for an episode that failed."""
    if metrics["terminated"] or metrics["overshoot_pct"] is None or metrics["force_error_1s_N"] is None:
        return math.inf
    return metrics["overshoot_pct"] / 100.0 + metrics["force_error_1s_N"] / force_target


def _row(cf: float, ci: float, m: dict) -> dict:
    keys = ("overshoot_pct", "force_error_1s_N", "settling_time_s", "terminated")
    return {"cf": cf, "ci": ci, "objective": objective(m), **{k: m[k] for k in keys}}


def score(gains: tuple[float, float]) -> dict:
    """Run the regulation scenario with Parallel(cf, ci) and return its grid row."""
    return tune_parallel([gains[0]], [gains[1]], progress=False)[0]


def tune_parallel(cf_grid=CF_GRID, ci_grid=CI_GRID, progress: bool = True) -> list[dict]:
    """Score every (CF, CI) on the grid, all in batched rollouts; rows sorted by objective (best first)."""
    from agents.analytic import ENV_KWARGS, Parallel

    pairs = [(float(cf), float(ci)) for cf in cf_grid for ci in ci_grid]
    members = [BatchMember(lambda env, cf=cf, ci=ci: Parallel(env, cf=cf, ci=ci), [0]) for cf, ci in pairs]
    with tqdm(total=len(pairs), desc="parallel grid", disable=not progress) as bar:
        results = evaluate_batch({"task": "regulation", **ENV_KWARGS}, members, progress=bar.update)
    rows = [_row(cf, ci, res[0].metrics) for (cf, ci), res in zip(pairs, results)]
    return sorted(rows, key=lambda r: r["objective"])


def write_csv(rows: list[dict], path: str) -> None:
    """Write grid rows; inf objectives and undefined metrics are written as empty cells."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v) for k, v in r.items()})


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="agents/tuning_results.csv", help="CSV of the grid (default: %(default)s)")
    args = ap.parse_args(argv)
    rows = tune_parallel()
    write_csv(rows, args.out)
    best = rows[0]
    paper = score(PAPER_PAIR)
    print(f"best (CF, CI) = ({best['cf']:.3g} m/N, {best['ci']:.3g} m/(N s)): objective {best['objective']:.4f}, "
          f"overshoot {best['overshoot_pct']:.2f} %, |ef|(tc+1 s) {best['force_error_1s_N']:.4f} N")
    print(f"paper's pair read as (CF, CI) = {PAPER_PAIR}: objective {paper['objective']}, "
          f"terminated {bool(paper['terminated'])}; CI bound at CF = 0.001: {parallel_ci_bound(0.001):.3f} m/(N s)")
    print(f"grid written to {args.out}")


if __name__ == "__main__":
    main()
