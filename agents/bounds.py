"""Lower bounds on what any policy can reach in an action space: the benchmark's metrics against physics.

A learned agent's error in a bounded action space mixes two things, the space's limit and the
learning's shortfall.  These functions bound the first from below for *every* policy, learned or
analytic, at any decision rate, from the closed-loop model of docs/design.md §2, so that a gap to a
target can be told apart from a failure to learn (``benchmarks/replacement_ceiling.py``).
"""

from __future__ import annotations

import numpy as np

from rcforce_gym import control
from rcforce_gym.observation import OBSERVATION_NAMES
from rcforce_gym.tasks import TARGET_POSITION
from rcforce_gym.vector import ContactForceVectorEnv

from .base import Policy

# the observation entries PushBrake reads (rcforce_gym.env's Observation Space table)
_X, _X_DOT, _EF_X = (OBSERVATION_NAMES.index(name) for name in ("x", "x_dot", "ef_x"))


def any_policy_bound(
    start_x,
    wall_position,
    stiffness,
    force_target,
    v_max: float,
    duration: float,
    contact_level,
    control_period: float = 0.001,
    gains: control.PositionGains = control.PAPER_POSITION_GAINS,
    dt: float = 1e-5,
) -> np.ndarray:
    """Lower bound on the RMS force error (N) of any policy with |v_x| ≤ ``v_max`` (N) on regulation episodes.

    The servo with full reaction compensation makes the tip's normal coordinate obey
    ka ẍ = kp (xd − x) − kv ẋ + v_x (xd = 1.5 m, the wall upright; the wall's force is compensated,
    exactly with a clean sensor, up to the control period's torque hold).  Along any forward stretch
    d(ẋ²/2)/dx ≤ (kp (xd − x) − kv ẋ + v_max) / ka, so at every depth into the wall the tip is no
    faster than under v_x = v_max throughout (the comparison lemma), and it needs at least the full
    push's time to go from the sensed-contact depth to any deeper one.  The metric samples the error
    once per control period from the first sensed contact on, so its j-th sample (j = 0, 1, …) lies
    less than (j + 1) periods after the tip crossed the contact depth, no deeper than the full push
    gets in that time: e_j ≥ fd − Ke p_push((j + 1) T).  And x's response to v is a convolution with
    t e^(−ω t) ≥ 0 (the loop is critically damped), so contact comes no earlier than under full push,
    which bounds the number of samples in the metric's window.  Sensor noise is left out.

    Args:
        start_x: the tip's start along x (m), one per episode (arrays broadcast).
        wall_position, stiffness, force_target: x0 (m), Ke (N/m), fd (N) per episode.
        v_max: the bound on |v_x|, N.
        duration: the episode's length, s.
        contact_level: the sensed force (N) at which contact (and the metric) starts, per episode.
        control_period: the metric's sampling period, s.
        gains: the position loop (ka kg, kv N s/m, kp N/m); it must be critically damped.
        dt: integration step of the full push, s (RK4).

    Returns:
        (N,) RMS lower bounds, N.
    """
    ka, kv, kp = gains.ka, gains.kv, gains.kp
    if not np.isclose(kv * kv, 4.0 * ka * kp):
        raise ValueError(f"any_policy_bound needs a critically damped position loop, got ka={ka}, kv={kv}, kp={kp}")
    if not (np.isfinite(v_max) and v_max > 0):
        raise ValueError(f"v_max must be a finite force > 0 N, got {v_max!r}")
    x0, ke, fd = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (wall_position, stiffness, force_target)))
    x, xdot = np.broadcast_to(np.asarray(start_x, dtype=float), x0.shape).copy(), np.zeros(x0.shape)
    p_contact, p_target = np.asarray(contact_level, dtype=float) / ke, fd / ke
    xd = TARGET_POSITION[0]
    accel = lambda x_, v_: (kp * (xd - x_) - kv * v_ + v_max) / ka
    t = 0.0
    crossed = np.full(x0.shape, np.nan)  # when the full push reaches the contact depth, s
    next_sample = np.full(x0.shape, np.inf)
    squares = np.zeros(x0.shape)
    active = x - x0 < p_target
    while active.any():
        if t > duration:
            raise ValueError("the full-push tip does not reach fd within the episode: no bound from this argument")
        k1x, k1v = xdot, accel(x, xdot)
        k2x, k2v = xdot + 0.5 * dt * k1v, accel(x + 0.5 * dt * k1x, xdot + 0.5 * dt * k1v)
        k3x, k3v = xdot + 0.5 * dt * k2v, accel(x + 0.5 * dt * k2x, xdot + 0.5 * dt * k2v)
        k4x, k4v = xdot + dt * k3v, accel(x + dt * k3x, xdot + dt * k3v)
        x = np.where(active, x + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x), x)
        xdot = np.where(active, xdot + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v), xdot)
        t += dt
        depth = x - x0
        # the crossing time rounded up and the samples taken at or after their time: both err deeper
        newly = np.isnan(crossed) & (depth >= p_contact)
        crossed[newly], next_sample[newly] = t, t + control_period
        due = active & (t >= next_sample)
        squares += np.where(due, np.maximum(fd - ke * depth, 0.0) ** 2, 0.0)
        next_sample = np.where(due, next_sample + control_period, next_sample)
        active = depth < p_target
    samples = np.ceil((duration - crossed) / control_period) + 1.0  # at most this many in the window
    return np.sqrt(squares / samples)


def regulation_walls(randomize, seeds) -> dict[str, np.ndarray]:
    """Each regulation episode's start x (m), x0 (m), Ke (N/m), fd (N) and sensed-contact level (N),
    as the evaluation's batched rollout draws them for ``seeds`` (one episode per seed)."""
    envs = ContactForceVectorEnv(len(seeds), task="regulation", randomize=randomize)
    obs, _ = envs.reset(seed=[int(s) for s in seeds])
    p, ep = envs.core.params, envs.core.ep
    walls = {
        "start_x": obs[:, _X].astype(float),
        "wall_position": p["wall_position"].copy(),
        "stiffness": p["wall_stiffness"].copy(),
        "force_target": p["force_target"].copy(),
        "contact_level": ep["contact_level"].copy(),
    }
    envs.close()
    return walls


class PushBrake(Policy):
    """The bound's extremal made causal, an oracle that knows the wall: how close a policy can come.

    Residual mode with ``residual_base="position"`` (v = s a, s = ``v_max``): full push v_x = +s
    until the tip is ``switch_depth`` into the wall, full brake v_x = −s until it stops, then a PI
    force law around the force-holding command, v_x = −kp (xd − x0 − fd/Ke) + kf ef + ki ∫ef (fd and
    ef from the observation; x0, Ke and fd given: it is told the wall).  v_y = 0 (the position loop
    holds the tangential reference).  On the nominal wall with ``switch_depth`` 45 mm it reaches
    1.35 N, 6 % above :func:`any_policy_bound`'s 1.28 N, where RC's law clipped to the same space
    stays at 1.94 N or more.

    Args:
        wall_position, stiffness, force_target: the wall's x0 (m), Ke (N/m) and fd (N).
        switch_depth: depth into the wall (m) at which the push turns into the brake.
        v_max: the residual scale s, N (the env's ``residual_scale``).
        kf, ki: the holding law's gains, 1 and 1/s.
        period: the time between its decisions (s): the env's control period times its frame skip.
    """

    action_mode = "residual"

    def __init__(
        self,
        wall_position: float = 1.2,
        stiffness: float = 150.0,
        force_target: float = 20.0,
        switch_depth: float = 0.045,
        v_max: float = 100.0,
        kf: float = 50.0,
        ki: float = 30.0,
        period: float = 0.001,
    ):
        for name, value in (
            ("stiffness", stiffness),
            ("force_target", force_target),
            ("switch_depth", switch_depth),
            ("v_max", v_max),
            ("period", period),
        ):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"PushBrake: {name} must be finite and > 0, got {value!r}")
        self.x0, self.ke, self.fd = float(wall_position), float(stiffness), float(force_target)
        self.switch, self.v_max, self.kf, self.ki = float(switch_depth), float(v_max), float(kf), float(ki)
        self.period = float(period)
        g = control.PositionGains()
        self.v_hold = -g.kp * (TARGET_POSITION[0] - self.x0 - self.fd / self.ke)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        n = o.shape[0]
        if state is None:
            state = (np.zeros(n, dtype=np.int64), np.zeros(n))  # phase (0 push, 1 brake, 2 hold), ∫ef (N s)
        phase, integral = state[0].copy(), state[1].copy()
        if episode_start is not None:  # an env that starts an episode starts pushing again
            start = np.broadcast_to(np.asarray(episode_start, dtype=bool), (n,))
            phase[start], integral[start] = 0, 0.0
        depth, speed, ef = o[:, _X] - self.x0, o[:, _X_DOT], o[:, _EF_X]
        phase[(phase == 0) & (depth >= self.switch)] = 1
        phase[(phase == 1) & (speed <= 0.0)] = 2
        integral = np.where(phase == 2, integral + ef * self.period, integral)
        hold = self.v_hold + self.kf * ef + self.ki * integral
        v = np.where(phase == 0, self.v_max, np.where(phase == 1, -self.v_max, hold))
        action = np.zeros((n, 2), dtype=np.float32)
        action[:, 0] = np.clip(v / self.v_max, -1.0, 1.0)
        return (action if np.ndim(observation) == 2 else action[0]), (phase, integral)
