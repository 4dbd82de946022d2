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

    python -m rcforce_gym.tuning --policy parallel   # and impedance, admittance, hybrid
                                                                # (rcforce_gym.agents.classic)

In a checkout each writes its grid to the repository's agents/tuning_grids/POLICY.csv; an installed
package has no such folder, and there --out is required.

The rated tuning (a second mode) tunes every analytic and classic baseline and the adaptive anchor on the
development split of the rated benchmark (:func:`rcforce_gym.protocol.scenarios.development_scenarios`:
seeds 500 000 on, never the test split's: the twin of every test scenario and a few more), each over its grid
(its declaration's: :data:`rcforce_gym.policies.baselines.RATED_GRIDS`) with today's gains as one more point.
A point with any terminated development episode is infeasible; the choice is the feasible point with the lowest
mean headline ``rms_error_after_contact_N`` over every development episode (where none is feasible, the command
says so and the grid is to be widened; the least bad point is kept, flagged ``feasible: false``):

    python -m rcforce_gym.tuning --rated [--policy NAME]

It writes agents/tuning_grids/rated/POLICY.csv (every point with its score) and the chosen point of each
policy into agents/tuning_grids/rated/tuned.json (its constructor arguments ``params`` and env interface
overrides ``interface``, its score, the budget, the scenarios, seeds and commit), one policy at a time.
The paper's reproduction keeps its own gains: nothing here changes its scenarios.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from rcforce_gym.agents.analytic import ENV_KWARGS
from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.policies import registry
from rcforce_gym.policies.specs import ANALYTIC, PolicySpec
from rcforce_gym.protocol.scenarios import development_scenarios
from rcforce_gym.provenance import checkout_root, git_commit
from rcforce_gym.running.rollout import BatchMember, evaluate_batch
from rcforce_gym.running.runner import run_benchmark

from .rated_grids import rated_entry, rated_points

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


#: the grids of the classic baselines (python -m rcforce_gym.tuning --policy NAME), two gains each,
#: log-spaced
GRIDS = {
    "parallel": {"cf": CF_GRID, "ci": CI_GRID},
    "impedance": {"md": tuple(np.logspace(-4, 1, 16)), "bd": tuple(np.logspace(-1, 2.5, 15))},
    "admittance": {"ma": tuple(np.logspace(-6, 1, 15)), "ba": tuple(np.logspace(-2, 2, 17))},
    "hybrid": {"kf": tuple(np.logspace(-2, 2, 17)), "ki": tuple(np.logspace(-3, 3, 19))},
}


def _policy_class(name: str):
    return ANALYTIC[name]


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


# ---------------------------------------------------------------------------------------------------------------
# The rated tuning: the development split of the rated benchmark

#: development episodes per randomized scenario of a point's score (6 of them, and 12 fixed scenarios of one
#: episode each: 48 episodes a point)
RATED_EPISODES = 6
#: the best points re-scored on this many episodes per scenario, to see whether more episodes change the choice
RATED_CHECK_EPISODES, RATED_CHECK_TOP = 12, 3
#: the order --rated tunes them in: stable_poles first (the learning agents' base law)
RATED_ORDER = ("stable_poles", "reaction_compensation", "parallel", "impedance", "admittance", "hybrid",
               "adaptive_poles")  # fmt: skip
#: scored on the split as it is, beside them: position control has no force gains to tune
UNTUNED = ("position_only",)


@dataclass(frozen=True)
class TunedSpec(PolicySpec):
    """A :class:`PolicySpec` with its interface overrides beside its constructor arguments (``policy_factory``
    hands ``params`` whole to the constructor): the env and the policy that ``PolicySpec(name, kind,
    {**params, "interface": overrides})`` describes."""

    overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def interface(self) -> dict[str, Any]:
        return {**super().interface, **self.overrides}


def tuned_spec(policy: str, entry: dict[str, dict[str, Any]], name: str | None = None) -> TunedSpec:
    """The spec of a :func:`rated_entry` (or a tuned.json entry) of ``policy``, labelled ``name``."""
    return TunedSpec(name=name or policy, kind=policy, params=dict(entry["params"]), overrides=dict(entry["interface"]))


def score_episodes(rows: list[dict], scenarios) -> dict[str, Any]:
    """The score of one point from its benchmark rows: the mean headline over every episode (N; a missing
    headline, a contact sensed at the very last sample only, scores inf), the terminations, the peak joint
    speed (rad/s, over every episode), the mean share of control steps at the torque limit, the mean headline
    per scenario, and each episode's headline per scenario in seed order."""
    per: dict[str, list[float]] = {s.name: [] for s in scenarios}
    for r in rows:
        per[r["scenario"]].append(math.inf if r[HEADLINE] is None else float(r[HEADLINE]))
    speeds = [r["peak_joint_speed_rad_s"] for r in rows if r["peak_joint_speed_rad_s"] is not None]
    return {
        HEADLINE: float(np.mean([v for s in scenarios for v in per[s.name]])),
        "terminations": int(sum(bool(r["terminated"]) for r in rows)),
        "episodes": len(rows),
        "peak_joint_speed_rad_s": float(max(speeds)) if speeds else 0.0,
        "torque_at_limit_fraction": float(np.mean([r["torque_at_limit_fraction"] for r in rows])),
        "per_scenario": {name: float(np.mean(v)) for name, v in per.items()},
        "episode_headlines": per,
    }


def rate_points(policy: str, points: list[dict[str, float]], episodes: int = RATED_EPISODES, workers: int = 1,
                threads: int | None = 1, progress: bool = True, scenarios=None) -> list[dict[str, Any]]:  # fmt: skip
    """Score each point of ``policy`` on the development split (``episodes`` per scenario, or ``scenarios``),
    all in one batched benchmark run; one :func:`score_episodes` dict per point, in order."""
    scenarios = development_scenarios(episodes) if scenarios is None else scenarios
    specs = [tuned_spec(policy, rated_entry(policy, p), f"{policy}[{i}]") for i, p in enumerate(points)]
    rows = run_benchmark(specs, scenarios, nthread=threads, progress=progress, workers=workers)
    by_point: dict[str, list[dict]] = {s.name: [] for s in specs}
    for r in rows:
        by_point[r["policy"]].append(r)
    return [score_episodes(by_point[s.name], scenarios) for s in specs]


def feasible(score: dict[str, Any]) -> bool:
    """A point is feasible when none of its development episodes terminated (a terminated episode's headline is
    finite, scored to its nominal end: without this rule a point that ends episodes could still be chosen)."""
    return score["terminations"] == 0


def rated_order(scores: list[dict[str, Any]]) -> list[int]:
    """The points' indices, best first: the feasible points by their mean headline, then the infeasible ones by
    their mean headline, ties broken by fewer terminations, then by the grid's order."""
    return sorted(range(len(scores)), key=lambda i: (not feasible(scores[i]), scores[i][HEADLINE],
                                                     scores[i]["terminations"]))  # fmt: skip


def rated_csv_rows(policy: str, points: list[dict[str, float]], scores: list[dict[str, Any]], default: int | None):
    """The CSV rows of a rated grid, best first: the point's index and columns, whether it is today's gains, its
    score and its mean headline per scenario (``SCENARIO_N``)."""
    rows = []
    for i in rated_order(scores):
        s = scores[i]
        rows.append({
            "point": i, "default": int(i == default), **points[i], HEADLINE: s[HEADLINE],
            "terminations": s["terminations"], "episodes": s["episodes"],
            "peak_joint_speed_rad_s": s["peak_joint_speed_rad_s"],
            "torque_at_limit_fraction": s["torque_at_limit_fraction"],
            **{f"{name}_N": v for name, v in s["per_scenario"].items()},
        })  # fmt: skip
    return rows


def default_rated_dir() -> Path | None:
    """The repository's agents/tuning_grids/rated/ in a checkout, else None."""
    root = checkout_root()
    return None if root is None else root / "agents" / "tuning_grids" / "rated"


def _summary(score: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in score.items() if k != "episode_headlines"}


def tune_rated(policy: str, episodes: int = RATED_EPISODES, check_episodes: int = RATED_CHECK_EPISODES,
               workers: int = 1, threads: int | None = 1, progress: bool = True) -> tuple[list, dict]:  # fmt: skip
    """Score ``policy``'s rated grid and today's gains on the development split; the CSV rows (best first) and
    the chosen point's tuned.json entry (its params and interface, score, budget, scenarios and commit).  With
    ``check_episodes`` the best ``RATED_CHECK_TOP`` points are scored again on that many episodes per scenario
    (the entry's ``check``: whether the choice holds)."""
    declaration = registry.declared(policy)
    points = rated_points(policy)
    today = declaration.default_point if declaration.default_point is not None else points[0]
    if today not in points:
        points.append(dict(today))
    default = points.index(today)
    scenarios = development_scenarios(episodes)
    began = time.perf_counter()
    scores = rate_points(policy, points, workers=workers, threads=threads, progress=progress, scenarios=scenarios)
    wall = time.perf_counter() - began
    order = rated_order(scores)
    best = order[0]
    n = scores[best]["episodes"]
    entry = {
        **rated_entry(policy, points[best]),
        "point": best,
        "feasible": feasible(scores[best]),
        "feasible_points": sum(feasible(s) for s in scores),
        "score": _summary(scores[best]),
        "default_score": _summary(scores[default]),
        "episode_headlines": scores[best]["episode_headlines"],
        "budget": {"points": len(points), "episodes_per_point": n, "episodes": len(points) * n,
                   "wall_s": round(wall, 1)},
        "episodes_per_scenario": episodes,
        "scenarios": {s.name: list(s.seeds) for s in scenarios},
        "grid": {"blocks": [{k: list(v) for k, v in b.items()} for b in declaration.grid],
                 "default": today, "why": declaration.grid_reason or ""},
        "objective": OBJECTIVE_TEXT,
        "commit": git_commit(),
    }  # fmt: skip
    if check_episodes and len(points) > 1:
        top = order[:RATED_CHECK_TOP]
        began = time.perf_counter()
        again = rate_points(policy, [points[i] for i in top], episodes=check_episodes, workers=workers,
                            threads=threads, progress=progress)  # fmt: skip
        check_order = rated_order(again)
        entry["check"] = {
            "episodes_per_scenario": check_episodes,
            "points": [{"point": i, HEADLINE: s[HEADLINE], "terminations": s["terminations"]}
                       for i, s in zip(top, again)],
            "feasible": feasible(again[0]),
            "same_choice": top[check_order[0]] == best,
            "wall_s": round(time.perf_counter() - began, 1),
        }  # fmt: skip
        entry["budget"]["check_episodes"] = len(top) * again[0]["episodes"]
    return rated_csv_rows(policy, points, scores, default), entry


#: the objective as tuned.json states it
OBJECTIVE_TEXT = (
    f"the lowest mean {HEADLINE} over every development episode among the feasible points (none of their "
    "development episodes terminated); where no point is feasible, the lowest mean headline (a terminated "
    "episode scored to its nominal end, each step it did not run counting its target), ties broken by fewer "
    "terminations, then by the grid's order"
)


def write_rated_csv(rows: list[dict], path: str | Path) -> None:
    """Write a rated grid's rows (every value finite or inf, never NaN: a point's score is a mean of headlines)."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def read_rated_csv(path: str | Path) -> list[dict[str, float]]:
    """A rated grid's rows as numbers."""
    with open(path, newline="") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def update_tuned(path: str | Path, policy: str, entry: dict, section: str = "policies") -> None:
    """Write ``policy``'s entry into tuned.json (its other entries kept), atomically."""
    path = Path(path)
    data = json.loads(path.read_text()) if path.exists() else {}
    data.setdefault("about", TUNED_ABOUT)
    data.setdefault(section, {})[policy] = entry
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    tmp.replace(path)


TUNED_ABOUT = (
    "The baselines' gains tuned on the rated benchmark's development split (python -m rcforce_gym.evaluation."
    "tuning --rated): per policy the chosen point as constructor arguments (params) and env interface overrides "
    "(interface), to merge into a PolicySpec of that kind; its score and today's gains' score on the same "
    "episodes; the budget; the scenarios and seeds; the commit. The grids with every point's score are the CSVs "
    "beside this file. The paper's reproduction keeps its own gains."
)


def score_untuned(policy: str, episodes: int = RATED_EPISODES, threads: int | None = 1) -> dict:
    """The tuned.json entry of a policy without gains to tune: its score on the same development episodes."""
    scenarios = development_scenarios(episodes)
    began = time.perf_counter()
    score = rate_points(policy, [{}], threads=threads, progress=False, scenarios=scenarios)[0]
    return {
        **rated_entry(policy, {}),
        "score": _summary(score),
        "episode_headlines": score["episode_headlines"],
        "budget": {"points": 1, "episodes_per_point": score["episodes"], "episodes": score["episodes"],
                   "wall_s": round(time.perf_counter() - began, 1)},
        "episodes_per_scenario": episodes,
        "scenarios": {s.name: list(s.seeds) for s in scenarios},
        "why": "no force gains: position control with v = 0",
        "commit": git_commit(),
    }  # fmt: skip


def tunable_policies() -> tuple[str, ...]:
    """The declared policies with a rated tuning grid (:mod:`rcforce_gym.policies.registry`)."""
    return tuple(d.name for d in registry.declarations() if d.grid is not None)


def _main_rated(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    out = Path(args.out) if args.out else default_rated_dir()
    if out is None:
        ap.error("--out (a folder) is required outside a checkout of the repository")
    tunable = tunable_policies()
    if args.policy is not None and args.policy not in (*tunable, *UNTUNED):
        ap.error(f"--rated tunes {sorted(tunable)} and scores {list(UNTUNED)}, not {args.policy!r}")
    out.mkdir(parents=True, exist_ok=True)
    # RATED_ORDER first (the learning agents' base law leads), then any other declared grid
    policies = [args.policy] if args.policy else [*RATED_ORDER, *(p for p in tunable if p not in RATED_ORDER), *UNTUNED]
    for policy in policies:
        if policy in UNTUNED:
            entry = score_untuned(policy, args.episodes, args.threads)
            update_tuned(out / "tuned.json", policy, entry, section="untuned")
            s = entry["score"]
            print(f"{policy} (no gains): {s[HEADLINE]:.3f} N, {s['terminations']}/{s['episodes']} terminated")
            continue
        rows, entry = tune_rated(policy, args.episodes, args.check_episodes, args.workers, args.threads)
        write_rated_csv(rows, out / f"{policy}.csv")
        update_tuned(out / "tuned.json", policy, entry)
        s, d, b = entry["score"], entry["default_score"], entry["budget"]
        print(
            f"{policy}: {entry['params']} {entry['interface']}: {s[HEADLINE]:.3f} N, {s['terminations']}/"
            f"{s['episodes']} terminated, peak {s['peak_joint_speed_rad_s']:.2f} rad/s, at the torque limit "
            f"{100 * s['torque_at_limit_fraction']:.2f} % (today's gains {d[HEADLINE]:.3f} N, {d['terminations']} "
            f"terminated); {entry['feasible_points']} of {b['points']} points feasible (no terminated episode)"
            + ("" if entry["feasible"] else ": NO FEASIBLE POINT, widen the grid (policies.baselines.RATED_GRIDS)")
            + f"; {b['points']} points x {b['episodes_per_point']} episodes in {b['wall_s']:.0f} s"
            + (f"; the choice holds on {entry['check']['episodes_per_scenario']} episodes per scenario: "
               f"{entry['check']['same_choice']}" if "check" in entry else "")
        )  # fmt: skip
    print(f"written to {out}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m rcforce_gym.tuning", description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--policy",
        choices=sorted({*GRIDS, *tunable_policies(), *UNTUNED}),
        default=None,
        help="the controller to tune (default: parallel; with --rated every policy of RATED_ORDER in turn)",
    )
    ap.add_argument(
        "--rated",
        action="store_true",
        help="tune on the rated benchmark's development split (agents/tuning_grids/rated/), not the paper's scenario",
    )
    ap.add_argument(
        "--episodes",
        type=int,
        default=RATED_EPISODES,
        help=f"--rated: development episodes per scenario (default {RATED_EPISODES})",
    )
    ap.add_argument(
        "--check-episodes",
        type=int,
        default=RATED_CHECK_EPISODES,
        help=f"--rated: re-score the best {RATED_CHECK_TOP} points on this many episodes per scenario to see "
        f"whether more episodes change the choice (0: no check; default {RATED_CHECK_EPISODES})",
    )
    ap.add_argument("--workers", type=int, default=1, help="--rated: processes (default 1)")
    ap.add_argument("--threads", type=int, default=1, help="--rated: MuJoCo threads per process (default 1)")
    ap.add_argument(
        "--out",
        default=None,
        help="CSV of the grid (default in a checkout: the repository's agents/tuning_grids/POLICY.csv); with --rated "
        "the folder of the CSVs and tuned.json (default: agents/tuning_grids/rated/)",
    )
    args = ap.parse_args(argv)
    if args.rated:
        _main_rated(ap, args)
        return
    if args.policy is None:
        args.policy = "parallel"
    if args.policy not in GRIDS:
        ap.error(f"--policy {args.policy} is tuned with --rated only (the paper-era grids: {sorted(GRIDS)})")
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
