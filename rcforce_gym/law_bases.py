"""The classic force laws a torque correction runs on (``torque_base="hybrid"``, ``"impedance"``), as pure
per-env functions of one observation, compiled for the kernels.

Each is the v (N) of eq. 7 that its baseline (:class:`rcforce_gym.agents.classic.Hybrid`,
:class:`rcforce_gym.agents.classic.Impedance`) computes from the same float32 observation, with the same
floating-point operations in the same order, and then sends through the paper's full-range interface
(``residual_base="none"``: the action ``v_to_action(v)``, clipped to [−1, 1], mapped back by ``action_to_v``):
:func:`sent_v_at` does that round trip, so that the correction's zero action is the baseline's row bit for bit
(tests/test_law_bases.py).  Units: forces N, positions m, velocities m/s, accelerations m/s², the position gains
Ka (kg), Kv (N s/m), Kp (N/m) of docs/design.md §2.
"""

from __future__ import annotations

import math

from numpy import float64 as f64

from . import actions
from ._jit import jit, stage
from .observation import (
    OBS_EF,
    OBS_F_DES,
    OBS_INT_EF,
    OBS_X,
    OBS_X_DDOT_DES,
    OBS_X_DES,
    OBS_X_DOT,
    OBS_X_DOT_DES,
)


@jit
def hybrid_v_at(ep0, ep1, ep_dot0, ep_dot1, xdd0, xdd1, xdot0, xdot1, ef0, ef1, int0, int1, fd0, fd1, kf, ki, kd,
                n0, n1, ka, kv, kp):  # fmt: skip
    """Hybrid position/force control's v (Raibert & Craig, as the baseline): along the told normal (n0, n1) a force
    PI with damping, ẍ = (kf ef + ki ∫ef − kd ẋ)/Ka, in place of the position law's acceleration ẍd + (Kv ėp +
    Kp ep)/Ka, once the task asks for a force (fd ≠ 0); before, 0 (position control).  ep = xd − x (m), its rate
    (m/s), ẍd (m/s²), ẋ (m/s), ef = fd − f (N), ∫ef (N s), fd (N); kf (1), ki (1/s), kd (N s/m)."""
    phase = math.sqrt(fd0 * fd0 + fd1 * fd1) > 0.0
    fa0 = (kf * ef0 + ki * int0 - kd * xdot0) / ka
    fa1 = (kf * ef1 + ki * int1 - kd * xdot1) / ka
    pa0 = xdd0 + (kv * ep_dot0 + kp * ep0) / ka
    pa1 = xdd1 + (kv * ep_dot1 + kp * ep1) / ka
    w0, w1 = ka * (fa0 - pa0), ka * (fa1 - pa1)
    # w S, S = n nᵀ (the baseline's matrix product; exact for the told normal +x, whatever the summation order)
    s00, s01, s11 = n0 * n0, n0 * n1, n1 * n1
    v0, v1 = 0.0 + w0 * s00 + w1 * s01, 0.0 + w0 * s01 + w1 * s11  # a sum from +0, as a matrix product's
    if not phase:  # the baseline's False × v: a zero with v's sign
        return 0.0 * v0, 0.0 * v1
    return v0, v1


@jit
def impedance_v_at(ep0, ep1, ep_dot0, ep_dot1, ef0, ef1, fd0, fd1, md, bd, kd, ka, kv, kp):
    """Impedance control's v with force tracking (Hogan; Seraji & Colbaugh, as the baseline): the target impedance
    Md ëp + Bd ėp + K ep = −(fd − f), K = Kd (I − n nᵀ), n = fd/‖fd‖, once the task asks for a force; before, 0.
    md (kg), bd (N s/m), kd (N/m); the other arguments as :func:`hybrid_v_at`'s."""
    norm = math.sqrt(fd0 * fd0 + fd1 * fd1)
    phase = norm > 0.0
    n0, n1 = (fd0 / norm, fd1 / norm) if phase else (0.0, 0.0)  # the baseline's n: 0 where ‖fd‖ is
    along = n0 * ep0 + n1 * ep1
    k0, k1 = kd * (ep0 - n0 * along), kd * (ep1 - n1 * along)
    ta0 = -(ef0 + bd * ep_dot0 + k0) / md
    ta1 = -(ef1 + bd * ep_dot1 + k1) / md
    v0, v1 = -ka * ta0 - kv * ep_dot0 - kp * ep0, -ka * ta1 - kv * ep_dot1 - kp * ep1
    if not phase:  # the baseline's (‖fd‖ > 0) × v
        return 0.0 * v0, 0.0 * v1
    return v0, v1


#: the fraction of a joint's rated speed that a classic law's correction may not push a joint past (nor further past,
#: where the law itself goes): the tuned laws approach within 1 % of the rated speed (hybrid: 2.59 of 2.62 rad/s on
#: the development split), where a torque that speeds a joint ends the episode at the arm's safety stop; the margin is
#: for the plant the servo's model does not know (a payload, the links' masses, friction)
CORRECTION_SPEED = 0.97


@stage
def correction_authority_at(x, e, r, m00, m01, m11, b0, b1, j00, j01, j10, j11, t0, t1, period):
    """The fraction g (0–1) of the torque correction (``r.torque_command``, N m) that a classic law's servo torques
    (t0, t1, N m) take: 0 before the sensed contact (``e.force_phase``: on the approach, where the tuned law already
    runs within 1 % of the rated speed, a causal correction knows nothing of the wall the law does not), else the
    largest g ≤ 1 under which no joint's speed, predicted on the servo's model (inertia m.., bias b0, b1 N m,
    Jacobian j.., the sensed force) one control period (``period``, s) on with the correction's impulse as the
    rate-limited drive applies it and takes it back (``e.rate_step`` N m a period, as ``rated_authority``'s ramp),
    passes ``CORRECTION_SPEED`` of its rated speed, or, where the law alone passes it, the law's own: the correction
    may always slow a joint, never speed one beyond that."""
    if not e.force_phase:
        return 0.0
    det = m00 * m11 - m01 * m01
    h0 = t0 - b0 - (j00 * x.sensed[0] + j10 * x.sensed[1])
    h1 = t1 - b1 - (j01 * x.sensed[0] + j11 * x.sensed[1])
    # the correction's impulse per joint (N m s): one period at it, then the drive's ramp back at its rate limit
    p0 = r.torque_command[0] * period * (1.0 + 0.5 * abs(r.torque_command[0]) / e.rate_step)
    p1 = r.torque_command[1] * period * (1.0 + 0.5 * abs(r.torque_command[1]) / e.rate_step)
    g = 1.0
    for k in range(2):
        if k == 0:
            base = x.qdot[0] + period * (m11 * h0 - m01 * h1) / det
            step = (m11 * p0 - m01 * p1) / det
        else:
            base = x.qdot[1] + period * (m00 * h1 - m01 * h0) / det
            step = (m00 * p1 - m01 * p0) / det
        bound = max(CORRECTION_SPEED * e.rated_speed[k], abs(base))
        if step > 0.0:
            g = min(g, (bound - base) / step)
        elif step < 0.0:
            g = min(g, (bound + base) / -step)
    return max(g, 0.0)


@jit
def sent_v_at(v):
    """v (N) as the paper's full-range interface delivers it (the baselines' action map and back, a NaN as 0), and
    whether the action clipped (|v| above 3e4 N)."""
    a = actions.v_to_action_at(v)
    if math.isnan(a):  # a NaN v: the baselines send 0 (AnalyticPolicy.predict's nan_to_num)
        a = 0.0
    clipped = a > 1.0 or a < -1.0
    return actions.action_to_v_at(min(max(a, -1.0), 1.0)), clipped


@stage
def classic_base_at(x, e, r, hybrid, ka, kv, kp):
    """The hybrid (``hybrid``) or impedance baseline's v (N) into ``r.v_law``, from the observation the agent receives
    (float32, as the baseline reads it) and the law's gains (``e.gains``), sent through the paper's full-range
    interface as the baseline sends it (:mod:`rcforce_gym.law_bases`); returns whether that action clipped."""
    o = x.obs  # float32: each entry widened first (numba's float() of a float32 stays a float32)
    ep0, ep1 = f64(o[OBS_X_DES]) - f64(o[OBS_X]), f64(o[OBS_X_DES + 1]) - f64(o[OBS_X + 1])
    ed0 = f64(o[OBS_X_DOT_DES]) - f64(o[OBS_X_DOT])
    ed1 = f64(o[OBS_X_DOT_DES + 1]) - f64(o[OBS_X_DOT + 1])
    fd0, fd1 = f64(o[OBS_F_DES]), f64(o[OBS_F_DES + 1])
    ef0, ef1 = f64(o[OBS_EF]), f64(o[OBS_EF + 1])
    if hybrid:  # the normal it is told: the nominal wall's +x (the baseline's default)
        v0, v1 = hybrid_v_at(ep0, ep1, ed0, ed1, f64(o[OBS_X_DDOT_DES]), f64(o[OBS_X_DDOT_DES + 1]),
                                       f64(o[OBS_X_DOT]), f64(o[OBS_X_DOT + 1]), ef0, ef1, f64(o[OBS_INT_EF]),
                                       f64(o[OBS_INT_EF + 1]), fd0, fd1, e.gains[0], e.gains[1], e.gains[2], 1.0,
                                       0.0, ka, kv, kp)  # fmt: skip
    else:
        v0, v1 = impedance_v_at(ep0, ep1, ed0, ed1, ef0, ef1, fd0, fd1, e.gains[0], e.gains[1], e.gains[2],
                                          ka, kv, kp)  # fmt: skip
    s0, c0 = sent_v_at(v0)
    s1, c1 = sent_v_at(v1)
    r.v_law[0], r.v_law[1] = s0, s1
    return c0 or c1
