"""The rollout harness: run policies on seeded episodes and return records and metrics.

A policy is anything with the SB3 ``predict`` interface (see ``agents.base.Policy``), or a
callable ``env -> policy`` for policies that are built from the environment they act in (the
analytic ones).  Episodes are seeded, so every policy meets the same walls.

Two paths give the same episodes: :func:`run_episode` steps one ``gymnasium.make`` env, and
:func:`evaluate_batch` steps one :class:`~rcforce_gym.vector.ContactForceVectorEnv` holding every
episode of several policies at once (each policy predicts on its slice of the batch).  Env i of a
vector env reset with seed s_i replays the single env reset with s_i bit for bit, so the two agree
exactly for the analytic policies (tests hold them to it) and up to a network's batched float
arithmetic for learned ones.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import rcforce_gym  # noqa: F401  (registers the ids)
from rcforce_gym.vector import ContactForceVectorEnv

from .metrics import episode_metrics, make_record, record_from_infos

#: Most envs stepped in one batch (records of 4 s episodes cost about 0.5 MB per env).
MAX_BATCH = 256


@dataclass
class EpisodeResult:
    """One episode: its seed, env arguments, per-step record, metrics and return."""

    seed: int
    env_kwargs: dict[str, Any]
    record: dict[str, np.ndarray]
    metrics: dict[str, float | None]
    episode_return: float
    extra: dict[str, Any] = field(default_factory=dict)


def _builds(policy) -> bool:
    return isinstance(policy, type) or (callable(policy) and not hasattr(policy, "predict"))


def run_episode(env: gym.Env, policy, seed: int, options: dict[str, Any] | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env`` from ``env.reset(seed=seed, options=options)``."""
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed, options=options)
    infos = [info]
    total, done, state, start = 0.0, False, None, np.ones(1, dtype=bool)
    while not done:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        infos.append(info)
        done = terminated or truncated
    record = record_from_infos(infos)
    return EpisodeResult(seed, {}, record, episode_metrics(record), float(total))


def evaluate(
    policy: Any | Callable[[gym.Env], Any],
    env_kwargs: dict[str, Any],
    seeds: Iterable[int],
    progress: Callable[[], None] | None = None,
) -> list[EpisodeResult]:
    """Run ``policy`` on one episode per seed in ``ContactForce-v0`` made with ``env_kwargs``, one by one.

    Args:
        policy: a policy with ``predict``, or a callable that builds one from the env.
        env_kwargs: arguments of ``gymnasium.make("ContactForce-v0", **env_kwargs)``, including
            the action mode the policy acts in (a policy's ``env_kwargs()`` says which).
        seeds: one episode per seed.
        progress: called after every episode (a progress bar's update).
    """
    env = gym.make("ContactForce-v0", **env_kwargs)
    try:
        pol = policy(env) if _builds(policy) else policy
        results = []
        for seed in seeds:
            res = run_episode(env, pol, int(seed))
            res.env_kwargs = dict(env_kwargs)
            results.append(res)
            if progress is not None:
                progress()
        return results
    finally:
        env.close()


@dataclass
class BatchMember:
    """One policy's episodes in a batched rollout.

    Attributes:
        policy: a policy with ``predict``, or a callable that builds one from the vector env.
        seeds: one episode per seed.
        options: ``reset`` options of its episodes (per-episode physical parameters), or None.
    """

    policy: Any
    seeds: Sequence[int]
    options: dict[str, Any] | None = None


def evaluate_batch(
    env_kwargs: dict[str, Any],
    members: Sequence[BatchMember],
    nthread: int | None = None,
    progress: Callable[[int], None] | None = None,
    max_batch: int = MAX_BATCH,
) -> list[list[EpisodeResult]]:
    """Every member's episodes in vector envs of at most ``max_batch`` envs; results per member.

    Args:
        env_kwargs: the arguments every episode shares (``ContactForceEnv``'s).
        members: policies with their seeds and reset options.
        nthread: threads of MuJoCo's batch executor (default: every core).
        progress: called with the number of episodes each batch finished.
        max_batch: most envs per vector env.
    """

    jobs = [(m, k, seed) for m, member in enumerate(members) for k, seed in enumerate(member.seeds)]
    out: list[list[EpisodeResult | None]] = [[None] * len(member.seeds) for member in members]
    for begin in range(0, len(jobs), max_batch):
        chunk = jobs[begin : begin + max_batch]
        for (m, k, _), result in zip(chunk, _run_chunk(env_kwargs, members, chunk, nthread)):
            result.env_kwargs = dict(env_kwargs, **(members[m].options or {}))
            out[m][k] = result
        if progress is not None:
            progress(len(chunk))
    return out  # type: ignore[return-value]


def _run_chunk(env_kwargs, members, chunk, nthread) -> list[EpisodeResult]:
    n = len(chunk)
    venv = ContactForceVectorEnv(n, nthread=nthread, autoreset_mode=AutoresetMode.DISABLED, **env_kwargs)
    try:
        # per-env reset options: the members' values, and the env's own where a member has none
        keys = sorted({key for m, _, _ in chunk for key in (members[m].options or {})})
        options = {
            key: [(members[m].options or {}).get(key, venv.config.fixed.get(key)) for m, _, _ in chunk] for key in keys
        }
        obs, info = venv.reset(seed=[int(seed) for _, _, seed in chunk], options=options)
        groups: dict[int, list[int]] = {}
        for row, (m, _, _) in enumerate(chunk):
            groups.setdefault(m, []).append(row)
        policies = {}
        for m in groups:
            policy = members[m].policy
            policies[m] = policy(venv) if _builds(policy) else policy
            if hasattr(policies[m], "reset"):
                policies[m].reset()
        frame_skip = venv.config.frame_skip
        # with decide_at_contact the step that senses contact is shorter: one step more at most
        steps = -(-int(venv.core.ep["episode_steps"].max()) // frame_skip) + int(venv.config.decide_at_contact)
        recorder = _Recorder(n, 1 + (steps + 1) * frame_skip, info)  # a step of slack: see _Recorder.add
        done = np.zeros(n, dtype=bool)
        returns = np.zeros(n)
        terminated_any = np.zeros(n, dtype=bool)
        states = {m: None for m in groups}
        starts = {m: np.ones(len(rows), dtype=bool) for m, rows in groups.items()}
        actions = np.zeros((n, venv.single_action_space.shape[0]))  # float64: what a single env would get
        for k in range(steps):
            for m, rows in groups.items():
                actions[rows], states[m] = policies[m].predict(
                    obs[rows], state=states[m], episode_start=starts[m], deterministic=True
                )
                starts[m] = np.zeros(len(rows), dtype=bool)
            obs, reward, terminated, truncated, info = venv.step(actions)
            recorder.add(k, info, frame_skip, running=~done)
            returns += np.where(done, 0.0, reward)
            terminated_any |= terminated & ~done
            done |= terminated | truncated
            if done.all():
                break
        results = []
        for row, (_, _, seed) in enumerate(chunk):
            record = recorder.record(row, bool(terminated_any[row]))
            results.append(EpisodeResult(int(seed), {}, record, episode_metrics(record), float(returns[row])))
        return results
    finally:
        venv.close()


class _Recorder:
    """Per-control-step records of a batch, in preallocated arrays (envs × control steps)."""

    KEYS = ("time", "force_true", "force_desired", "position", "position_desired", "torque", "contact", "clipped")

    def __init__(self, n: int, length: int, reset_info: dict[str, Any]):
        self.data = {
            key: np.zeros((n, length) + np.shape(reset_info[key])[1:], dtype=np.asarray(reset_info[key]).dtype)
            for key in self.KEYS
        }
        for key in self.KEYS:
            self.data[key][:, 0] = reset_info[key]
        self.length = np.ones(n, dtype=np.int64)
        self.normal = np.asarray(reset_info["wall_normal"]).copy()

    def add(self, k: int, info: dict[str, Any], frame_skip: int, running: np.ndarray) -> None:
        if frame_skip == 1:
            for key in self.KEYS:
                self.data[key][:, 1 + k] = info[key]
            self.length += running
            return
        # each env's control steps go on where its record ends (a step may execute fewer than frame_skip);
        # the entries past an env's count are overwritten by its next step or never read
        rows, cols = np.arange(len(self.length))[:, None], self.length[:, None] + np.arange(frame_skip)
        for key in self.KEYS:
            self.data[key][rows, cols] = info["substeps"][key]
        self.length += np.where(running, info["substep_count"], 0)

    def record(self, row: int, terminated: bool) -> dict[str, np.ndarray]:
        d, end = self.data, int(self.length[row])
        return make_record(
            d["time"][row, :end],
            d["force_true"][row, :end],
            d["force_desired"][row, :end],
            d["position"][row, :end],
            d["position_desired"][row, :end],
            d["torque"][row, :end],
            d["contact"][row, :end],
            d["clipped"][row, :end],
            terminated,
            self.normal[row],
        )
