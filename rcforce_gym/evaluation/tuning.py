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

    python -m rcforce_gym.evaluation.tuning --policy parallel   # and impedance, admittance, hybrid
                                                                # (rcforce_gym.agents.classic)

In a checkout each writes its grid to the repository's agents/tuning_grids/POLICY.csv; an installed
package has no such folder, and there --out is required.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rcforce_gym.agents.analytic import ENV_KWARGS, Parallel

from .policies import CLASSIC
from .provenance import checkout_root
from .rollout import BatchMember, evaluate_batch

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


#: the grids of the classic baselines (python -m rcforce_gym.evaluation.tuning --policy NAME), two gains each,
#: log-spaced
GRIDS = {
    "parallel": {"cf": CF_GRID, "ci": CI_GRID},
    "impedance": {"md": tuple(np.logspace(-4, 1, 16)), "bd": tuple(np.logspace(-1, 2.5, 15))},
    "admittance": {"ma": tuple(np.logspace(-6, 1, 15)), "ba": tuple(np.logspace(-2, 2, 17))},
    "hybrid": {"kf": tuple(np.logspace(-2, 2, 17)), "ki": tuple(np.logspace(-3, 3, 19))},
}


def _policy_class(name: str):
    return {"parallel": Parallel, **CLASSIC}[name]


def tune(policy: str = "parallel", progress: bool = True, grid: dict | None = None) -> list[dict]:
    """Score every pair of ``policy``'s grid in batched rollouts; rows sorted by objective (best first)."""
    cls = _policy_class(policy)
    (name_a, values_a), (name_b, values_b) = (grid or GRIDS[policy]).items()
    pairs = [{name_a: float(a), name_b: float(b)} for a in values_a for b in values_b]
    members = [BatchMember(lambda env, kw=kw: cls(env, **kw), [0]) for kw in pairs]
    with tqdm(total=len(pairs), desc=f"{policy} grid", disable=not progress) as bar:
        results = evaluate_batch({"task": "regulation", **ENV_KWARGS}, members, progress=bar.update)
    keys = ("overshoot_pct", "force_error_1s_N", "settling_time_s", "terminated")
    rows = [
        {**kw, "objective": objective(r[0].metrics), **{k: r[0].metrics[k] for k in keys}}
        for kw, r in zip(pairs, results)
    ]
    return sorted(rows, key=lambda r: r["objective"])


def score(gains: tuple[float, float]) -> dict:
    """Run the regulation scenario with Parallel(cf, ci) and return its grid row."""
    return tune("parallel", progress=False, grid={"cf": [gains[0]], "ci": [gains[1]]})[0]


def write_csv(rows: list[dict], path: str | Path) -> None:
    """Write grid rows; inf objectives and undefined metrics are written as empty cells."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow(
                {k: ("" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v) for k, v in r.items()}
            )


def default_grid_path(policy: str) -> Path | None:
    """Where ``policy``'s grid is kept: the repository's agents/tuning_grids/POLICY.csv in a checkout, else None
    (not the working directory's: the command may run from anywhere)."""
    root = checkout_root()
    return None if root is None else root / "agents" / "tuning_grids" / f"{policy}.csv"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy", choices=sorted(GRIDS), default="parallel", help="the controller to tune (default: parallel)"
    )
    ap.add_argument(
        "--out",
        default=None,
        help="CSV of the grid (default in a checkout: the repository's agents/tuning_grids/POLICY.csv)",
    )
    args = ap.parse_args(argv)
    out = args.out or default_grid_path(args.policy)
    if out is None:
        ap.error(
            "--out is required outside a checkout of the repository (an installed package has no agents/tuning_grids/)"
        )
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    rows = tune(args.policy)
    write_csv(rows, out)
    best = rows[0]
    gains = ", ".join(f"{k} = {best[k]:.3g}" for k in GRIDS[args.policy])
    print(
        f"best {args.policy}: {gains}: objective {best['objective']:.4f}, overshoot {best['overshoot_pct']:.2f} %, "
        f"|ef|(tc+1 s) {best['force_error_1s_N']:.4f} N"
    )
    if args.policy == "parallel":
        paper = score(PAPER_PAIR)
        print(
            f"paper's pair read as (CF, CI) = {PAPER_PAIR}: objective {paper['objective']}, terminated "
            f"{bool(paper['terminated'])}; CI bound at CF = 0.001: {parallel_ci_bound(0.001):.3f} m/(N s)"
        )
    print(f"grid written to {out}")


if __name__ == "__main__":
    main()
