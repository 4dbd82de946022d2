"""One episode's ceiling and every covered one's: the evaluated policies' realized torques (the warm starts),
their replays, the optimizer on the best of them, and the lowest headline of all, scored by the benchmark's
metrics on its own replay."""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from rcforce_gym.ceiling.cache import CEILING, POLICY_METRICS
from rcforce_gym.ceiling.episodes import Episode
from rcforce_gym.ceiling.replay import EpisodeReplay, full_length
from rcforce_gym.ceiling.search import BUDGET, STARTS, OptimizerResult, refine
from rcforce_gym.measurement.metrics import HEADLINE
from rcforce_gym.protocol.scenarios import GROUPS, Scenario
from rcforce_gym.running import runner


# --- the evaluated policies' episodes ----------------------------------------------------------------
def evaluated_specs() -> list:
    """The default evaluation's policies (:func:`rcforce_gym.policies.specs.default_policy_specs`)."""
    from rcforce_gym.policies.specs import default_policy_specs

    return default_policy_specs()


def policy_runs(specs, scenarios: Sequence[Scenario], workers: int = 1, progress: bool = True) -> list[dict]:
    """Every policy's rows on ``scenarios`` (:func:`rcforce_gym.running.runner.run_benchmark`'s), each with its
    realized motor torque sequence under ``"torques"`` ((T, 2) N m, one pair per control step: the record's
    torque column after the reset's entry) in place of its record."""
    # every group's records (the runner keeps the plotted groups' by default)
    rows = runner.run_benchmark(specs, list(scenarios), progress=progress, workers=workers, records=GROUPS)
    for r in rows:
        record = r.pop("record")
        r["torques"] = np.asarray(record["torque"], dtype=np.float64)[1:].copy()
    return rows


# --- one episode's ceiling -----------------------------------------------------------------------------
@dataclass
class EpisodeCeiling:
    """One episode's ceiling row, the evaluated policies' headlines and their replays' on it, and the best
    torque sequence."""

    row: dict[str, Any]
    policies: list[dict[str, Any]]
    torques: np.ndarray
    seconds: float


def episode_ceiling(episode: Episode, warm_starts: Sequence[dict], starts: int = STARTS,
                    budget: int = BUDGET, nthread: int = 1) -> EpisodeCeiling:  # fmt: skip
    """The ceiling of ``episode``: every warm start (rows of :func:`policy_runs` on it) replayed, the best
    ``starts`` of them optimized (:func:`rcforce_gym.ceiling.search.refine`), and the lowest headline of all
    kept, scored by the benchmark's metrics on its own replay."""
    began = time.perf_counter()
    replay = EpisodeReplay(episode, nthread=nthread)
    sequences = np.array([full_length(w["torques"], replay.steps) for w in warm_starts])
    replays = replay.run(sequences)
    policies = []
    for k, w in enumerate(warm_starts):
        replayed = replay.metrics(replays, k)[HEADLINE]
        policies.append({"policy": w["policy"], "scenario": episode.scenario.name, "group": episode.scenario.group,
                         "seed": episode.seed, HEADLINE: w[HEADLINE], "replayed_" + HEADLINE: replayed,
                         **{k: w[k] for k in POLICY_METRICS}})  # fmt: skip
    replayed = np.array([_score(p["replayed_" + HEADLINE]) for p in policies])
    order = [int(k) for k in np.argsort(replayed, kind="stable")]
    candidates = [(replayed[k], sequences[k], warm_starts[k]["policy"], k) for k in order]
    results: list[tuple[str, OptimizerResult]] = []
    for k in order[: max(0, int(starts))]:
        result = refine(replay, sequences[k], budget=budget)
        results.append((warm_starts[k]["policy"], result))
        candidates.append((result.headline, result.torques, warm_starts[k]["policy"], k))
    # the lowest, scored again by the benchmark's own metrics on its replay (the optimizer's scores agree with
    # them to rounding); where rounding would lift it above the best policy, that policy's own sequence is kept
    best = min(candidates, key=lambda c: c[0])
    final = replay.run(best[1][None])
    metrics = replay.metrics(final, 0)
    if _score(metrics[HEADLINE]) > replayed[order[0]]:
        best = candidates[0]
        final = replay.run(best[1][None])
        metrics = replay.metrics(final, 0)
    top = min(policies, key=lambda p: _score(p[HEADLINE]))
    row = {
        "policy": CEILING,
        # no interface, no reward, no command of its own to clip: an open-loop sequence in the raw-torque replay
        "env_id": None,
        "scenario": episode.scenario.name,
        "group": episode.scenario.group,
        "seed": episode.seed,
        "stiffness_estimate": None,
        "episode_return": None,
        **metrics,
        "clipped_fraction": None,
        "warm_start": best[2],
        "warm_start_headline_N": float(replayed[best[3]]),
        "best_policy": top["policy"],
        "best_policy_headline_N": top[HEADLINE],
        "improved": float(_score(metrics[HEADLINE]) < _score(top[HEADLINE])),
        "iterations": int(sum(r.iterations for _, r in results)),
        "rollouts": int(sum(r.rollouts for _, r in results)) + len(warm_starts),
    }
    return EpisodeCeiling(row, policies, best[1], time.perf_counter() - began)


def _score(value: float | None) -> float:
    return math.inf if value is None else float(value)


# --- every covered episode ------------------------------------------------------------------------------
#: the jobs a forked worker runs (set before the fork: the children inherit them, nothing is pickled in)
_JOBS: list = []


def _episode_job(index: int) -> tuple[int, EpisodeCeiling]:
    episode, warm, starts, budget = _JOBS[index]
    # one BLAS thread: the normal equations are small, and the same arithmetic at any worker count
    with threadpool_limits(limits=1):
        return index, episode_ceiling(episode, warm, starts=starts, budget=budget, nthread=1)


def run_ceiling(episodes: Sequence[Episode], rows: Sequence[dict], starts: int = STARTS,
                budget: int = BUDGET, workers: int = 2, progress: bool = True) -> list[EpisodeCeiling]:  # fmt: skip
    """Every episode's ceiling from the policies' ``rows`` (:func:`policy_runs`), in the order of ``episodes``;
    ``workers`` forked processes take whole episodes (the results are the same at any count)."""
    global _JOBS
    by_episode: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        by_episode.setdefault((r["scenario"], int(r["seed"])), []).append(r)
    missing = [e.key for e in episodes if e.key not in by_episode]
    if missing:
        raise ValueError(f"no policy ran episodes {missing}")
    _JOBS = [(e, by_episode[e.key], starts, budget) for e in episodes]
    # the longest episodes first, so that the workers finish together
    order = sorted(range(len(_JOBS)), key=lambda i: -len(_JOBS[i][1][0]["torques"]))
    out: list[EpisodeCeiling | None] = [None] * len(_JOBS)
    bar = tqdm(total=len(_JOBS), desc="ceiling", unit="ep", disable=not progress)
    try:
        if workers <= 1:
            results = map(_episode_job, order)
            for index, result in results:
                out[index] = result
                bar.update()
        else:
            with multiprocessing.get_context("fork").Pool(min(int(workers), len(_JOBS))) as pool:
                for index, result in pool.imap_unordered(_episode_job, order):
                    out[index] = result
                    bar.update()
    finally:
        bar.close()
        _JOBS = []
    return out  # type: ignore[return-value]
