"""``python -m rcforce_gym.ceiling`` (``rcforce-ceiling``): the evaluated policies on the covered episodes, each
episode's ceiling, and the cache ``agents/ceiling/`` written with its provenance."""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rcforce_gym.ceiling import search, told
from rcforce_gym.ceiling.bound import Budgets, evaluated_specs, policy_runs, run_ceiling
from rcforce_gym.ceiling.cache import CACHE, headroom, kwargs_text, write_cache
from rcforce_gym.ceiling.episodes import RANDOMIZED_EPISODES, covered_scenarios, episodes_of
from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.provenance import git_commit, package_versions


def summary_table(table: Sequence[dict[str, Any]]) -> str:
    """The per-split lines the command prints (:func:`rcforce_gym.ceiling.cache.headroom`'s entries)."""

    def num(e, key, fmt):
        v = e.get(key)
        return format(v, fmt) if v is not None else "-"

    lines = [
        (
            f"{'split':21s} {'eps':>3s} {'ceiling':>7s}  {'best policy (mean)':>30s} {'per-ep best':>11s}  "
            f"{'headroom':>15s}  {'per-ep headroom':>15s}  {'improved':>8s}  {'in impact':>9s}"
        )
    ]
    for e in table:
        best = f"{e.get('best_policy', '-')} {num(e, 'best_policy_mean_N', '.3f')}"
        lines.append(
            f"{e['group']:21s} {e['episodes']:3d} {e['ceiling_mean_N']:7.3f}  {best:>30s} "
            f"{num(e, 'per_episode_best_mean_N', '11.3f')}  "
            f"{num(e, 'headroom_N', '6.3f')} N {num(e, 'headroom_pct', '5.1f')} %  "
            f"{num(e, 'per_episode_headroom_N', '6.3f')} N {num(e, 'per_episode_headroom_pct', '5.1f')} %  "
            f"{str(e.get('improved', '-')) + '/' + str(e['episodes']):>8s}  {num(e, 'impact_share_of_headroom_pct', '7.1f')} %"
        )
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m rcforce_gym.ceiling",
        description="The benchmark's ceiling on the test split's rated episodes: every evaluated policy's torques "
        "replayed, the best optimized with full knowledge of the episode; writes agents/ceiling/.",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=RANDOMIZED_EPISODES,
        help="episodes of each randomized split (their first seeds; default %(default)s)",
    )
    parser.add_argument(
        "--told-budget",
        type=int,
        default=told.BUDGET,
        help="closed-loop runs of the told law's CMA-ES search per episode (default %(default)s)",
    )
    parser.add_argument(
        "--closed-budget",
        type=int,
        default=told.REFINE_BUDGET,
        help="closed-loop runs of its closed-loop refinement per episode (0: none; default %(default)s)",
    )
    parser.add_argument(
        "--budget",
        type=int,
        default=search.BUDGET,
        help="whole-episode open-loop replays of the local refinement per episode (0: none; default %(default)s)",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes (default %(default)s)")
    parser.add_argument("--scenarios", nargs="*", default=None, help="only these scenarios (default: all covered)")
    parser.add_argument("--out", type=Path, default=CACHE, help="the cache folder (default agents/ceiling)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def _selected(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list:
    """The covered scenarios the command runs: every one, or those ``--scenarios`` names."""
    scenarios = covered_scenarios(args.episodes)
    if args.scenarios:
        unknown = sorted(set(args.scenarios) - {s.name for s in scenarios})
        if unknown:
            parser.error(f"unknown scenarios {unknown}; covered: {[s.name for s in scenarios]}")
        scenarios = [s for s in scenarios if s.name in args.scenarios]
    return scenarios


def _provenance(argv, args, specs, scenarios, results, table, deviation, seconds, load_before) -> dict[str, Any]:
    """ceiling.json: what ran, on what, with which optimizer settings, and what it found and took."""
    return {
        "what": "the benchmark's ceiling: per covered test-split episode, the lowest headline among every evaluated "
        "policy's replayed torque sequence, the told law's (rcforce_gym.ceiling.told) and the local refinement's "
        "(rcforce_gym.ceiling.search); its realized motor torques in torques.npz",
        "metric": HEADLINE,
        "git_commit": git_commit(),
        "packages": package_versions(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {
            "cpu_count": os.cpu_count(),
            "platform": platform.platform(),
            "processor": platform.processor(),
            "python": platform.python_version(),
        },
        "command": " ".join(["python -m rcforce_gym.ceiling", *(argv if argv is not None else sys.argv[1:])]),
        "budgets": {
            "told_runs_per_episode": args.told_budget,
            "closed_loop_runs_per_episode": args.closed_budget,
            "replays_per_episode": args.budget,
            "note": "closed-loop runs mostly of the episode's first told.PREFIX_AFTER_CONTACT s after contact; "
            "replays whole episodes; beside them one replay of every evaluated policy's torques",
        },
        "told_law": {
            "method": "CMA-ES (cma, seeded) on an approach-and-brake law told the episode (the wall, the true "
            "state, the plant's inverse dynamics, its friction), closed loop through the actuator stage",
            "parameters": [dict(zip(("name", "low", "high", "log", "unit"), p)) for p in told.PARAMETERS],
            "start": told.START,
            "sigma0": told.SIGMA0,
            "population": told.POPULATION,
            "restarts": told.RESTARTS,
            "seed": told.SEED,
            "prefix_after_contact_s": told.PREFIX_AFTER_CONTACT,
            "finalists": told.FINALISTS,
            "refine_offsets_s": list(told.REFINE_OFFSETS),
            "refine_sigma_m_s": told.REFINE_SIGMA,
            "refine_population": told.REFINE_POPULATION,
        },
        "optimizer": {
            "method": "Levenberg-Marquardt on a piecewise-linear correction of the best start's realized torques, "
            "central finite-difference Jacobians of the per-step force errors, batched copies of the episode, every "
            "step judged by the benchmark's headline",
            "stages": [list(stage) for stage in search.STAGES],
            "broyden_steps": search.BROYDEN_STEPS,
            "impact_knot_offsets_s": list(search.IMPACT_OFFSETS),
            "hold_knots": search.HOLD_KNOTS,
            "hold_start_s": search.HOLD_START,
            "hold_ramp_s": search.HOLD_RAMP,
            "fd_step_Nm": search.FD_STEP,
            "dampings": list(search.DAMPINGS),
            "stretches": list(search.STRETCHES),
        },
        "told_parameters": {f"{r.row['scenario']}/{r.row['seed']}": r.told_parameters for r in results},
        "policies": [s.name for s in specs],
        "episodes": {s.name: [int(x) for x in s.seeds] for s in scenarios},
        # what each covered scenario was: ceiling_rows ignores a scenario whose arguments have changed since
        "scenario_kwargs": {s.name: kwargs_text(s.env_kwargs) for s in scenarios},
        "randomized_episodes": args.episodes,
        "replay_max_deviation_N": deviation,
        "headroom": table,
        "seconds": seconds,
        "episode_seconds": {f"{r.row['scenario']}/{r.row['seed']}": round(r.seconds, 1) for r in results},
        "workers": args.workers,
        # what else ran: the machine's load (1, 5, 15 min) as the run began and as it ended
        "load_average": {"start": load_before, "end": [round(x, 2) for x in os.getloadavg()]},
    }


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    try:
        budgets = Budgets(args.told_budget, args.closed_budget, args.budget).check()
    except ValueError as err:
        parser.error(str(err).replace("budgets.told", "--told-budget").replace("budgets.closed", "--closed-budget")
                     .replace("budgets.replays", "--budget"))  # fmt: skip
    began = time.perf_counter()
    load_before = [round(x, 2) for x in os.getloadavg()]
    scenarios = _selected(parser, args)
    specs = evaluated_specs()
    rows = policy_runs(specs, scenarios, workers=args.workers, progress=not args.no_progress)
    policies_seconds = time.perf_counter() - began
    results = run_ceiling(episodes_of(scenarios), rows, budgets, workers=args.workers, progress=not args.no_progress)
    table = headroom([*(r for res in results for r in res.policies), *(res.row for res in results)])
    deviation = max(abs(p["replayed_" + HEADLINE] - p[HEADLINE]) for res in results for p in res.policies
                    if p[HEADLINE] is not None and p["replayed_" + HEADLINE] is not None)  # fmt: skip
    wall = time.perf_counter() - began
    seconds = {"policies": round(policies_seconds, 1), "ceiling": round(wall - policies_seconds, 1),
               "wall": round(wall, 1)}  # fmt: skip
    provenance = _provenance(argv, args, specs, scenarios, results, table, deviation, seconds, load_before)
    write_cache(args.out, results, provenance)
    print("covered: " + ", ".join(f"{s.name} seeds {s.seeds[0]}" + (f"–{s.seeds[-1]}" if len(s.seeds) > 1 else "")
                                   for s in scenarios))  # fmt: skip
    print(summary_table(table))
    print(
        f"replay: max |replayed − evaluated| headline over {sum(len(r.policies) for r in results)} policy "
        f"episodes: {deviation:.3g} N"
    )
    print(f"wall time {wall:.0f} s (policies {policies_seconds:.0f} s) on {os.cpu_count()} cores; wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
