"""An independent check of the ceiling: another method on another knot grid, started from the cached sequence
(:func:`independent_search`): CMA-ES (the ``cma`` package, seeded) on a piecewise-linear correction with knots
every :data:`CHECK_SPACING` from :data:`CHECK_FROM` before the sequence's contact to :data:`CHECK_TO` after it,
each candidate scored by the benchmark's headline.  How much lower it gets says how far the ceiling is from a
local optimum.  ``python -m rcforce_gym.ceiling.check [SCENARIO/SEED ...]`` runs it on cached episodes.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import cma
import numpy as np

from rcforce_gym.ceiling.cache import CACHE, TORQUES_FILE, read_csv
from rcforce_gym.ceiling.episodes import Episode, covered_scenarios
from rcforce_gym.ceiling.replay import EpisodeReplay, contact_step_of, full_length
from rcforce_gym.ceiling.search import knot_basis, knot_steps

#: the check's knots: every CHECK_SPACING s from CHECK_FROM before the contact to CHECK_TO after it (a grid
#: unlike the refinement's: even, coarser, wider), CMA-ES's first step (N m), its population and seed
CHECK_SPACING = 0.015
CHECK_FROM = 0.15
CHECK_TO = 0.3
CHECK_SIGMA = 0.5
CHECK_POPULATION = 16
CHECK_SEED = 7
#: the check's default budget: replays per episode
CHECK_BUDGET = 3000


@dataclass
class CheckResult:
    """The check on one episode: the sequence's headline, the lowest the check found, its replays."""

    start_headline: float
    headline: float
    rollouts: int

    @property
    def lower_pct(self) -> float:
        """How much lower the check found (% of the sequence's headline)."""
        return 100.0 * (self.start_headline - self.headline) / self.start_headline


def independent_search(replay: EpisodeReplay, torques: np.ndarray, budget: int = CHECK_BUDGET,
                       seed: int = CHECK_SEED) -> CheckResult:  # fmt: skip
    """CMA-ES on a correction of ``torques`` (T, 2) N m with the check's knots, at most ``budget`` replays."""
    warm = full_length(np.asarray(torques, dtype=np.float64), replay.steps)
    c = contact_step_of(replay, warm)
    c = replay.steps // 2 if c is None else c
    times = np.arange(c * replay.period - CHECK_FROM, c * replay.period + CHECK_TO + 1e-9, CHECK_SPACING)
    basis = knot_basis(replay.steps, knot_steps(replay.steps, times, replay.period))
    dim = 2 * basis.shape[1]
    h0 = float(replay.headlines(replay.run(warm[None]))[0])
    es = cma.CMAEvolutionStrategy(np.zeros(dim), CHECK_SIGMA, {"popsize": CHECK_POPULATION, "seed": int(seed),
                                                                "verbose": -9})  # fmt: skip
    best, rollouts = h0, 2
    while rollouts + CHECK_POPULATION <= budget and not es.stop():
        xs = np.array(es.ask())
        p = xs.reshape(len(xs), basis.shape[1], 2)
        heads = replay.headlines(replay.run(warm[None] + np.einsum("tm,kmj->ktj", basis, p)))
        rollouts += len(xs)
        es.tell(list(xs), [float(h) for h in heads])
        best = min(best, float(np.min(heads)))
    return CheckResult(h0, best, rollouts)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rcforce_gym.ceiling.check", description=__doc__.split("\n\n")[0])
    parser.add_argument("episodes", nargs="*", help="SCENARIO/SEED of cached episodes (default: the first three)")
    parser.add_argument("--budget", type=int, default=CHECK_BUDGET, help="replays per episode (default %(default)s)")
    parser.add_argument("--cache", type=str, default=str(CACHE), help="the cache folder (default agents/ceiling)")
    args = parser.parse_args(argv)
    if args.budget < CHECK_POPULATION + 2:
        parser.error(f"--budget must be >= {CHECK_POPULATION + 2}")
    rows = {f"{r['scenario']}/{r['seed']}": r for r in read_csv(f"{args.cache}/ceiling.csv")}
    keys = args.episodes or list(rows)[:3]
    unknown = [k for k in keys if k not in rows]
    if unknown:
        parser.error(f"not in the cache: {unknown}")
    scenarios = {s.name: s for s in covered_scenarios(1)}  # the arguments; the seed is the key's
    torques = np.load(f"{args.cache}/{TORQUES_FILE}")
    out = {}
    for key in keys:
        name, seed = key.rsplit("/", 1)
        began = time.perf_counter()
        replay = EpisodeReplay(Episode(scenarios[name], int(seed)))
        result = independent_search(replay, torques[key], args.budget)
        out[key] = {"ceiling_N": result.start_headline, "check_N": result.headline, "lower_pct": result.lower_pct,
                    "replays": result.rollouts, "seconds": round(time.perf_counter() - began, 1)}  # fmt: skip
        print(f"{key}: ceiling {result.start_headline:.4f} N, check {result.headline:.4f} N "
              f"({result.lower_pct:.2f} % lower, {result.rollouts} replays)", flush=True)  # fmt: skip
    print(json.dumps(out, indent=1, allow_nan=False) if all(math.isfinite(v["check_N"]) for v in out.values()) else out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
