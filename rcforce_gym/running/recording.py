"""Recording a batch's episodes on the env's core, and the one maker of an episode record from them.

The core keeps each env's latest control step as one flat row (:data:`rcforce_gym.kernel_records.RECORD_COLUMNS`).
:class:`Recorder` copies those rows into one preallocated array as the batch steps; :func:`episode_record`
turns one env's rows, with its episode's facts (:class:`EpisodeFacts`), into the episode record the metrics
read (:func:`rcforce_gym.measurement.metrics.make_record`).  The batched rollout and the ceiling's replay both
record and make their records here, so that a replayed episode is scored exactly as the rollout scored it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcforce_gym.actuator import has_torque_limit
from rcforce_gym.core import ContactForceCore, split_records
from rcforce_gym.measurement.metrics import make_record


@dataclass(frozen=True)
class EpisodeFacts:
    """What an episode record takes from its env beside the per-step rows, per env of a batch: the wall's unit
    normal (N, 2), the target force (N,) N, the per-joint torque limits (N, 2) N m (inf: an ideal drive) and the
    episode's nominal length (N,) s, and the task's force profile (N, 2): (ratio, frequency Hz)."""

    normal: np.ndarray
    force_target: np.ndarray
    joint_limit: np.ndarray
    duration: np.ndarray
    force_profile: np.ndarray

    @classmethod
    def of(cls, core: ContactForceCore) -> EpisodeFacts:
        """The facts of ``core``'s current episodes (copies: read after the reset)."""
        return cls(core.normal.copy(), np.asarray(core.params["force_target"], dtype=float).copy(),
                   core.ep["joint_limit"].copy(), core.ep["episode_steps"] * core.period,
                   core.ep["task"][:, 2:4].copy())  # fmt: skip

    def record(self, i: int, rows: np.ndarray, terminated: bool) -> dict[str, np.ndarray]:
        """Env ``i``'s episode record from its flat record ``rows`` (the reset's first)."""
        return episode_record(rows, terminated, self.normal[i], self.force_target[i], self.joint_limit[i],
                              self.duration[i], self.force_profile[i])  # fmt: skip


def episode_record(rows: np.ndarray, terminated: bool, normal: np.ndarray, force_target: float,
                   joint_limit: np.ndarray, duration: float, force_profile=None) -> dict[str, np.ndarray]:  # fmt: skip
    """An episode record (:func:`make_record`) from one env's flat record rows (T, RECORD_WIDTH), the reset's
    first: ``normal`` the wall's unit normal, ``force_target`` N, ``joint_limit`` (2,) N m (an ideal drive's,
    inf, gives the record no torque limit), ``duration`` the nominal length, s, ``force_profile`` the task's
    (ratio, frequency Hz)."""
    r = split_records(rows)
    return make_record(r["time"], r["force_true"], r["force_desired"], r["position"], r["position_desired"],
                       r["torque"], r["contact"], r["clipped"], terminated, normal, force_target,
                       joint_velocity=r["joint_velocity"],
                       torque_limit=joint_limit if has_torque_limit(joint_limit) else None,
                       duration=duration, force_profile=force_profile)  # fmt: skip


class Recorder:
    """Per-control-step records of a batch, in one preallocated array (envs × ``length`` rows × the core's flat
    record), filled from the core's record rows as each control step ends.

    Args:
        first: (N, RECORD_WIDTH) the rows after the reset (each env's row 0).
        length: rows per env: at least one per control step a step can execute, past the last step.
        frame_skip: control steps per step.
    """

    def __init__(self, first: np.ndarray, length: int, frame_skip: int = 1):
        n = len(first)
        self.data = np.zeros((n, length, first.shape[1]))
        self.data[:, 0] = first
        #: (N,) rows recorded per env
        self.length = np.ones(n, dtype=np.int64)
        self.frame_skip = int(frame_skip)
        self._envs = np.arange(n)
        self._column = 0

    def rows(self, i: int) -> np.ndarray:
        """Env ``i``'s recorded rows, the reset's first (a view)."""
        return self.data[i, : int(self.length[i])]

    def begin_step(self) -> None:
        self._column = 0

    def control_step(self, rows: np.ndarray) -> None:
        """After each control step of a frame skip: every env's record at the column where its record goes on
        (an env that stopped earlier in the step writes past its end: overwritten by its next step, or never
        read)."""
        self.data[self._envs, self.length + self._column] = rows
        self._column += 1

    def end_step(self, rows: np.ndarray, counts: np.ndarray, running: np.ndarray) -> None:
        """After a step: with one control step per step, its record (an env that ended before it keeps its last
        one; its row past the end is never read); with a frame skip, each running env's record advances by the
        control steps it executed (``counts``, (N,))."""
        if self.frame_skip == 1:
            self.data[self._envs, self.length] = rows
            self.length += running
        else:
            self.length += np.where(running, counts, 0)
