"""The classic force controllers beside the paper's: impedance, admittance and hybrid position/force.

Each acts through the same interface as the paper's policies (``residual`` mode with the paper's
full-range v, :data:`rcforce_gym.agents.analytic.ENV_KWARGS`) and reads only the observation, in the
world frame.  With the servo's full force compensation, v sets the position error dynamics
Ka ëp + Kv ėp + Kp ep = −v (ep = xd − x, docs/design.md §2), so each law below is the v that turns
them into the controller's own closed loop.  The gains come from
``python -m rcforce_gym.tuning`` (the parallel controller's objective and grid style; the
grids are in agents/tuning_grids/).

- :class:`Impedance` (Hogan 1985), with force tracking as Seraji & Colbaugh (1997): once a desired
  force is given, the target impedance Md ëp + Bd ėp + K ep = −(fd − f), K = Kd (I − n nᵀ) (n its
  direction, zero stiffness along it: then f → fd exactly); in free motion the servo's position
  loop, as for every other baseline.
- :class:`Admittance`: the force error drives a reference offset Δ through a virtual mass-damper,
  Ma Δ̈ + Ba Δ̇ = fd − f, and the servo tracks xd + Δ: v = Ka Δ̈ + Kv Δ̇ + Kp Δ.
- :class:`Hybrid` (Raibert & Craig 1981): a selection matrix S = n nᵀ from a normal it is *given*
  (the nominal wall's x by default); once the task asks for a force, along S a force PI with
  damping, ẍ = (kf ef + ki ∫ef − kd ẋ)/Ka, and across it position control (before: position
  control everywhere, to reach the wall).  On a wall whose normal is not
  the given one, S mixes force and position control: the contrast the paper draws (§1, §3).
"""

from __future__ import annotations

import numpy as np

from .analytic import AnalyticPolicy

#: Tuned gains: the best of ``python -m rcforce_gym.tuning --policy NAME`` on the regulation
#: scenario (objective overshoot/100 + |ef(tc + 1 s)|/fd, as for the parallel controller; grids in
#: agents/tuning_grids/).  The objective rewards speed without counting effort, so it picks very
#: light targets: Md = 0.22 g, Ma = 0.1 g, both inside their grids (1e-4 … 10 kg, 1e-6 … 10 kg).
#: Kd = Kp and kd = Kv keep the servo's stiffness across the force and its damping along it.
IMPEDANCE_MD, IMPEDANCE_BD, IMPEDANCE_KD = 2.1544e-4, 0.31623, 100.0  # kg, N s/m, N/m: overshoot 0 %, settles in 6 ms
ADMITTANCE_MA, ADMITTANCE_BA = 1.0e-4, 0.17783  # kg, N s/m: overshoot 3.7 %
HYBRID_KF, HYBRID_KI, HYBRID_KD = 0.56234, 1.0e-3, 20.0  # 1, 1/s, N s/m: overshoot 0.01 %


class Impedance(AnalyticPolicy):
    """Impedance control with force tracking (Hogan; Seraji & Colbaugh).

    Args:
        env: the environment (residual mode, ``residual_base="none"``).
        md: target inertia Md, kg.
        bd: target damping Bd, N s/m.
        kd: target stiffness Kd, N/m, across the desired force (and everywhere before contact).
    """

    name = "impedance"

    def __init__(self, env, md: float = IMPEDANCE_MD, bd: float = IMPEDANCE_BD, kd: float = IMPEDANCE_KD):
        super().__init__(env)
        for label, g in (("md", md), ("bd", bd), ("kd", kd)):
            if not (np.isfinite(g) and g > 0):
                raise ValueError(f"Impedance: {label} must be finite and > 0, got {g!r}")
        self.md, self.bd, self.kd = float(md), float(bd), float(kd)

    def v(self, observation):
        o, lead = self._batch(observation)
        g = self._env.position_gains
        ep, ep_dot = self._position_errors(o)
        ef = self._obs(o, "ef_x", "ef_y")
        fd = self._obs(o, "f_des_x", "f_des_y")
        norm = np.linalg.norm(fd, axis=-1, keepdims=True)
        n = np.divide(fd, norm, out=np.zeros_like(fd), where=norm > 0)
        stiffness_ep = self.kd * (ep - n * np.sum(n * ep, axis=-1, keepdims=True))  # K ep, K = Kd (I − n nᵀ)
        target_accel = -(ef + self.bd * ep_dot + stiffness_ep) / self.md  # ëp of the target impedance
        # the target impedance once the task asks for a force; before, the servo's own position loop
        v = (norm > 0) * (-g.ka * target_accel - g.kv * ep_dot - g.kp * ep)
        return v.reshape(lead + (2,))


class Admittance(AnalyticPolicy):
    """Admittance control: the force error drives a reference offset through a virtual mass-damper.

    The offset Δ (m) and its rate are the policy's state, one per env of the batch it acts on,
    integrated once per control period; ``reset()`` (or ``episode_start``) clears them.

    Args:
        env: the environment (residual mode, ``residual_base="none"``).
        ma: virtual mass Ma, kg.
        ba: virtual damping Ba, N s/m.
    """

    name = "admittance"

    def __init__(self, env, ma: float = ADMITTANCE_MA, ba: float = ADMITTANCE_BA):
        super().__init__(env)
        for label, g in (("ma", ma), ("ba", ba)):
            if not (np.isfinite(g) and g > 0):
                raise ValueError(f"Admittance: {label} must be finite and > 0, got {g!r}")
        self.ma, self.ba = float(ma), float(ba)
        self.period = self._env.control_period * self._env.config.frame_skip
        self._offset = self._rate = None

    def reset(self) -> None:
        self._offset = self._rate = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o, _lead = self._batch(observation)
        if self._offset is None or self._offset.shape != (o.shape[0], 2):
            self._offset, self._rate = np.zeros((o.shape[0], 2)), np.zeros((o.shape[0], 2))
        if episode_start is not None:
            starts = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (o.shape[0],))
            self._offset[starts], self._rate[starts] = 0.0, 0.0
        return super().predict(observation, state, episode_start, deterministic)

    def v(self, observation):
        o, lead = self._batch(observation)
        g = self._env.position_gains
        ef = self._obs(o, "ef_x", "ef_y")
        accel = (ef - self.ba * self._rate) / self.ma
        self._rate = self._rate + accel * self.period  # semi-implicit Euler, one control period
        self._offset = self._offset + self._rate * self.period
        v = g.ka * accel + g.kv * self._rate + g.kp * self._offset
        return v.reshape(lead + (2,))


class Hybrid(AnalyticPolicy):
    """Hybrid position/force control (Raibert & Craig) with a selection matrix from a given normal.

    Args:
        env: the environment (residual mode, ``residual_base="none"``).
        kf: proportional force gain (1): N of tip force per N of force error.
        ki: integral force gain (1/s).
        kd: force-direction damping, N s/m.
        normal: the direction it is told the wall's normal is, (x, y) (default: the nominal +x).
    """

    name = "hybrid"

    def __init__(self, env, kf: float = HYBRID_KF, ki: float = HYBRID_KI, kd: float = HYBRID_KD, normal=(1.0, 0.0)):
        super().__init__(env)
        for label, g in (("kf", kf), ("ki", ki), ("kd", kd)):
            if not (np.isfinite(g) and g >= 0):
                raise ValueError(f"Hybrid: {label} must be finite and >= 0, got {g!r}")
        n = np.asarray(normal, dtype=float)
        if n.shape != (2,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0:
            raise ValueError(f"Hybrid: normal must be a nonzero (x, y) direction, got {normal!r}")
        self.kf, self.ki, self.kd = float(kf), float(ki), float(kd)
        self.normal = n / np.linalg.norm(n)
        self.selection = np.outer(self.normal, self.normal)  # S: the force-controlled direction

    def v(self, observation):
        o, lead = self._batch(observation)
        g = self._env.position_gains
        ep, ep_dot = self._position_errors(o)
        xdd_des = self._obs(o, "x_ddot_des", "y_ddot_des")
        xdot = self._obs(o, "x_dot", "y_dot")
        force_accel = (
            self.kf * self._obs(o, "ef_x", "ef_y") + self.ki * self._obs(o, "int_ef_x", "int_ef_y") - self.kd * xdot
        ) / g.ka
        position_accel = xdd_des + (g.kv * ep_dot + g.kp * ep) / g.ka
        # the servo adds v/Ka to the position law's acceleration: along S replace it by the force
        # law's, once the task asks for a force (before contact, position control everywhere)
        force_phase = np.linalg.norm(self._obs(o, "f_des_x", "f_des_y"), axis=-1, keepdims=True) > 0
        v = force_phase * (g.ka * (force_accel - position_accel) @ self.selection)
        return v.reshape(lead + (2,))
