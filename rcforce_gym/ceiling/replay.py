"""Replaying torque sequences open loop in one episode (:class:`EpisodeReplay`), and scoring the replays.

The replay is the env's own core in raw torque mode, one control step per step, the torques handed to the core
in float64, stepped and recorded by the batched rollout's own loop (:func:`rcforce_gym.running.stepping.step_to_end`)
and scored by the benchmark's own metrics (:func:`rcforce_gym.measurement.metrics.episode_metrics`) on the
rollout's own record (:mod:`rcforce_gym.running.recording`); the reference still switches at the contact the
sensor detects, as the env's does.  Replaying a policy's torques reproduces its headline exactly: tests hold it
to that.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rcforce_gym.ceiling.episodes import Episode
from rcforce_gym.config import make_config
from rcforce_gym.core import ContactForceCore
from rcforce_gym.faces import build_core
from rcforce_gym.kernel_records import RECORD_COLUMNS
from rcforce_gym.measurement.metrics import HEADLINE, episode_metrics, scored_reference, touch_index
from rcforce_gym.running.recording import EpisodeFacts, Recorder
from rcforce_gym.running.stepping import step_to_end

_F = RECORD_COLUMNS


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
        #: what the episode record takes from the env beside its rows (every copy's is the same)
        self.facts = EpisodeFacts.of(core)
        #: the wall's unit normal and the target force (N), as the scores read them
        self.normal = self.facts.normal[0]
        self.force_target = float(self.facts.force_target[0])
        #: the motor torques the drives hold the arm with at the reset (N m)
        self.rest_torque = core.ep["motor"][0].copy()

    def _core(self, k: int) -> ContactForceCore:
        if k not in self._cores:
            if len(self._cores) > 4:  # a few batch sizes recur; drop the rest
                self._cores.pop(next(iter(self._cores)))
            self._cores[k] = build_core(self.config, k, self.nthread)
        core = self._cores[k]
        core.reset(seeds=[self.episode.seed] * k)
        return core

    def run(self, torques: np.ndarray) -> Rollouts:
        """Replay ``torques`` (K, T', 2) N m open loop, one joint-torque command pair per control step (a sequence
        shorter than the episode holds its last pair); an episode that ends earlier ignores the rest."""
        torques = np.asarray(torques, dtype=np.float64)
        if torques.ndim != 3 or torques.shape[2] != 2 or torques.shape[1] < 1:
            raise ValueError(f"torques must have shape (K, T, 2) with T >= 1, got {torques.shape}")
        if not np.isfinite(torques).all():
            raise ValueError("torques must be finite")
        parts = []
        for i in range(0, len(torques), self.max_batch):
            # (T, K, 2): one contiguous row of torques per control step
            chunk = torques[i : i + self.max_batch, : self.steps]
            per_step = np.ascontiguousarray(chunk.transpose(1, 0, 2))
            last = len(per_step) - 1
            parts.append(self._run(len(chunk), lambda t, core, rows=per_step, last=last: rows[min(t, last)]))
        return _joined(parts)

    def run_law(self, make_law: Callable[[np.ndarray], Law], params: np.ndarray, steps: int | None = None) -> Rollouts:
        """Run a closed-loop law on K copies of the episode, one per row of ``params`` (K, P): ``make_law`` turns
        a batch's rows into a :class:`Law` (told the episode: it reads the core's true state each control
        step).  Its commands go through the actuator stage as any policy's.  With ``steps``, only the first
        ``steps`` control steps run (a prefix: :meth:`prefix_headlines` scores it)."""
        params = np.atleast_2d(np.asarray(params, dtype=float))
        steps = self.steps if steps is None else int(steps)
        if not 1 <= steps <= self.steps:
            raise ValueError(f"steps must be in [1, {self.steps}], got {steps}")
        parts = []
        for i in range(0, len(params), self.max_batch):
            law = make_law(params[i : i + self.max_batch])
            k = len(params[i : i + self.max_batch])
            parts.append(self._run(k, lambda t, core, law=law: law(core, t), law.start, steps))
        return _joined(parts)

    def _run(self, k: int, torque_at: Callable[[int, ContactForceCore], np.ndarray],
             start: Callable[[ContactForceCore], None] | None = None, steps: int | None = None) -> Rollouts:  # fmt: skip
        core = self._core(k)
        if start is not None:
            start(core)
        # one row per control step after the reset's: a step writes at most at row ``steps``
        recorder = Recorder(core.records, self.steps + 1)
        action = np.zeros((k, 2))  # ignored: the torques replace the action's

        def decide(t: int, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return action, torque_at(t, core)

        ends = step_to_end(core, self.steps if steps is None else steps, decide, recorder)
        return Rollouts(recorder.data, recorder.length, ends.terminated, ends.returns)

    def record(self, rollouts: Rollouts, k: int) -> dict[str, np.ndarray]:
        """Replay ``k``'s episode record, as the batched rollout makes it
        (:func:`rcforce_gym.running.recording.episode_record`)."""
        return self.facts.record(0, rollouts.data[k, : int(rollouts.length[k])], bool(rollouts.terminated[k]))

    def metrics(self, rollouts: Rollouts, k: int) -> dict[str, float | None]:
        """Replay ``k``'s metrics: the benchmark's own (:func:`episode_metrics`)."""
        return episode_metrics(self.record(rollouts, k))

    def headlines(self, rollouts: Rollouts) -> np.ndarray:
        """Every replay's headline (K,) N, the benchmark's own (:func:`episode_metrics`' :data:`HEADLINE`; inf
        where it is undefined)."""
        out = np.empty(len(rollouts.length))
        for k in range(len(out)):
            value = self.metrics(rollouts, k)[HEADLINE]
            out[k] = math.inf if value is None else value
        return out

    def prefix_headlines(self, rollouts: Rollouts) -> np.ndarray:
        """Every replay's headline (K,) N as if the steps it did not run (a prefix of the episode, or what a
        terminated one lost) had been run at zero force error: the benchmark's headline
        (:func:`episode_metrics`) of its record padded to the episode's length with f = fd.  Exact for a replay
        that ran to its end or terminated (the metric counts the lost steps), a lower bound on the rest: a
        search's cheap score of a prefix whose later hold is steady."""
        out = np.empty(len(rollouts.length))
        for k in range(len(out)):
            record = self.record(rollouts, k)
            n = len(record["time"])
            if not record["terminated"] and n < self.steps + 1:
                record = _padded(record, self.steps + 1, self.period)
            value = episode_metrics(record)[HEADLINE]
            out[k] = math.inf if value is None else value
        return out

    def residuals(self, rollouts: Rollouts) -> np.ndarray:
        """Every replay's force error along the normal at each control step (K, T) N: the least-squares residuals
        the refinement lowers (:func:`rcforce_gym.ceiling.search.optimize`).  After the touch sample
        (:func:`rcforce_gym.measurement.metrics.touch_index`) the headline's own reference less the true force
        (:func:`~rcforce_gym.measurement.metrics.scored_reference`), 0 up to it; a step a terminated replay did
        not run counts the target force (the force is lost, as the benchmark counts it); a replay that never
        touches the wall, the target at every step.  The sum of squares is the headline's before its count
        (which moves with the touch): each step the refinement takes is judged by :meth:`headlines`."""
        out = np.full((len(rollouts.length), self.steps), self.force_target)
        for k in range(len(out)):
            r = self.record(rollouts, k)
            touch = touch_index(r["force"])
            if touch is None:
                continue
            sensed = np.flatnonzero(r["contact"])
            scored = scored_reference(r["time"], r["force_desired"], touch, int(sensed[0]) if sensed.size else None,
                                      self.force_target, r["force_profile"])  # fmt: skip
            error = np.where(np.arange(len(scored)) > touch, scored - r["force"], 0.0)
            out[k, : len(error) - 1] = error[1:]  # row 0 is the reset's
        return out

    @property
    def force_columns(self) -> slice:
        """The record's true force columns (x, y), N."""
        return _F["force_true"]

    @property
    def torque_columns(self) -> slice:
        """The record's motor torque columns: the actuator stage's output, N m."""
        return _F["torque"]

    def realized(self, rollouts: Rollouts, k: int) -> np.ndarray:
        """Replay ``k``'s realized motor torques (T, 2) N m (after the actuator's clamps; held at the last
        pair past a terminated end): a sequence whose replay is the same episode."""
        return full_length(rollouts.data[k, 1 : int(rollouts.length[k]), _F["torque"]], self.steps)


class Law(Protocol):
    """A closed-loop law on a replay's core: ``start`` at the reset, then before each control step (its index)
    the joint torque commands (K, 2) N m from the core's state."""

    def start(self, core: ContactForceCore) -> None: ...

    def __call__(self, core: ContactForceCore, step: int) -> np.ndarray: ...


def _padded(record: dict, rows: int, period: float) -> dict:
    """``record`` (its per-step arrays) held at its last row up to ``rows`` rows, its time going on by ``period``
    and, after its last row, its force the headline's own reference there
    (:func:`rcforce_gym.measurement.metrics.scored_reference`): a record of the steps not run at zero error."""
    n = len(record["time"])
    out = dict(record)
    for key, value in record.items():
        if key not in ("wall_normal", "torque_limit", "force_profile") and isinstance(value, np.ndarray) \
                and len(value) == n:  # fmt: skip
            out[key] = np.concatenate([value, np.repeat(value[-1:], rows - n, axis=0)])
    out["time"] = np.concatenate([record["time"], record["time"][-1] + period * np.arange(1, rows - n + 1)])
    touch = touch_index(record["force"])
    if touch is not None:
        sensed = np.flatnonzero(record["contact"])
        scored = scored_reference(out["time"], out["force_desired"], touch, int(sensed[0]) if sensed.size else None,
                                  float(record["force_target"]), record.get("force_profile"))  # fmt: skip
        out["force"] = out["force"].copy()
        out["force"][n:] = scored[n:]
    return out


def _joined(parts: list[Rollouts]) -> Rollouts:
    if len(parts) == 1:
        return parts[0]
    return Rollouts(*(np.concatenate([getattr(p, f) for p in parts]) for f in Rollouts.__dataclass_fields__))


def contact_step_of(replay: EpisodeReplay, torques: np.ndarray) -> int | None:
    """The control step (0: the first) at which ``torques``' replay first touches the wall (the benchmark's touch:
    :func:`rcforce_gym.measurement.metrics.touch_index`), or None."""
    run = replay.run(full_length(np.asarray(torques, dtype=np.float64), replay.steps)[None])
    return touch_index(run.data[0, 1 : run.length[0], _F["force_true"]] @ replay.normal)


def full_length(torques: np.ndarray, steps: int) -> np.ndarray:
    """A sequence of ``steps`` pairs: cut, or held at its last pair (an episode that ended early)."""
    if len(torques) >= steps:
        return torques[:steps].copy()
    return np.concatenate([torques, np.repeat(torques[-1:], steps - len(torques), axis=0)])
