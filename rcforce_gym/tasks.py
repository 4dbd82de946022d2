"""Task logic: the scenarios of design.md §3 as references xd, ẋd, ẍd, fd, ḟd.

References are functions of the control time t (s) and the contact time tc (s, None before the
force phase starts).  Forces are 2-vectors in N along (x, y); the wall normal is +x, so the
desired force the end effector exerts on the wall is (fd, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Start of the tip (m) in every scenario (paper §3.2).
START_POSITION = (1.0, 1.0)
#: Desired tip position (m) of the regulation scenario, also the tracking scenario's mean.
TARGET_POSITION = (1.5, 0.886)


@dataclass(frozen=True)
class Task:
    """A scenario: motion reference, force profile after contact and episode length.

    Attributes:
        name: "regulation" or "tracking".
        duration: episode length, s.
        position_amplitude: amplitude of the sinusoid in y, m (0 for regulation).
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

    def motion_reference(self, t: float, target=TARGET_POSITION):
        """(xd, ẋd, ẍd) at time t: m, m/s, m/s²."""
        w = 2.0 * np.pi * self.position_frequency
        a = self.position_amplitude
        xd = np.array([target[0], target[1] + a * np.sin(w * t)])
        xd_dot = np.array([0.0, a * w * np.cos(w * t)])
        xd_ddot = np.array([0.0, -a * w * w * np.sin(w * t)])
        return xd, xd_dot, xd_ddot

    def force_reference(self, t: float, contact_time: float | None, force_target: float):
        """(fd, ḟd) at time t: N, N/s; zero until contact is sensed (paper §3.1)."""
        if contact_time is None:
            return np.zeros(2), np.zeros(2)
        w = 2.0 * np.pi * self.force_frequency
        amp = self.force_amplitude_ratio * force_target
        s = t - contact_time
        return (
            np.array([force_target + amp * np.sin(w * s), 0.0]),
            np.array([amp * w * np.cos(w * s), 0.0]),
        )


TASKS = {
    # paper §3.2: step to (1.5, 0.886) m, 20 N once in contact, 2 s
    "regulation": Task("regulation", duration=2.0),
    # paper §3.3 / design.md §3: y sinusoid 0.2 m at 0.5 Hz; fd = 20 + 5 sin(2π·1 Hz·(t − tc)), 4 s
    "tracking": Task(
        "tracking",
        duration=4.0,
        position_amplitude=0.2,
        position_frequency=0.5,
        force_amplitude_ratio=0.25,
        force_frequency=1.0,
    ),
}
