"""The paper's control laws as small pure numpy functions (design.md §2).

Every function broadcasts over leading batch dimensions: task-space vectors have shape
(..., 2), matrices (..., 2, 2), gains are scalars or arrays that broadcast against them.
Units: positions m, velocities m/s, forces N, torques N m, time s.

Inverse-dynamics position loop (paper eqs. 2–5):

    a = ẍd + Ka⁻¹ (Kv (ẋd − ẋ) + Kp (xd − x))
    α = J⁻¹ (a − J̇ q̇)
    τ = M α + C q̇ + G + Jᵀ h

Partial reaction compensation in the form consistent for any Ka (design.md §2):

    h = f + Λ Ka⁻¹ v,   Λ = (J M⁻¹ Jᵀ)⁻¹   ⇒   Ka ëp + Kv ėp + Kp ep = −v
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PositionGains:
    """Gains of the inverse-dynamics position loop, Ka = ka I, Kv = kv I, Kp = kp I.

    Defaults (design.md §2): critically damped at 10 rad/s, "tuned for satisfactory free motion".
    """

    ka: float = 1.0  #: kg
    kv: float = 20.0  #: N s/m
    kp: float = 100.0  #: N/m


#: The paper's reaction-compensation gains (§3.2): kfp (1), kfv (s), kfi (1/s).
PAPER_KFP, PAPER_KFV, PAPER_KFI = 1000.0, 5.0, 6000.0
#: Force (N) at which the force-damping switch σ reaches 1 − 1/e (see :func:`contact_switch`).
SWITCH_FORCE = 0.5


def task_space_acceleration(x_des, xdot_des, xddot_des, x, xdot, gains: PositionGains = PositionGains()):
    """Commanded tip acceleration a (m/s²) of paper eq. 4."""
    ep = np.asarray(x_des) - x
    ep_dot = np.asarray(xdot_des) - xdot
    return xddot_des + (gains.kv * ep_dot + gains.kp * ep) / gains.ka


def inverse_2x2(matrix):
    """Inverse of (..., 2, 2) matrices by the adjugate: exact and much cheaper than np.linalg for 2x2."""
    m = np.asarray(matrix, dtype=float)
    adj = np.empty_like(m)
    adj[..., 0, 0], adj[..., 1, 1] = m[..., 1, 1], m[..., 0, 0]
    adj[..., 0, 1], adj[..., 1, 0] = -m[..., 0, 1], -m[..., 1, 0]
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    return adj / det[..., None, None]


def operational_inertia(mass_matrix, jacobian):
    """Λ = (J M⁻¹ Jᵀ)⁻¹ (kg), the tip's apparent inertia."""
    return inverse_2x2(jacobian @ inverse_2x2(mass_matrix) @ np.swapaxes(jacobian, -1, -2))


def compensation_force(sensed_force, v, mass_matrix, jacobian, gains: PositionGains = PositionGains()):
    """h = f + Λ Ka⁻¹ v (N): the part of the sensed force the loop compensates, shifted by v.

    v = 0 gives full compensation (h = f, an infinitely stiff arm); any v turns eq. 6 into
    Ka ëp + Kv ėp + Kp ep = −v.
    """
    lam = operational_inertia(mass_matrix, jacobian)
    return sensed_force + (lam @ (np.asarray(v)[..., None] / gains.ka))[..., 0]


def inverse_dynamics_torque(mass_matrix, bias_torques, jacobian, jdot_qdot, accel, h):
    """τ = M J⁻¹ (a − J̇ q̇) + C q̇ + G + Jᵀ h (N m), paper eqs. 2 and 5."""
    alpha = inverse_2x2(jacobian) @ (accel - jdot_qdot)[..., None]
    return (
        (mass_matrix @ alpha)[..., 0]
        + bias_torques
        + (np.swapaxes(jacobian, -1, -2) @ np.asarray(h)[..., None])[..., 0]
    )


def contact_switch(sensed_force, switch_force: float = SWITCH_FORCE):
    """σ ∈ [0, 1) per direction: 1 − exp(−(f/f_s)²), smooth, ≈ 0 in free motion, ≈ 1 in contact.

    With f_s = 0.5 N, σ > 0.999 from 1.3 N on; the free direction (no force) keeps σ = 0 and so
    pure position control (paper §2.2: "(almost) zero ... when there is no force error").
    """
    return 1.0 - np.exp(-np.square(np.asarray(sensed_force) / switch_force))


def reaction_compensation_v(force_error, force_error_integral, fdot_des, xdot, sigma, kfp, kfv, kfi, stiffness_estimate):
    """v = Kfp ef + Kfv σ (ḟd − K̂e ẋ) + Kfi ∫ef (N), paper eq. 8 with the switch σ.

    Gains: kfp (1), kfv (s), kfi (1/s); stiffness_estimate K̂e (N/m), the same in every direction
    (the law does not know the wall's direction; σ confines the damping to the loaded one).
    """
    kfp, kfv, kfi = (np.asarray(g, dtype=float)[..., None] for g in (kfp, kfv, kfi))
    khat = np.asarray(stiffness_estimate, dtype=float)[..., None]
    return kfp * force_error + kfv * sigma * (fdot_des - khat * xdot) + kfi * force_error_integral


def parallel_v(force_error, force_error_integral, cf, ci, gains: PositionGains = PositionGains()):
    """v = Kp (CF ef + CI ∫ef) (N): Chiaverini–Sciavicco's PI force action in this loop.

    It is the parallel scheme's shift of the position reference by CF ef + CI ∫ef (m), expressed
    as the input of eq. 7.  CF in m/N, CI in m/(N s).
    """
    cf, ci = (np.asarray(g, dtype=float)[..., None] for g in (cf, ci))
    return gains.kp * (cf * force_error + ci * force_error_integral)


def max_stable_kfi(kfp, kfv, stiffness, gains: PositionGains = PositionGains()):
    """The largest kfi (1/s) for which the third-order force dynamics are stable (design.md §2).

    ka s³ + (kv + ke kfv) s² + (kp + ke kfp) s + ke kfi  is Hurwitz  ⇔
    kfi < (kv + ke kfv)(kp + ke kfp) / (ka ke)      (with kfi, kfv, kfp ≥ 0, ke > 0).
    """
    return (gains.kv + stiffness * kfv) * (gains.kp + stiffness * kfp) / (gains.ka * stiffness)


def force_dynamics_poles(kfp, kfv, kfi, stiffness, gains: PositionGains = PositionGains()):
    """Roots (1/s) of ka s³ + (kv + ke kfv) s² + (kp + ke kfp) s + ke kfi."""
    return np.roots([gains.ka, gains.kv + stiffness * kfv, gains.kp + stiffness * kfp, stiffness * kfi])
