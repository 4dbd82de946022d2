"""One episode's ceiling and every covered one's: the evaluated policies' realized torques replayed, the told law's
search and closed-loop refinement (:mod:`.told`), the open-loop refinement of the best start (:mod:`.search`), and
the lowest headline of all, scored by the benchmark's metrics on its own replay."""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from rcforce_gym.ceiling import search
from rcforce_gym.ceiling import told as told_law
from rcforce_gym.ceiling.cache import CEILING, POLICY_METRICS, TOLD, TOLD_PREFIX
from rcforce_gym.ceiling.episodes import Episode
from rcforce_gym.ceiling.replay import EpisodeReplay, full_length
from rcforce_gym.ceiling.search import BUDGET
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
@dataclass(frozen=True)
class Budgets:
    """What one episode's ceiling may spend: closed-loop runs of the told law's search (``told``) and of its
    closed-loop refinement (``closed``), both mostly of the episode's first :data:`~.told.PREFIX_AFTER_CONTACT`
    s after contact, and whole-episode open-loop replays of the local refinement (``replays``)."""

    told: int = told_law.BUDGET
    closed: int = told_law.REFINE_BUDGET
    replays: int = BUDGET

    def check(self) -> Budgets:
        least = told_law.RESTARTS * (told_law.POPULATION + told_law.FINALISTS) + 1
        for name, low in (("told", least), ("closed", 0), ("replays", 0)):
            if not low <= int(getattr(self, name)) <= 1_000_000:
                raise ValueError(f"budgets.{name} must be in [{low}, 1000000], got {getattr(self, name)!r}")
        return self


@dataclass
class EpisodeCeiling:
    """One episode's ceiling row, the evaluated policies' headlines and their replays' on it, the told law's
    closed-loop row (policy :data:`~.cache.TOLD`) and parameters, and the best torque sequence (the realized motor
    torques, T × 2 N m)."""

    row: dict[str, Any]
    policies: list[dict[str, Any]]
    torques: np.ndarray
    seconds: float
    told: dict[str, Any] = field(default_factory=dict)
    told_parameters: dict[str, float] = field(default_factory=dict)


def episode_ceiling(episode: Episode, warm_starts: Sequence[dict], budgets: Budgets = Budgets(),
                    nthread: int = 1) -> EpisodeCeiling:  # fmt: skip
    """The ceiling of ``episode``: every warm start (rows of :func:`policy_runs` on it) replayed; the told law
    searched (:func:`~.told.search_told`) and refined closed loop (:func:`~.told.refine_told`); the best of all
    these starts refined open loop (:func:`~.search.refine`); the lowest headline of all kept, scored by the
    benchmark's metrics on its own replay."""
    began = time.perf_counter()
    replay = EpisodeReplay(episode, nthread=nthread)
    sequences = np.array([full_length(w["torques"], replay.steps) for w in warm_starts])
    replays = replay.run(sequences)
    policies = [_policy_entry(episode, w, replay.metrics(replays, k)[HEADLINE]) for k, w in enumerate(warm_starts)]
    replayed = np.array([_score(p["replayed_" + HEADLINE]) for p in policies])
    top = int(np.argmin(replayed))
    told = told_law.search_told(replay, budgets.told)
    closed = told_law.refine_told(replay, told, budgets.closed) if budgets.closed else told
    starts = [(replayed[top], warm_starts[top]["policy"], sequences[top]), (told.headline, TOLD, told.torques),
              (closed.headline, TOLD + "_refined", closed.torques)]  # fmt: skip
    start = min(starts, key=lambda c: c[0])
    refined = search.refine(replay, start[2], budgets.replays) if budgets.replays else None
    candidates = [*starts, *([(refined.headline, start[1], refined.torques)] if refined else [])]
    best = min(candidates, key=lambda c: c[0])
    final = replay.run(best[2][None])
    metrics = replay.metrics(final, 0)
    if _score(metrics[HEADLINE]) > replayed[top]:  # never above the best policy (its replay is exact)
        best = starts[0]
        final = replay.run(best[2][None])
        metrics = replay.metrics(final, 0)
    torques = replay.realized(final, 0)
    stages = {name: h for name, h, _ in refined.stages} if refined else {}
    best_policy = min(policies, key=lambda p: _score(p[HEADLINE]))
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
        "warm_start": start[1],
        "warm_start_headline_N": float(start[0]),
        "best_policy": best_policy["policy"],
        "best_policy_headline_N": best_policy[HEADLINE],
        "told_headline_N": told.headline,
        "told_refined_headline_N": closed.headline,
        **{f"{name}_headline_N": stages.get(name) for name, _ in search.STAGES},
        "improved": float(_score(metrics[HEADLINE]) < _score(best_policy[HEADLINE])),
        "iterations": len(refined.stages) if refined else 0,
        "rollouts": len(warm_starts) + (refined.rollouts if refined else 0) + 1,
        "told_runs": told.runs + (closed.runs if closed is not told else 0),
    }
    told_row = _told_row(episode, told)
    return EpisodeCeiling(row, policies, torques, time.perf_counter() - began, told_row,
                          dict(zip(told_law.NAMES, (float(v) for v in told.params))))  # fmt: skip


def _policy_entry(episode: Episode, warm: dict, replayed: float | None) -> dict[str, Any]:
    """policies.csv's row of one evaluated policy on ``episode``: its headline and its replay's."""
    return {"policy": warm["policy"], "scenario": episode.scenario.name, "group": episode.scenario.group,
            "seed": episode.seed, HEADLINE: warm[HEADLINE], "replayed_" + HEADLINE: replayed,
            **{k: warm[k] for k in POLICY_METRICS}}  # fmt: skip


def _told_row(episode: Episode, told: told_law.ToldResult) -> dict[str, Any]:
    """The told law's closed-loop run as an evaluation row (policy :data:`~.cache.TOLD`, kind "reference"): told
    the episode, causal, its parameters the episode's CMA-ES best."""
    return {"policy": TOLD, "env_id": None, "scenario": episode.scenario.name, "group": episode.scenario.group,
            "seed": episode.seed, "stiffness_estimate": None, "episode_return": None, **told.metrics,
            **{TOLD_PREFIX + n: float(v) for n, v in zip(told_law.NAMES, told.params)}}  # fmt: skip


def _score(value: float | None) -> float:
    return math.inf if value is None else float(value)


# --- every covered episode ------------------------------------------------------------------------------
#: the jobs a forked worker runs (set before the fork: the children inherit them, nothing is pickled in)
_JOBS: list = []


def _episode_job(index: int) -> tuple[int, EpisodeCeiling]:
    episode, warm, budgets = _JOBS[index]
    # one BLAS thread: the normal equations are small, and the same arithmetic at any worker count
    with threadpool_limits(limits=1):
        return index, episode_ceiling(episode, warm, budgets, nthread=1)


def run_ceiling(episodes: Sequence[Episode], rows: Sequence[dict], budgets: Budgets = Budgets(), workers: int = 2,
                progress: bool = True) -> list[EpisodeCeiling]:  # fmt: skip
    """Every episode's ceiling from the policies' ``rows`` (:func:`policy_runs`), in the order of ``episodes``;
    ``workers`` forked processes take whole episodes (the results are the same at any count)."""
    global _JOBS
    by_episode: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        by_episode.setdefault((r["scenario"], int(r["seed"])), []).append(r)
    missing = [e.key for e in episodes if e.key not in by_episode]
    if missing:
        raise ValueError(f"no policy ran episodes {missing}")
    _JOBS = [(e, by_episode[e.key], budgets.check()) for e in episodes]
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
