"""The rollout harness: run policies on seeded episodes and return records and metrics.

A policy is anything with the SB3 ``predict`` interface (see :class:`rcforce_gym.agents.base.Policy`), or a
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

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import rcforce_gym  # noqa: F401  (registers the ids)
from rcforce_gym.measurement.metrics import episode_metrics, record_from_infos
from rcforce_gym.protocol.scenarios import drawn_parameters
from rcforce_gym.reset_options import ranges_of
from rcforce_gym.running.recording import EpisodeFacts, Recorder
from rcforce_gym.running.stepping import Budget, Decide, step_to_end
from rcforce_gym.vector import ContactForceVectorEnv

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
        options: ``reset`` options of its episodes (per-episode physical parameters): one dict for
            all, a list of one dict per seed, or None.
    """

    policy: Any
    seeds: Sequence[int]
    options: dict[str, Any] | list[dict[str, Any]] | None = None

    def options_of(self, k: int) -> dict[str, Any]:
        """The reset options of episode ``k``."""
        if isinstance(self.options, list):
            return self.options[k] or {}
        return self.options or {}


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
            result.env_kwargs = dict(env_kwargs, **members[m].options_of(k))
            out[m][k] = result
        if progress is not None:
            progress(len(chunk))
    return out  # type: ignore[return-value]


#: the budget of every rollout of this process (evaluate.py prints it)
BUDGET = Budget()


def _run_chunk(env_kwargs, members, chunk, nthread) -> list[EpisodeResult]:
    """One batch of episodes, stepped on the vector env's core (:func:`rcforce_gym.running.stepping.step_to_end`:
    the face's per-step validation and info dicts skipped, the same core calls, so the same episodes bit for
    bit), recorded into preallocated arrays at every control step."""
    budget = Budget()
    began = time.perf_counter()
    venv = ContactForceVectorEnv(len(chunk), nthread=nthread, autoreset_mode=AutoresetMode.DISABLED, **env_kwargs)
    core = venv.core
    try:
        # per-env reset options: the members' values, and where a member has none the value its env would
        # take: its own draw where its randomization draws the key (a drawn torque limit), else the default
        keys = sorted({key for m, k, _ in chunk for key in members[m].options_of(k)})
        options = {key: [_option(env_kwargs, members[m].options_of(k), key, seed, venv.config.fixed.get(key))
                         for m, k, seed in chunk] for key in keys}  # fmt: skip
        venv.reset(seed=[int(seed) for _, _, seed in chunk], options=options)
        decide = _decisions(venv, members, chunk)
        frame_skip = venv.config.frame_skip
        # with decide_at_contact the step that senses contact is shorter: one step more at most
        steps = -(-int(core.ep["episode_steps"].max()) // frame_skip) + int(venv.config.decide_at_contact)
        recorder = Recorder(core.records, 1 + (steps + 1) * frame_skip, frame_skip)
        facts = EpisodeFacts.of(core)
        budget.setup = time.perf_counter() - began
        ends = step_to_end(core, steps, decide, recorder, budget)
        t0 = time.perf_counter()
        results = []
        for row, (_, _, seed) in enumerate(chunk):
            record = facts.record(row, recorder.rows(row), bool(ends.terminated[row]))
            results.append(EpisodeResult(int(seed), {}, record, episode_metrics(record), float(ends.returns[row])))
        budget.metrics = time.perf_counter() - t0
        BUDGET.add(budget)
        return results
    finally:
        venv.close()


def _decisions(venv: ContactForceVectorEnv, members, chunk) -> Decide:
    """The batch's decisions: each member's policy (built on ``venv`` where it is built from its env) predicts
    on its rows of the observations; a non-finite action raises ValueError naming its envs."""
    groups: dict[int, list[int] | slice] = {}
    for row, (m, _, _) in enumerate(chunk):
        groups.setdefault(m, []).append(row)
    # a member's rows are contiguous: a slice reads and writes them without a copy
    groups = {m: slice(rows[0], rows[-1] + 1) if rows == list(range(rows[0], rows[-1] + 1)) else rows
              for m, rows in groups.items()}  # fmt: skip
    policies = {}
    for m in groups:
        policy = members[m].policy
        policies[m] = policy(venv) if _builds(policy) else policy
        if hasattr(policies[m], "reset"):
            policies[m].reset()
    n = len(chunk)
    states = {m: None for m in groups}
    starts = {m: np.ones(len(range(n)[rows]), dtype=bool) for m, rows in groups.items()}
    actions = np.zeros((n, venv.single_action_space.shape[0]))  # float64: what a single env would get

    def decide(t: int, obs: np.ndarray) -> tuple[np.ndarray, None]:
        for m, rows in groups.items():
            actions[rows], states[m] = policies[m].predict(
                obs[rows], state=states[m], episode_start=starts[m], deterministic=True
            )
            starts[m] = np.zeros(len(starts[m]), dtype=bool)
        if not np.isfinite(actions).all():
            raise ValueError(
                f"a policy returned non-finite actions for envs {np.flatnonzero(~np.isfinite(actions).all(axis=1)).tolist()}"
            )
        return actions, None

    return decide


def _option(env_kwargs: dict[str, Any], options: dict[str, Any], key: str, seed: int, default: Any) -> Any:
    """An episode's value of the reset option ``key``: its own, else its randomization's draw of it (the
    draw ``reset(seed=seed)`` makes, which a filled-in default would replace), else ``default``."""
    if key in options:
        return options[key]
    randomize = options.get("randomize", env_kwargs.get("randomize", False))
    if randomize and key in ranges_of(randomize):
        return drawn_parameters({**env_kwargs, "randomize": randomize}, seed)[key]
    return default
