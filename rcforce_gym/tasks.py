"""Task logic: the scenarios of docs/design.md §3 as references xd, ẋd, ẍd, fd, ḟd for N envs at once.

References are functions of each env's control time t (N,), s, and its contact time tc (N,), s
(the force phase starts once contact is sensed).  They are laid out in the wall's frame: the
desired force is the target magnitude along the wall normal n, and the motion reference runs
along the wall tangent t̂ = (−n_y, n_x).  For the paper's wall (n = +x) the desired force is
(fd, 0) and the tracking sinusoid runs along y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .physics import WALL_PIVOT_HEIGHT

#: Start of the tip (m) in every scenario (paper §3.2).
START_POSITION = (1.0, 1.0)
#: Desired tip position (m) of the regulation scenario, also the tracking scenario's mean.
TARGET_POSITION = (1.5, 0.886)
#: The nominal wall's pivot (m): x0 = 1.2 m at the height where the regulation path crosses it.
NOMINAL_WALL_POINT = (1.2, WALL_PIVOT_HEIGHT)


def wall_axes(normal_angle) -> tuple[np.ndarray, np.ndarray]:
    """Unit normal n and tangent t̂ = (−n_y, n_x) of walls turned by ``normal_angle`` (N,), rad: (N, 2) each."""
    a = np.asarray(normal_angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def reference_target(normal_angle) -> np.ndarray:
    """The motion reference's centre (N, 2), m: (1.5, 0.886) turned with the wall about its pivot.

    For a wall turned by θ about the nominal pivot, the target keeps its place in the wall's
    frame: 0.3 m behind the plane, 0.0684 m below the pivot along the tangent.
    """
    normal, tangent = wall_axes(normal_angle)
    rel = np.subtract(TARGET_POSITION, NOMINAL_WALL_POINT)
    # rel in the nominal frame is (along n0 = x, along t0 = y)
    return np.add(NOMINAL_WALL_POINT, rel[0] * normal + rel[1] * tangent)


@dataclass(frozen=True)
class Task:
    """A scenario: motion reference, force profile after contact and episode length.

    Attributes:
        name: "regulation" or "tracking".
        duration: episode length, s.
        position_amplitude: amplitude of the sinusoid along the wall tangent, m (0 for regulation).
        position_frequency: its frequency, Hz.
        force_amplitude_ratio: amplitude of the force sinusoid as a fraction of the target force.
        force_frequency: its frequency, Hz.
    """

    name: str
    duration: float
    position_amplitude: float = 0.0
    position_frequency: float = 0.0
    force_amplitude_ratio: float = 0.0
    force_frequency: float = 0.0

    @property
    def parameters(self) -> np.ndarray:
        """(amplitude m, frequency Hz, force amplitude ratio, force frequency Hz), for :func:`references_at`."""
        return np.array(
            [self.position_amplitude, self.position_frequency, self.force_amplitude_ratio, self.force_frequency]
        )

    def references(self, t, contact_time, force_phase, force_target, target, normal, tangent):
        """The references of N envs at their control times ``t`` (N,), s.

        Args:
            t: control time (N,), s.
            contact_time: when contact was first sensed (N,), s (any value before).
            force_phase: (N,) bool: contact has been sensed.
            force_target: the episode's target normal force (N,), N.
            target: the motion reference's centre (N, 2), m.
            normal, tangent: the wall's unit normal and tangent (N, 2).

        Returns:
            xd, ẋd, ẍd (N, 2): m, m/s, m/s²; fd, ḟd (N, 2): N, N/s (fd n and ḟd n); and the
            desired normal force fd (N,), N.  The force is zero until contact is sensed.
        """
        return _references(t, contact_time, force_phase, force_target, target, normal, tangent, self.parameters)


@jit
def references_at(
    t, contact_time, force_phase, force_target, target, normal, tangent, task, xd, xd_dot, xd_ddot, fd, fd_dot
):
    """One env's references at control time t (s), written into the (2,) arrays xd … ḟd; returns fd (N).

    ``task`` is :attr:`Task.parameters`.  The motion is the centre ``target`` plus a sinusoid along
    the wall ``tangent``; the force is off until contact (``force_phase``), then the target plus
    a sinusoid from the ``contact_time`` on, along the wall ``normal``.
    """
    wp, wf = 2.0 * math.pi * task[1], 2.0 * math.pi * task[3]
    s, c = math.sin(wp * t), math.cos(wp * t)
    along, speed, accel = task[0] * s, task[0] * wp * c, -task[0] * wp * wp * s
    magnitude = rate = 0.0
    if force_phase:
        phase = wf * (t - contact_time)
        magnitude = force_target * (1.0 + task[2] * math.sin(phase))
        rate = force_target * task[2] * wf * math.cos(phase)
    for k in range(2):
        xd[k] = target[k] + along * tangent[k]
        xd_dot[k] = speed * tangent[k]
        xd_ddot[k] = accel * tangent[k]
        fd[k] = magnitude * normal[k]
        fd_dot[k] = rate * normal[k]
    return magnitude


@jit
def _references(t, contact_time, force_phase, force_target, target, normal, tangent, task):
    n = t.shape[0]
    xd, xd_dot, xd_ddot = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    fd, fd_dot, fd_n = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
    for i in range(n):
        fd_n[i] = references_at(
            t[i],
            contact_time[i],
            force_phase[i],
            force_target[i],
            target[i],
            normal[i],
            tangent[i],
            task,
            xd[i],
            xd_dot[i],
            xd_ddot[i],
            fd[i],
            fd_dot[i],
        )
    return xd, xd_dot, xd_ddot, fd, fd_dot, fd_n


TASKS = {
    # paper §3.2: step to (1.5, 0.886) m, 20 N once in contact, 2 s
    "regulation": Task("regulation", duration=2.0),
    # paper §3.3 / docs/design.md §3: y sinusoid 0.2 m at 0.5 Hz; fd = 20 + 5 sin(2π·1 Hz·(t − tc)), 4 s
    "tracking": Task(
        "tracking",
        duration=4.0,
        position_amplitude=0.2,
        position_frequency=0.5,
        force_amplitude_ratio=0.25,
        force_frequency=1.0,
    ),
}
