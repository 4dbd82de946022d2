"""Closed-form kinematics of the planar two-link arm (link lengths in m, angles in rad): the tip's Jacobian J(q),
J̇ q̇ and the inverse kinematics of the start pose.  MuJoCo does not batch these; tests hold them to its own
``mj_jacSite`` and ``mj_jacDot`` within 1e-9 after every step (tests/test_physics.py)."""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit

#: Link lengths (m), docs/design.md §1; for the inverse kinematics of the start pose.
LINK_LENGTHS = (1.0, 1.0)


@jit
def tip_jacobian_at(q1, q2, qdot1, qdot2, l1, l2):
    """One arm's J (as j00, j01, j10, j11, m/rad) and J̇ q̇ (as jd0, jd1, m/s²) at (q, q̇).

    With θ = (q1, q1 + q2) the link angles and r_i = l_i (cos θ_i, sin θ_i) the link vectors,
    column j of J is ẑ × (r_j + … + r_2), and J̇ q̇ = −Σ_i ω_i² r_i with ω = (q̇1, q̇1 + q̇2).
    """
    t2 = q1 + q2
    x1, y1 = l1 * math.cos(q1), l1 * math.sin(q1)
    x2, y2 = l2 * math.cos(t2), l2 * math.sin(t2)
    w1, w2 = qdot1 * qdot1, (qdot1 + qdot2) * (qdot1 + qdot2)
    return -(y1 + y2), -y2, x1 + x2, x2, -(x1 * w1 + x2 * w2), -(y1 * w1 + y2 * w2)


@jit
def arm_jacobians(q, qdot, l1, l2):
    """J(q) (N, 2, 2), m/rad, and J̇ q̇ (N, 2), m/s², of N arms: q, q̇ (N, 2); link lengths l1, l2, m."""
    n = q.shape[0]
    jac = np.empty((n, 2, 2))
    jdq = np.empty((n, 2))
    for i in range(n):
        jac[i, 0, 0], jac[i, 0, 1], jac[i, 1, 0], jac[i, 1, 1], jdq[i, 0], jdq[i, 1] = tip_jacobian_at(
            q[i, 0], q[i, 1], qdot[i, 0], qdot[i, 1], l1, l2
        )
    return jac, jdq


def _batched(a) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=float).reshape(-1, 2))


def jacobian(q, link_lengths=(1.0, 1.0)) -> np.ndarray:
    """Tip Jacobian J(q) (…, 2, 2) of the planar two-link arm, m/rad: ẋ = J q̇."""
    q = np.asarray(q, dtype=float)
    return arm_jacobians(_batched(q), np.zeros((q.size // 2, 2)), *link_lengths)[0].reshape(q.shape + (2,))


def jacobian_dot_qdot(q, qdot, link_lengths=(1.0, 1.0)) -> np.ndarray:
    """J̇ q̇ (…, 2), m/s²: the tip's acceleration at zero joint acceleration (centripetal terms)."""
    q = np.asarray(q, dtype=float)
    return arm_jacobians(_batched(q), _batched(qdot), *link_lengths)[1].reshape(q.shape)


def inverse_kinematics(tip) -> np.ndarray:
    """Joint angles (…, 2), rad, that put the tip at ``tip`` (…, 2), m; elbow-down branch (q2 > 0)."""
    l1, l2 = LINK_LENGTHS
    tip = np.asarray(tip, dtype=float)
    x, y = tip[..., 0], tip[..., 1]
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if np.any(np.abs(c2) >= 1.0):
        raise ValueError(f"tip position {tip.tolist()} m is outside the arm's reach ({abs(l1 - l2)}, {l1 + l2}) m")
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.stack([q1, q2], axis=-1)
