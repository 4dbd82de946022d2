"""The one loop that steps a batch of episodes on the env's core to their end.

The batched rollout (:mod:`rcforce_gym.running.rollout`: policies decide from the observations) and the ceiling's
replay (:mod:`rcforce_gym.ceiling.replay`: torque sequences, open loop) both step their batch here, so that they
step, record and score an episode the same way: an env whose episode has ended stays as it ended (its action
ignored, reward 0: the vector env's ``AutoresetMode.DISABLED``) while the others go on.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rcforce_gym.core import ContactForceCore
from rcforce_gym.running.recording import Recorder

#: a step's decision from its index and the latest observations (N, n_obs): the actions (N, n_act), and the raw
#: joint torques (N, 2) N m that replace the actions' (:meth:`ContactForceCore.step`'s ``torques``) or None
Decide = Callable[[int, np.ndarray], tuple[np.ndarray, np.ndarray | None]]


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


@dataclass
class Ends:
    """How each env of a batch ended (N,): its return (the sum of its steps' rewards up to its end) and whether
    it terminated (unsafe or unstable; else it was truncated, or still running after the last step)."""

    returns: np.ndarray
    terminated: np.ndarray


def step_to_end(core: ContactForceCore, steps: int, decide: Decide, recorder: Recorder,
                budget: Budget | None = None) -> Ends:  # fmt: skip
    """Step every env of ``core`` (just reset) until each has ended, at most ``steps`` steps, ``recorder``
    recording every control step.

    Args:
        core: the batch; steps: the most steps (the longest episode's, with one more where a step may be
            shorter).
        decide: each step's actions (and raw torques or None) from its index and the latest observations.
        recorder: the batch's records (its ``frame_skip`` the core's).
        budget: where the time goes (the decisions count as the policies', MuJoCo's out of the core's).
    """
    budget = budget if budget is not None else Budget()
    n = core.num_envs
    done = np.zeros(n, dtype=bool)
    ends = Ends(np.zeros(n), np.zeros(n, dtype=bool))
    on_control_step = recorder.control_step if recorder.frame_skip > 1 else None
    mujoco_before = core.physics.stepping_seconds
    obs = core.observation()
    for t in range(steps):
        t0 = time.perf_counter()
        action, torques = decide(t, obs)
        t1 = time.perf_counter()
        skip = core.needs_reset.copy()  # an ended env stays as it ended
        recorder.begin_step()
        result = core.step(action, skip=skip if skip.any() else None, on_control_step=on_control_step,
                           torques=torques)  # fmt: skip
        t2 = time.perf_counter()
        recorder.end_step(core.records, result.substep_count, running=~done)
        obs = result.observation
        ends.returns += np.where(done, 0.0, result.reward)
        ends.terminated |= result.terminated & ~done
        done |= result.terminated | result.truncated
        t3 = time.perf_counter()
        budget.policies += t1 - t0
        budget.core += t2 - t1
        budget.recording += t3 - t2
        budget.control_steps += int(result.substep_count.sum())
        if done.all():
            break
    mujoco = core.physics.stepping_seconds - mujoco_before
    budget.mujoco += mujoco
    budget.core -= mujoco
    return ends
