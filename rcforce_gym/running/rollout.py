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
from rcforce_gym.core import split_records
from rcforce_gym.episode import parse_randomize
from rcforce_gym.measurement.metrics import episode_metrics, make_record, record_from_infos
from rcforce_gym.protocol.scenarios import drawn_parameters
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


@dataclass
class Budget:
    """Where a benchmark's time goes (s): MuJoCo's stepping, the policies' predicts, the rest of the core's
    control step (force laws, servo, sensor, reward kernels), recording, metrics; filled by the rollouts."""

    mujoco: float = 0.0
    policies: float = 0.0
    core: float = 0.0
    recording: float = 0.0
    metrics: float = 0.0
    setup: float = 0.0
    control_steps: int = 0

    FIELDS = ("mujoco", "policies", "core", "recording", "metrics", "setup", "control_steps")

    @property
    def rollouts(self) -> float:
        return self.mujoco + self.policies + self.core + self.recording + self.metrics + self.setup

    def add(self, other: Budget) -> None:
        for name in self.FIELDS:
            setattr(self, name, getattr(self, name) + getattr(other, name))


#: the budget of every rollout of this process (evaluate.py prints it)
BUDGET = Budget()


def _run_chunk(env_kwargs, members, chunk, nthread) -> list[EpisodeResult]:
    """One batch of episodes, stepped on the vector env's core (the face's per-step validation and info
    dicts skipped: the same core calls, so the same episodes bit for bit), recorded into preallocated
    arrays at every control step."""
    budget = Budget()
    began = time.perf_counter()
    n = len(chunk)
    venv = ContactForceVectorEnv(n, nthread=nthread, autoreset_mode=AutoresetMode.DISABLED, **env_kwargs)
    core, physics = venv.core, venv.core.physics
    try:
        # per-env reset options: the members' values, and where a member has none the value its env would
        # take: its own draw where its randomization draws the key (a drawn torque limit), else the default
        keys = sorted({key for m, k, _ in chunk for key in members[m].options_of(k)})
        options = {key: [_option(env_kwargs, members[m].options_of(k), key, seed, venv.config.fixed.get(key))
                         for m, k, seed in chunk] for key in keys}  # fmt: skip
        obs, info = venv.reset(seed=[int(seed) for _, _, seed in chunk], options=options)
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
        frame_skip = venv.config.frame_skip
        # with decide_at_contact the step that senses contact is shorter: one step more at most
        steps = -(-int(core.ep["episode_steps"].max()) // frame_skip) + int(venv.config.decide_at_contact)
        recorder = _Recorder(n, 1 + (steps + 1) * frame_skip, core.records, info["wall_normal"],
                             core.params["force_target"], core.ep["joint_limit"],
                             core.ep["episode_steps"] * core.period)  # fmt: skip
        done = np.zeros(n, dtype=bool)
        returns = np.zeros(n)
        terminated_any = np.zeros(n, dtype=bool)
        states = {m: None for m in groups}
        starts = {m: np.ones(len(range(n)[rows]), dtype=bool) for m, rows in groups.items()}
        actions = np.zeros((n, venv.single_action_space.shape[0]))  # float64: what a single env would get
        on_control_step = recorder.control_step if frame_skip > 1 else None
        budget.setup = time.perf_counter() - began
        physics_before = physics.stepping_seconds
        for _ in range(steps):
            t0 = time.perf_counter()
            for m, rows in groups.items():
                actions[rows], states[m] = policies[m].predict(
                    obs[rows], state=states[m], episode_start=starts[m], deterministic=True
                )
                starts[m] = np.zeros(len(starts[m]), dtype=bool)
            if not np.isfinite(actions).all():
                raise ValueError(
                    f"a policy returned non-finite actions for envs {np.flatnonzero(~np.isfinite(actions).all(axis=1)).tolist()}"
                )
            t1 = time.perf_counter()
            skip = core.needs_reset.copy()  # ended envs stay as they ended (the vector env's DISABLED autoreset)
            recorder.begin_step()
            result = core.step(actions, skip=skip if skip.any() else None, on_control_step=on_control_step)
            t2 = time.perf_counter()
            recorder.end_step(core.records, result.substep_count, running=~done, frame_skip=frame_skip)
            obs = result.observation
            returns += np.where(done, 0.0, result.reward)
            terminated_any |= result.terminated & ~done
            done |= result.terminated | result.truncated
            t3 = time.perf_counter()
            budget.policies += t1 - t0
            budget.core += t2 - t1
            budget.recording += t3 - t2
            budget.control_steps += int(result.substep_count.sum())
            if done.all():
                break
        mujoco = physics.stepping_seconds - physics_before
        budget.mujoco, budget.core = mujoco, budget.core - mujoco
        t0 = time.perf_counter()
        results = []
        for row, (_, _, seed) in enumerate(chunk):
            record = recorder.record(row, bool(terminated_any[row]))
            results.append(EpisodeResult(int(seed), {}, record, episode_metrics(record), float(returns[row])))
        budget.metrics = time.perf_counter() - t0
        BUDGET.add(budget)
        return results
    finally:
        venv.close()


def _option(env_kwargs: dict[str, Any], options: dict[str, Any], key: str, seed: int, default: Any) -> Any:
    """An episode's value of the reset option ``key``: its own, else its randomization's draw of it (the
    draw ``reset(seed=seed)`` makes, which a filled-in default would replace), else ``default``."""
    if key in options:
        return options[key]
    randomize = options.get("randomize", env_kwargs.get("randomize", False))
    if randomize and key in parse_randomize(randomize):
        return drawn_parameters({**env_kwargs, "randomize": randomize}, seed)[key]
    return default


class _Recorder:
    """Per-control-step records of a batch, in one preallocated array (envs × control steps × the core's
    flat record, ``rcforce_gym.kernels.RECORD_COLUMNS``), filled from the core's record rows as each
    control step ends."""

    def __init__(self, n: int, length: int, rows: np.ndarray, normal: np.ndarray, force_target: np.ndarray,
                 torque_limit: np.ndarray, duration: np.ndarray):  # fmt: skip
        self.data = np.zeros((n, length, rows.shape[1]))
        self.data[:, 0] = rows
        self.rows = np.arange(n)
        self.length = np.ones(n, dtype=np.int64)
        self.column = 0
        self.normal = np.asarray(normal).copy()
        self.force_target = np.asarray(force_target, dtype=float).copy()
        self.torque_limit = np.asarray(torque_limit, dtype=float).copy()
        self.duration = np.asarray(duration, dtype=float).copy()

    def begin_step(self) -> None:
        self.column = 0

    def control_step(self, rows: np.ndarray) -> None:
        """After each control step of a frame skip: every env's record at the column where its record goes on
        (an env that stopped earlier in the step writes past its end: overwritten by its next step, or never read)."""
        self.data[self.rows, self.length + self.column] = rows
        self.column += 1

    def end_step(self, rows: np.ndarray, counts: np.ndarray, running: np.ndarray, frame_skip: int) -> None:
        """After a step: with one control step per step, its record (an env that ended within it keeps its last
        finite one); with a frame skip, each env's record advances by the control steps it executed."""
        if frame_skip == 1:
            self.data[self.rows, self.length] = rows
            self.length += running
        else:
            self.length += np.where(running, counts, 0)

    def record(self, row: int, terminated: bool) -> dict[str, np.ndarray]:
        limit = self.torque_limit[row]  # per-joint (N m); ideal actuators have none, as the single env's info says
        r = split_records(self.data[row, : int(self.length[row])])
        return make_record(r["time"], r["force_true"], r["force_desired"], r["position"], r["position_desired"],
                           r["torque"], r["contact"], r["clipped"], terminated, self.normal[row],
                           self.force_target[row], joint_velocity=r["joint_velocity"],
                           torque_limit=limit if np.isfinite(limit).all() else None,
                           duration=self.duration[row])  # fmt: skip
