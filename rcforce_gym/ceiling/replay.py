"""Replaying torque sequences open loop in one episode (:class:`EpisodeReplay`), and scoring the replays.

The replay is the env's own core in raw torque mode, one control step per step, the torques handed to the core
in float64, stepped and recorded by the batched rollout's own loop (:func:`rcforce_gym.running.stepping.step_to_end`)
and scored by the benchmark's own metrics (:func:`rcforce_gym.measurement.metrics.episode_metrics`) on the
rollout's own record (:mod:`rcforce_gym.running.recording`); the reference still switches at the contact the
sensor detects, as the env's does.  Replaying a policy's torques reproduces its headline exactly: tests hold it
to that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcforce_gym.ceiling.episodes import Episode
from rcforce_gym.config import make_config
from rcforce_gym.core import ContactForceCore
from rcforce_gym.faces import build_core
from rcforce_gym.kernel_records import RECORD_COLUMNS
from rcforce_gym.measurement.metrics import episode_metrics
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
        # one row per control step after the reset's: a step writes at most at row ``steps``
        recorder = Recorder(core.records, steps + 1)
        action = np.zeros((k, 2))  # ignored: the torques replace the action's

        def decide(t: int, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return action, per_step[min(t, len(per_step) - 1)]

        ends = step_to_end(core, steps, decide, recorder)
        return Rollouts(recorder.data, recorder.length, ends.terminated, ends.returns)

    def record(self, rollouts: Rollouts, k: int) -> dict[str, np.ndarray]:
        """Replay ``k``'s episode record, as the batched rollout makes it
        (:func:`rcforce_gym.running.recording.episode_record`)."""
        return self.facts.record(0, rollouts.data[k, : int(rollouts.length[k])], bool(rollouts.terminated[k]))

    def metrics(self, rollouts: Rollouts, k: int) -> dict[str, float | None]:
        """Replay ``k``'s metrics: the benchmark's own (:func:`episode_metrics`)."""
        return episode_metrics(self.record(rollouts, k))

    def scores(self, rollouts: Rollouts, aligned: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Every replay's headline (K,) N, as :func:`episode_metrics` scores it (to rounding), and its residual
        vector (K, T): the force error fd − f of each control step after the touch sample (the first with a
        physical contact force; fd the task's force profile from the touch on, as
        :func:`rcforce_gym.measurement.metrics.scored_reference`), the target force for each step a terminated
        replay did not run, 0 before the touch, so that the headline is sqrt(Σ r² / (the steps counted)).  An
        episode that never touches the wall scores its target."""
        d, length = rollouts.data, rollouts.length
        k, rows = d.shape[0], d.shape[1]
        index = np.arange(rows)
        ran = index[None, :] < length[:, None]
        f = d[..., _F["force_true"]] @ self.normal
        touch = (f > 0.0) & ran
        touched = touch.any(axis=1)
        c = np.where(touched, touch.argmax(axis=1), rows)
        later = (index[None, :] > c[:, None]) & ran
        # the task's force profile from each replay's touch on (metrics.scored_reference)
        ratio, frequency = (float(x) for x in self.facts.force_profile[0])
        t_touch = np.take_along_axis(d[..., 0], np.minimum(c, rows - 1)[:, None], axis=1)
        scored = self.force_target * (1.0 + ratio * np.sin(2.0 * np.pi * frequency * (d[..., 0] - t_touch)))
        residual = np.where(later, scored - f, 0.0)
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
        if aligned:  # entry j: the (j + 1)-th step after the touch sample (zeros past the end)
            shifted = np.zeros_like(residual)
            for i in np.flatnonzero(~untouched):
                shifted[i, : rows - 1 - c[i]] = residual[i, c[i] + 1 :]
            shifted[untouched] = self.force_target
            return headline, shifted[:, :-1]
        return headline, residual[:, 1:]


def contact_time_of(replay: EpisodeReplay, torques: np.ndarray) -> float | None:
    """When ``torques``' replay first senses contact (s), or None."""
    run = replay.run(full_length(np.asarray(torques, dtype=np.float64), replay.steps)[None])
    contact = run.data[0, : run.length[0], _F["contact"].start] > 0.5
    return float(np.argmax(contact)) * replay.period if contact.any() else None


def full_length(torques: np.ndarray, steps: int) -> np.ndarray:
    """A sequence of ``steps`` pairs: cut, or held at its last pair (an episode that ended early)."""
    if len(torques) >= steps:
        return torques[:steps].copy()
    return np.concatenate([torques, np.repeat(torques[-1:], steps - len(torques), axis=0)])
