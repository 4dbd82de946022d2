"""The benchmark's ceiling: per held-out episode, the best open-loop joint-torque sequence found with full
knowledge of the episode, which bounds every evaluated policy on it.

A policy's episode is, physically, its realized motor torque sequence: one joint-torque pair per control step
(the actuator stage's output, after its torque and rate clamps), in an episode fixed by the scenario and the
seed (the wall, the arm's draw, the actuator, the sensor's noise, delay, filter and drift).  This module
replays such sequences open loop in the same episode (:class:`EpisodeReplay`: the env's own core in raw torque
mode, one control step per step, the torques handed to the core in float64) and scores them with the
benchmark's own metrics (:func:`rcforce_gym.measurement.metrics.episode_metrics`); the reference still switches
at the contact the sensor detects, as the env's does.  Replaying a policy's torques reproduces its headline
(``rms_error_after_contact_N``) exactly: tests hold it to that.

The ceiling of an episode is the lowest headline among (a) every evaluated policy's replayed sequence and (b)
every candidate the trajectory optimizer scores from the best of them (:func:`refine`): Levenberg-Marquardt
(:func:`optimize`) on a piecewise-linear correction of the warm start's torques, first with knots dense around
the contact (the approach and the impact, where the headline's error is), then with knots through the hold, its
Jacobian by central differences of copies of the episode stepped as one batch.  So it is at most every policy's
headline on that episode by construction, and it is achieved by a real, physically feasible torque sequence
(the env's actuator stage limits every candidate; one past the rated speed ends as any policy's does and is
scored so).  It is an upper bound on the best achievable headline, not the optimum itself: the headroom it
shows is a lower bound.

``python -m rcforce_gym.ceiling`` runs the evaluated policies (the default evaluation's
:func:`rcforce_gym.policies.specs.default_policy_specs`) on the covered test-split episodes, optimizes each
episode and writes ``agents/ceiling/``: ``ceiling.csv`` (one row per episode, the evaluation's row keys,
policy ``ceiling``), ``policies.csv`` (every evaluated policy's headline on every covered episode) and
``ceiling.json`` (provenance).  :func:`ceiling_rows` and :func:`headroom` are what the evaluation reads.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import json
import math
import multiprocessing
import os
import platform
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from unittest import mock

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm import tqdm

import rcforce_gym.agents
from rcforce_gym.config import make_config
from rcforce_gym.core import ContactForceCore, split_records
from rcforce_gym.kernel_records import RECORD_COLUMNS
from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES, episode_metrics, make_record
from rcforce_gym.protocol.scenarios import GROUPS, Scenario, benchmark_scenarios
from rcforce_gym.provenance import git_commit, package_versions
from rcforce_gym.running import runner

#: the cache's file of each covered episode's best torque sequence (one array per "scenario/seed", N m)
TORQUES_FILE = "torques.npz"
#: the policy name of the ceiling's rows
CEILING = "ceiling"
#: where the cache lives: agents/ceiling (data files beside the shipped agents)
CACHE = Path(rcforce_gym.agents.__file__).parent / "ceiling"
#: episodes of each randomized split the default run covers (their first seeds): what fits the 15 min budget
RANDOMIZED_EPISODES = 10
#: the interface a replay drives: raw joint torques, one control step per step (the scenario's arguments are
#: kept whole: task, wall, actuator, sensor pipeline, control rate)
REPLAY_INTERFACE = {"action_mode": "torque", "torque_base": "none", "frame_skip": 1}
#: the optimizer's knots on the approach and the impact (s, relative to the warm start's contact time): dense
#: around the contact, where the headline's error is (the force rises to the target there)
IMPACT_OFFSETS = (-0.2, -0.15, -0.11, -0.08, -0.06, -0.045, -0.035, -0.025, -0.018, -0.012, -0.006, 0.0, 0.006,
                  0.012, 0.02, 0.03, 0.042, 0.056, 0.072, 0.09, 0.11, 0.14, 0.2, 0.3)  # fmt: skip
#: the hold's knots: this many, evenly from HOLD_START after the contact to the episode's end (45 ms apart in a
#: 2 s episode), the correction ramping in over HOLD_RAMP before the first
HOLD_KNOTS = 40
HOLD_START = 0.14
HOLD_RAMP = 0.03
#: the share of a warm start's budget the approach and impact take (the rest: the hold)
IMPACT_SHARE = 0.6
#: finite-difference step of a knot's torque (N m): far above the simulation's rounding (1e-12 N m), small
#: against the rate limit's 1 N m per millisecond
FD_STEP = 0.05
#: Marquardt damping factors tried in each iteration's trial batch (relative to diag(JᵀJ))
DAMPINGS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: multiples of each damped step tried beside it
STRETCHES = (0.5, 1.0, 2.0)
#: the optimizer's default budget: replays of the episode per warm start, and warm starts per episode
BUDGET = 1000
STARTS = 1
#: Broyden updates of the Jacobian between two finite-difference ones
BROYDEN_STEPS = 3
#: the metric columns of a row, with the evaluation's row keys before them
ROW_KEYS = ("policy", "env_id", "scenario", "group", "seed", "stiffness_estimate", "episode_return",
            *METRIC_NAMES)  # fmt: skip
#: the optimizer's figures a ceiling row carries beside them
CEILING_KEYS = ("warm_start", "warm_start_headline_N", "best_policy", "best_policy_headline_N", "improved",
                "iterations", "rollouts")  # fmt: skip
#: the evaluated policies' metrics policies.csv keeps beside their headline (and its replay's)
POLICY_METRICS = ("terminated", "impact_rms_force_error_N", "hold_rms_force_error_N", "impact_share_pct",
                  "lost_share_pct", "contact_time_s")  # fmt: skip
_F = RECORD_COLUMNS


@dataclass(frozen=True)
class Episode:
    """One held-out episode: a scenario and one of its seeds."""

    scenario: Scenario
    seed: int

    @property
    def key(self) -> tuple[str, int]:
        return (self.scenario.name, int(self.seed))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The replay's env arguments: the scenario's whole, with raw torques at every control step."""
        return {**self.scenario.env_kwargs, **REPLAY_INTERFACE}


def covered_scenarios(episodes: int = RANDOMIZED_EPISODES) -> list[Scenario]:
    """The test split's rated scenarios of the headline benchmark, each randomized split with its first
    ``episodes`` seeds."""
    if not 1 <= int(episodes) <= 25_000:
        raise ValueError(f"episodes must be in [1, 25000], got {episodes!r}")
    return [s for s in benchmark_scenarios("headline", int(episodes)) if s.split == "test"]


def episodes_of(scenarios: Iterable[Scenario]) -> list[Episode]:
    return [Episode(s, int(seed)) for s in scenarios for seed in s.seeds]


# --- replay ---------------------------------------------------------------------------------------
@dataclass
class Rollouts:
    """K replays of one episode: their flat records (K, T + 1, RECORD_WIDTH; row 0 the reset's), how many
    rows each ran (K,), whether each terminated (K,) and its return (K,)."""

    data: np.ndarray
    length: np.ndarray
    terminated: np.ndarray
    returns: np.ndarray


class EpisodeReplay:
    """Copies of one episode on the env's batched core, each driven open loop by its own torque sequence.

    Args:
        episode: the scenario and seed.
        nthread: threads of MuJoCo's batch executor.
        max_batch: most copies stepped in one core (more are run in several batches).
    """

    def __init__(self, episode: Episode, nthread: int = 1, max_batch: int = 200):
        self.episode = episode
        self.config = make_config(**episode.env_kwargs)
        self.nthread = int(nthread)
        self.max_batch = int(max_batch)
        self._cores: dict[int, ContactForceCore] = {}
        core = self._core(1)
        #: control steps of the episode, the control period (s)
        self.steps = int(core.ep["episode_steps"][0])
        self.period = float(core.period)
        self.normal = core.ep["normal"][0].copy()
        self.force_target = float(core.params["force_target"][0])
        self.joint_limit = core.ep["joint_limit"][0].copy()
        #: the motor torques the drives hold the arm with at the reset (N m)
        self.rest_torque = core.ep["motor"][0].copy()

    def _core(self, k: int) -> ContactForceCore:
        if k not in self._cores:
            if len(self._cores) > 4:  # a few batch sizes recur; drop the rest
                self._cores.pop(next(iter(self._cores)))
            self._cores[k] = ContactForceCore(self.config, k, nthread=self.nthread)
        core = self._cores[k]
        core.reset(seeds=[self.episode.seed] * k)
        return core

    def run(self, torques: np.ndarray) -> Rollouts:
        """Replay ``torques`` (K, T', 2) N m, one joint-torque pair per control step (a sequence shorter than the
        episode holds its last pair); an episode that ends earlier ignores the rest."""
        torques = np.asarray(torques, dtype=np.float64)
        if torques.ndim != 3 or torques.shape[2] != 2 or torques.shape[1] < 1:
            raise ValueError(f"torques must have shape (K, T, 2) with T >= 1, got {torques.shape}")
        if not np.isfinite(torques).all():
            raise ValueError("torques must be finite")
        parts = [self._run(torques[i : i + self.max_batch]) for i in range(0, len(torques), self.max_batch)]
        if len(parts) == 1:
            return parts[0]
        return Rollouts(*(np.concatenate([getattr(p, f) for p in parts]) for f in Rollouts.__dataclass_fields__))

    def _run(self, torques: np.ndarray) -> Rollouts:
        k, steps = len(torques), self.steps
        core = self._core(k)
        # (T, K, 2): one contiguous row of torques per control step
        per_step = np.ascontiguousarray(torques[:, : min(torques.shape[1], steps)].transpose(1, 0, 2))
        data = np.zeros((k, steps + 1, core.records.shape[1]))
        data[:, 0] = core.records
        rows = np.arange(k)
        length = np.ones(k, dtype=np.int64)
        done = np.zeros(k, dtype=bool)
        terminated = np.zeros(k, dtype=bool)
        returns = np.zeros(k)
        action = np.zeros((k, 2))
        for t in range(steps):
            skip = core.needs_reset.copy()  # an ended copy stays as it ended
            result = core.step(action, skip=skip if skip.any() else None, torques=per_step[min(t, len(per_step) - 1)])
            # as the rollout's recorder at one control step per step: an ended copy keeps its last record
            data[rows, np.minimum(length, steps)] = core.records
            length += ~done
            returns += np.where(done, 0.0, result.reward)
            terminated |= result.terminated & ~done
            done |= result.terminated | result.truncated
            if done.all():
                break
        return Rollouts(data, length, terminated, returns)

    def record(self, rollouts: Rollouts, k: int) -> dict[str, np.ndarray]:
        """Replay ``k``'s episode record, as the batched rollout makes it (:func:`make_record`)."""
        r = split_records(rollouts.data[k, : int(rollouts.length[k])])
        limit = self.joint_limit
        return make_record(r["time"], r["force_true"], r["force_desired"], r["position"], r["position_desired"],
                           r["torque"], r["contact"], r["clipped"], bool(rollouts.terminated[k]), self.normal,
                           self.force_target, joint_velocity=r["joint_velocity"],
                           torque_limit=limit if np.isfinite(limit).all() else None,
                           duration=self.steps * self.period)  # fmt: skip

    def metrics(self, rollouts: Rollouts, k: int) -> dict[str, float | None]:
        """Replay ``k``'s metrics: the benchmark's own (:func:`episode_metrics`)."""
        return episode_metrics(self.record(rollouts, k))

    def scores(self, rollouts: Rollouts, aligned: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Every replay's headline (K,) N, as :func:`episode_metrics` scores it (to rounding), and its residual
        vector (K, T): the force error fd − f of each control step after the contact sample, the target force
        for each step a terminated replay did not run, 0 before contact, so that the headline is
        sqrt(Σ r² / (the steps counted)).  An episode that never senses contact scores its target."""
        d, length = rollouts.data, rollouts.length
        k, rows = d.shape[0], d.shape[1]
        index = np.arange(rows)
        ran = index[None, :] < length[:, None]
        f = d[..., _F["force_true"]] @ self.normal
        fd = d[..., _F["force_desired"]] @ self.normal
        contact = (d[..., _F["contact"].start] > 0.5) & ran
        touched = contact.any(axis=1)
        c = np.where(touched, contact.argmax(axis=1), rows)
        later = (index[None, :] > c[:, None]) & ran
        residual = np.where(later, fd - f, 0.0)
        t_last = d[np.arange(k), length - 1, 0]
        missing = np.where(rollouts.terminated & touched,
                           np.maximum(0, np.round((self.steps * self.period - t_last) / self.period)), 0)  # fmt: skip
        lost = (index[None, :] >= length[:, None]) & (index[None, :] < length[:, None] + missing[:, None])
        residual = np.where(lost, self.force_target, residual)
        count = later.sum(axis=1) + missing
        headline = np.sqrt(np.sum(residual**2, axis=1) / np.maximum(count, 1))
        untouched = ~touched | (count == 0)
        headline = np.where(untouched, self.force_target, headline)
        residual[untouched] = self.force_target
        if aligned:  # entry j: the (j + 1)-th step after the contact sample (zeros past the end)
            shifted = np.zeros_like(residual)
            for i in np.flatnonzero(~untouched):
                shifted[i, : rows - 1 - c[i]] = residual[i, c[i] + 1 :]
            shifted[untouched] = self.force_target
            return headline, shifted[:, :-1]
        return headline, residual[:, 1:]


# --- the optimizer --------------------------------------------------------------------------------
def knot_basis(steps: int, period: float, knots: Sequence[float], start: float = 0.0) -> np.ndarray:
    """(T, M) piecewise-linear hat functions of control step t (0 … T − 1) on ``knots`` (s, rounded to control
    steps within the episode, from the step after ``start`` on): each 1 at its knot, 0 at its neighbours'; the
    first ramps in from ``start`` (s: every one is 0 up to it), after the last the last one stays 1."""
    times = np.arange(steps) * period
    first = round(start / period) + 1
    knots = sorted({min(max(round(k / period), first), steps - 1) for k in knots})
    if not knots or first > steps - 1:
        raise ValueError(f"knots {knots} must lie within the episode's control steps after start = {start} s")
    knots = np.asarray(knots, dtype=float) * period
    basis = np.zeros((steps, len(knots)))
    left = np.concatenate(([(first - 1) * period], knots[:-1]))
    for j, kt in enumerate(knots):
        basis[:, j] = np.clip((times - left[j]) / (kt - left[j]), 0.0, 1.0) * (times <= kt)
        if j + 1 < len(knots):
            basis[:, j] += np.clip((knots[j + 1] - times) / (knots[j + 1] - kt), 0.0, 1.0) * (times > kt)
        else:
            basis[:, j] += times > kt
    return basis


@dataclass
class OptimizerResult:
    """The best sequence an optimization found, its headline, and what it cost."""

    torques: np.ndarray
    headline: float
    start_headline: float
    iterations: int
    rollouts: int
    history: list[float] = field(default_factory=list)


def contact_time_of(replay: EpisodeReplay, torques: np.ndarray) -> float | None:
    """When ``torques``' replay first senses contact (s), or None."""
    run = replay.run(_full_length(np.asarray(torques, dtype=np.float64), replay.steps)[None])
    contact = run.data[0, : run.length[0], _F["contact"].start] > 0.5
    return float(np.argmax(contact)) * replay.period if contact.any() else None


def refine(replay: EpisodeReplay, warm: np.ndarray, budget: int = BUDGET) -> OptimizerResult:
    """The optimizer's schedule on one warm start, at most ``budget`` replays: :func:`optimize` on the approach
    and the impact (knots at the warm start's contact time + :data:`IMPACT_OFFSETS`; its last knot also moves
    the hold's level), then on the hold (:data:`HOLD_KNOTS` evenly from :data:`HOLD_START` after the contact on,
    the approach left as it is: torques after the impact cannot change it)."""
    warm = _full_length(np.asarray(warm, dtype=np.float64), replay.steps)
    end = (replay.steps - 1) * replay.period
    tc = contact_time_of(replay, warm)
    if tc is None:  # no contact: the approach is everything
        tc = 0.5 * end
    first = optimize(replay, warm, int(IMPACT_SHARE * budget), [tc + o for o in IMPACT_OFFSETS])
    tc = contact_time_of(replay, first.torques) or tc
    hold = np.linspace(tc + HOLD_START, end, HOLD_KNOTS)
    if tc + HOLD_START >= end - replay.period:
        return first
    second = optimize(replay, first.torques, budget - first.rollouts, hold, start=tc + HOLD_START - HOLD_RAMP)
    return OptimizerResult(second.torques, min(first.headline, second.headline), first.start_headline,
                           first.iterations + second.iterations, first.rollouts + second.rollouts + 2,
                           first.history + second.history[1:])  # fmt: skip


def optimize(replay: EpisodeReplay, warm: np.ndarray, budget: int, knots: Sequence[float], start: float = 0.0,
             fd_step: float = FD_STEP, dampings: Sequence[float] = DAMPINGS, stretches: Sequence[float] = STRETCHES,
             broyden: int = BROYDEN_STEPS) -> OptimizerResult:  # fmt: skip
    """Levenberg-Marquardt on a piecewise-linear correction δτ(t) = Φ(t) p of the warm start ``warm`` (T, 2) N m,
    Φ the hat functions on ``knots`` (s) from ``start`` (s) on (:func:`knot_basis`), one value per knot and joint;
    at most ``budget`` replays of the episode.

    The Jacobian of the residual vector (:meth:`EpisodeReplay.scores`, aligned at each replay's contact sample) is
    taken by central differences, its 2D + 1 copies stepped as one batch (a torque at its rate limit clamps one
    side; the other keeps its slope).  Each iteration then steps one batch of trials: the damped Gauss-Newton step
    for each damping factor (relative to diag(JᵀJ), times an adaptive scale) and each stretch of it.  The best
    trial is kept where it lowers the exact headline (a termination scored as the benchmark does): the Jacobian
    then takes a Broyden update from it, and is taken afresh after ``broyden`` such updates; where no trial is
    better, the damping grows (and an updated Jacobian is taken afresh).  Deterministic: no random draw."""
    steps = replay.steps
    warm = _full_length(np.asarray(warm, dtype=np.float64), steps)
    base = replay.run(warm[None])
    head0, r = replay.scores(base, aligned=True)
    basis = knot_basis(steps, replay.period, knots, start)
    dim = 2 * basis.shape[1]
    eye = fd_step * np.eye(dim)
    dampings, stretches = tuple(dampings), tuple(stretches)
    p, h_p, r0 = np.zeros(dim), float(head0[0]), r[0]
    best_p, best_h = p, h_p
    history, rollouts, scale, jac, updates, fresh, iterations = [h_p], 1, 1.0, None, 0, False, 0
    while scale < 1e8:
        if jac is None or updates >= broyden:
            if rollouts + 2 * dim + 1 + len(dampings) * len(stretches) > budget:
                break
            probes = np.vstack([p, p + eye, p - eye])
            heads, res = replay.scores(replay.run(_torques(warm, basis, probes)), aligned=True)
            rollouts += len(probes)
            jac = (res[1 : dim + 1] - res[dim + 1 :]).T / (2.0 * fd_step)  # (T, D)
            r0, updates, fresh = res[0], 0, True
            k = int(np.argmin(heads))
            if heads[k] < best_h:  # a probe that happens to be better is kept too
                best_p, best_h = probes[k].copy(), float(heads[k])
        if rollouts + len(dampings) * len(stretches) > budget:
            break
        g, h = jac.T @ r0, jac.T @ jac
        diag = np.maximum(np.diag(h), 1e-9 * max(float(np.max(np.diag(h))), 1e-300))
        trials = []
        for mu in dampings:
            step = np.linalg.lstsq(h + scale * mu * np.diag(diag), -g, rcond=None)[0]
            trials.extend(p + a * step for a in stretches)
        trials = np.array(trials)
        heads, res = replay.scores(replay.run(_torques(warm, basis, trials)), aligned=True)
        rollouts += len(trials)
        iterations += 1
        k = int(np.argmin(heads))
        if heads[k] < h_p:
            delta = trials[k] - p
            jac = jac + np.outer(res[k] - r0 - jac @ delta, delta) / (delta @ delta)  # Broyden's update
            p, h_p, r0 = trials[k], float(heads[k]), res[k]
            updates, fresh = updates + 1, False
            won = k // len(stretches)  # the lightest damping won: let the next step go further
            scale *= 0.3 if won == 0 else (3.0 if won == len(dampings) - 1 else 1.0)
            if h_p < best_h:
                best_p, best_h = p, h_p
        else:
            scale *= 10.0
            if not fresh:  # an updated Jacobian failed: take it afresh before damping more
                jac, scale = None, scale / 10.0
        history.append(best_h)
    return OptimizerResult(_torques(warm, basis, best_p[None])[0], best_h, float(head0[0]), iterations, rollouts,
                           history)  # fmt: skip


def _torques(warm: np.ndarray, basis: np.ndarray, params: np.ndarray) -> np.ndarray:
    """(K, T, 2): the warm start plus each parameter vector's correction (knot values, joint-major per knot)."""
    p = params.reshape(len(params), basis.shape[1], 2)
    return warm[None] + np.einsum("tm,kmj->ktj", basis, p)


def _full_length(torques: np.ndarray, steps: int) -> np.ndarray:
    """A sequence of ``steps`` pairs: cut, or held at its last pair (an episode that ended early)."""
    if len(torques) >= steps:
        return torques[:steps].copy()
    return np.concatenate([torques, np.repeat(torques[-1:], steps - len(torques), axis=0)])


# --- the evaluated policies' episodes ----------------------------------------------------------------
def evaluated_specs() -> list:
    """The default evaluation's policies (:func:`rcforce_gym.policies.specs.default_policy_specs`)."""
    from rcforce_gym.policies.specs import default_policy_specs

    return default_policy_specs()


def policy_runs(specs, scenarios: Sequence[Scenario], workers: int = 1, progress: bool = True) -> list[dict]:
    """Every policy's rows on ``scenarios`` (:func:`rcforce_gym.running.runner.run_benchmark`'s), each with its
    realized motor torque sequence under ``"torques"`` ((T, 2) N m, one pair per control step: the record's
    torque column after the reset's entry) in place of its record."""
    # the runner keeps the records of the plotted groups only; every group's is wanted here
    with mock.patch.object(runner, "PLOTTED_GROUPS", GROUPS):
        rows = runner.run_benchmark(specs, list(scenarios), progress=progress, workers=workers)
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
    ``starts`` of them optimized (:func:`optimize`), and the lowest headline of all kept, scored by the
    benchmark's metrics on its own replay."""
    began = time.perf_counter()
    replay = EpisodeReplay(episode, nthread=nthread)
    sequences = np.array([_full_length(w["torques"], replay.steps) for w in warm_starts])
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


# --- what the evaluation reads ------------------------------------------------------------------------
def _cell(value: Any) -> Any:
    return "" if value is None else value


def _parse(key: str, value: str) -> Any:
    if key in ("policy", "env_id", "scenario", "group", "warm_start", "best_policy"):
        return value
    if value == "":
        return None
    if key in ("seed", "iterations", "rollouts"):
        return int(value)
    return float(value)


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """A cache table's rows, typed (an empty cell is None)."""
    with open(path, newline="") as fh:
        return [{k: _parse(k, v) for k, v in row.items()} for row in csv.DictReader(fh)]


def ceiling_rows(scenarios: Iterable[Scenario], path: str | Path | None = None) -> list[dict[str, Any]]:
    """The cached ceiling rows (``agents/ceiling/ceiling.csv``, or ``path``) of the episodes of ``scenarios`` that
    the cache covers, matched by scenario name and seed, in the scenarios' order; [] without a cache.  Each row
    has the evaluation's keys (policy ``ceiling``) and the optimizer's figures."""
    path = Path(path) if path is not None else CACHE / "ceiling.csv"
    if not path.exists():
        return []
    cached = {(r["scenario"], r["seed"]): r for r in read_csv(path)}
    # a scenario whose arguments changed since the cache was written is not the episode it covers
    meta = path.parent / "ceiling.json"
    written = json.loads(meta.read_text()).get("scenario_kwargs", {}) if meta.exists() else {}
    same = {s.name: written.get(s.name) == _kwargs_text(s.env_kwargs) for s in scenarios}
    return [cached[(s.name, int(seed))] for s in scenarios for seed in s.seeds
            if (s.name, int(seed)) in cached and same[s.name]]  # fmt: skip


def _kwargs_text(env_kwargs: dict[str, Any]) -> str:
    """A scenario's arguments as the cache records them (sorted JSON)."""
    return json.dumps(env_kwargs, sort_keys=True, default=str)


def headroom(rows: Iterable[dict[str, Any]], metric: str = HEADLINE) -> list[dict[str, Any]]:
    """Per scenario group, over the episodes the ceiling covers (its rows among ``rows``, policy ``ceiling``): how
    many (``episodes``), the ceiling's mean ``metric`` (``ceiling_mean_N``), the best policy's (``best_policy``,
    ``best_policy_mean_N``: the lowest mean among the policies that have the metric on every one of those
    episodes) and the per-episode best policy's mean (``per_episode_best_mean_N``), the headroom, best − ceiling,
    in N and in % of the best (``headroom_N``, ``headroom_pct``, ``per_episode_headroom_N``,
    ``per_episode_headroom_pct``), in how many episodes the ceiling is below every policy (``improved``), and the
    share of the per-episode headroom's squared error in the impact window (``impact_share_of_headroom_pct``:
    Σ (best's − ceiling's) impact squared error / Σ (best's − ceiling's) squared error, from the rows'
    ``impact_share_pct``; for the headline only)."""
    rows = list(rows)
    covered: dict[str, dict[tuple[str, int], dict[str, Any]]] = {}
    for r in rows:
        if r["policy"] == CEILING and r.get(metric) is not None:
            covered.setdefault(r["group"], {})[(r["scenario"], int(r["seed"]))] = r
    out = []
    for group, ceiling in covered.items():
        per_policy: dict[str, dict[tuple[str, int], dict[str, Any]]] = {}
        for r in rows:
            key = (r["scenario"], int(r["seed"]))
            if r["policy"] != CEILING and r["group"] == group and key in ceiling and r.get(metric) is not None:
                per_policy.setdefault(r["policy"], {})[key] = r
        complete = {p: v for p, v in per_policy.items() if len(v) == len(ceiling)}
        mean = float(np.mean([float(r[metric]) for r in ceiling.values()]))
        entry: dict[str, Any] = {"group": group, "episodes": len(ceiling), "ceiling_mean_N": mean}
        if not complete:
            out.append(entry)
            continue
        means = {p: float(np.mean([float(r[metric]) for r in v.values()])) for p, v in complete.items()}
        best = min(means, key=lambda p: (means[p], p))
        tops = {k: min((v[k] for v in complete.values()), key=lambda r: float(r[metric])) for k in ceiling}
        per_episode = float(np.mean([float(r[metric]) for r in tops.values()]))
        entry.update(best_policy=best, best_policy_mean_N=means[best], per_episode_best_mean_N=per_episode,
                     headroom_N=means[best] - mean, headroom_pct=_percent(means[best] - mean, means[best]),
                     per_episode_headroom_N=per_episode - mean,
                     per_episode_headroom_pct=_percent(per_episode - mean, per_episode),
                     improved=sum(float(ceiling[k][metric]) < float(tops[k][metric]) for k in ceiling),
                     improved_1pct=sum(float(ceiling[k][metric]) < 0.99 * float(tops[k][metric]) for k in ceiling))  # fmt: skip
        pairs = [(ceiling[k], tops[k]) for k in ceiling]
        if metric == HEADLINE and all(r.get("impact_share_pct") is not None for pair in pairs for r in pair):
            squared = [(float(t[metric]) ** 2, float(c[metric]) ** 2) for c, t in pairs]
            impact = [(float(t[metric]) ** 2 * t["impact_share_pct"], float(c[metric]) ** 2 * c["impact_share_pct"])
                      for c, t in pairs]  # fmt: skip
            total = sum(b - c for b, c in squared)
            entry["impact_share_of_headroom_pct"] = sum(b - c for b, c in impact) / total if total > 0 else None
        out.append(entry)
    order = {g: i for i, g in enumerate(GROUPS)}
    return sorted(out, key=lambda e: order.get(e["group"], len(order)))


def _percent(part: float, whole: float) -> float | None:
    return 100.0 * part / whole if whole > 0 else None


# --- the command ----------------------------------------------------------------------------------------
def write_cache(out: Path, results: Sequence[EpisodeCeiling], provenance: dict[str, Any]) -> None:
    """ceiling.csv, policies.csv and ceiling.json under ``out`` (no NaN: a missing value is an empty cell,
    or null)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [r.row for r in results]
    _write_csv(out / "ceiling.csv", [*ROW_KEYS, *CEILING_KEYS], rows)
    policy_keys = ("policy", "scenario", "group", "seed", HEADLINE, "replayed_" + HEADLINE, *POLICY_METRICS)
    _write_csv(out / "policies.csv", policy_keys, [p for r in results for p in r.policies])
    (out / "ceiling.json").write_text(json.dumps(provenance, indent=2, allow_nan=False) + "\n")
    # each episode's best sequence (control steps × 2, N m): anyone can replay it and find its headline
    np.savez_compressed(out / TORQUES_FILE, **{f"{r.row['scenario']}/{r.row['seed']}": r.torques for r in results})


def _write_csv(path: Path, keys: Sequence[str], rows: Iterable[dict[str, Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(keys), extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in rows:
            for k in keys:
                v = r.get(k)
                if isinstance(v, float) and not math.isfinite(v):
                    raise ValueError(f"{path.name}: {k} of {r.get('policy')} on {r.get('scenario')} is {v}")
            w.writerow({k: _cell(r.get(k)) for k in keys})


def summary_table(table: Sequence[dict[str, Any]]) -> str:
    """The per-split lines the command prints (:func:`headroom`'s entries)."""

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


def main(argv: Sequence[str] | None = None) -> int:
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
        "--budget",
        type=int,
        default=BUDGET,
        help="replays of the episode per optimized warm start (default %(default)s)",
    )
    parser.add_argument(
        "--starts",
        type=int,
        default=STARTS,
        help="warm starts optimized per episode, the best first (default %(default)s)",
    )
    parser.add_argument("--workers", type=int, default=2, help="processes (default %(default)s)")
    parser.add_argument("--scenarios", nargs="*", default=None, help="only these scenarios (default: all covered)")
    parser.add_argument("--out", type=Path, default=CACHE, help="the cache folder (default agents/ceiling)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    for name in ("budget", "starts", "workers"):
        if getattr(args, name) < (1 if name == "workers" else 0):
            parser.error(f"--{name} must be >= {1 if name == 'workers' else 0}")
    began = time.perf_counter()
    load_before = [round(x, 2) for x in os.getloadavg()]
    scenarios = covered_scenarios(args.episodes)
    if args.scenarios:
        unknown = sorted(set(args.scenarios) - {s.name for s in scenarios})
        if unknown:
            parser.error(f"unknown scenarios {unknown}; covered: {[s.name for s in scenarios]}")
        scenarios = [s for s in scenarios if s.name in args.scenarios]
    specs = evaluated_specs()
    rows = policy_runs(specs, scenarios, workers=args.workers, progress=not args.no_progress)
    policies_seconds = time.perf_counter() - began
    episodes = episodes_of(scenarios)
    results = run_ceiling(episodes, rows, starts=args.starts, budget=args.budget, workers=args.workers,
                          progress=not args.no_progress)  # fmt: skip
    table = headroom([*(r for res in results for r in res.policies), *(res.row for res in results)])
    deviation = max(abs(p["replayed_" + HEADLINE] - p[HEADLINE]) for res in results for p in res.policies
                    if p[HEADLINE] is not None and p["replayed_" + HEADLINE] is not None)  # fmt: skip
    wall = time.perf_counter() - began
    provenance = {
        "what": "the benchmark's ceiling: per covered test-split episode, the lowest headline among every evaluated "
        "policy's replayed torque sequence and the optimizer's candidates (rcforce_gym.ceiling.search)",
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
        "optimizer": {
            "method": "Levenberg-Marquardt on a piecewise-linear correction of the warm start's torques, central "
            "finite-difference Jacobians of the contact-aligned force-error residuals, batched copies of the episode",
            "budget_replays_per_start": args.budget,
            "broyden_steps": BROYDEN_STEPS,
            "starts": args.starts,
            "impact_knot_offsets_s": list(IMPACT_OFFSETS),
            "hold_knots": HOLD_KNOTS,
            "hold_start_s": HOLD_START,
            "hold_ramp_s": HOLD_RAMP,
            "impact_share": IMPACT_SHARE,
            "fd_step_Nm": FD_STEP,
            "dampings": list(DAMPINGS),
            "stretches": list(STRETCHES),
            "random_draws": "none: the optimizer is deterministic (one run, one result)",
        },
        "policies": [s.name for s in specs],
        "episodes": {s.name: [int(x) for x in s.seeds] for s in scenarios},
        # what each covered scenario was: ceiling_rows ignores a scenario whose arguments have changed since
        "scenario_kwargs": {s.name: _kwargs_text(s.env_kwargs) for s in scenarios},
        "randomized_episodes": args.episodes,
        "replay_max_deviation_N": deviation,
        "headroom": table,
        "seconds": {
            "policies": round(policies_seconds, 1),
            "ceiling": round(wall - policies_seconds, 1),
            "wall": round(wall, 1),
        },
        "episode_seconds": {f"{r.row['scenario']}/{r.row['seed']}": round(r.seconds, 1) for r in results},
        "workers": args.workers,
        # what else ran: the machine's load (1, 5, 15 min) as the run began and as it ended
        "load_average": {"start": load_before, "end": [round(x, 2) for x in os.getloadavg()]},
    }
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
