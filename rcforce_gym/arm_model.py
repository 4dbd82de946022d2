"""Closed-form rigid-body dynamics of the planar two-link arm, for a servo's own model of the arm.

The rated benchmark's plant carries per-episode link parameters (:meth:`.physics.ArmWallPhysics.set_links`)
while the servo keeps the nominal ones (:func:`lumped_links` with its defaults).  MuJoCo's M and
bias are those of the plant; :func:`arm_dynamics_at` gives them for any :class:`LinkInertia`,
and equals MuJoCo's for the plant's own links (tests/test_plant.py holds them to 1e-10).
"""

from __future__ import annotations

import functools
import math
from importlib import resources
from typing import NamedTuple

import mujoco
import numpy as np

from ._jit import jit

#: the packaged MJCF of the arm and the wall (rcforce_gym/assets)
MODEL_FILE = "two_link_wall.xml"
#: Gravity (m/s²) along −y: the MJCF's option gravity (tests/test_plant.py holds them equal).
GRAVITY = 9.81


class LinkInertia(NamedTuple):
    """Mass properties of the two links (floats, or (n,) arrays: one value per simulation).

    Attributes:
        m1, m2: link masses, kg.
        c1, c2: distance of each link's centre of mass from its joint, along the link, m.
        I1, I2: each link's moment of inertia about its centre of mass, about z (the joint axis), kg m².
    """

    m1: float
    c1: float
    I1: float
    m2: float
    c2: float
    I2: float


def model_path() -> str:
    """Path of the packaged MJCF file."""
    return str(resources.files("rcforce_gym") / "assets" / MODEL_FILE)


@functools.lru_cache(maxsize=1)
def _mjcf_links() -> tuple[LinkInertia, float]:
    """The MJCF's link mass properties and the tip's offset along link 2 (m), read from the model once."""
    model = mujoco.MjModel.from_xml_path(model_path())
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in ("link1", "link2")]
    props = [(model.body_mass[b], model.body_ipos[b, 0], model.body_inertia[b, 2]) for b in bodies]
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    return LinkInertia(*map(float, props[0] + props[1])), float(model.site_pos[tip, 0])


def lumped_links(mass_scale: float = 1.0, tip_mass: float = 0.0) -> LinkInertia:
    """The MJCF's links with both scaled in mass and a point mass rigidly at link 2's tip.

    Both links' masses and inertias are multiplied by ``mass_scale`` (a manufacturing or cable-dress
    error); the point mass ``tip_mass`` (kg, a payload or tool) at the tip moves link 2's centre of mass
    to c2 = (m2 c + mₜ l2) / (m2 + mₜ) and, by the parallel-axis theorem, its inertia about that point
    to I2 + m2 (c − c2)² + mₜ (l2 − c2)².  ``lumped_links()`` is the nominal arm, the MJCF's values.
    """
    mass_scale, tip_mass = float(mass_scale), float(tip_mass)
    if not (math.isfinite(mass_scale) and mass_scale > 0.0):
        raise ValueError(f"mass_scale must be finite and > 0, got {mass_scale}")
    if not (math.isfinite(tip_mass) and tip_mass >= 0.0):
        raise ValueError(f"tip_mass must be finite and >= 0 kg, got {tip_mass}")
    (m1, c1, i1, m2, c, i2), l2 = _mjcf_links()
    m1, i1, m2, i2 = mass_scale * m1, mass_scale * i1, mass_scale * m2, mass_scale * i2
    mass = m2 + tip_mass
    c2 = (m2 * c + tip_mass * l2) / mass
    return LinkInertia(m1, c1, i1, mass, c2, i2 + m2 * (c - c2) ** 2 + tip_mass * (l2 - c2) ** 2)


@jit
def arm_dynamics_at(q1, q2, qd1, qd2, m1, c1, I1, m2, c2, I2, l1, gravity):
    """One arm's M(q) (as m00, m01, m11, kg m²) and bias C(q, q̇) q̇ + G(q) (as b0, b1, N m).

    The arm moves in the x-y plane with gravity g (m/s²) along −y; q1 (rad) is link 1's angle from +x,
    q2 link 2's relative to link 1, q̇ in rad/s (the MJCF's conventions).  Link i has mass m_i (kg), its
    centre of mass c_i (m) along the link from its joint, inertia I_i (kg m²) about that point about z;
    link 1 is l1 (m) long.  With h = m2 l1 c2 sin q2:

        m00 = I1 + m1 c1² + I2 + m2 (l1² + c2² + 2 l1 c2 cos q2)
        m01 = I2 + m2 (c2² + l1 c2 cos q2)
        m11 = I2 + m2 c2²
        b0  = −h (2 q̇1 q̇2 + q̇2²) + (m1 c1 + m2 l1) g cos q1 + m2 c2 g cos(q1 + q2)
        b1  =  h q̇1² + m2 c2 g cos(q1 + q2)
    """
    cos2 = math.cos(q2)
    h = m2 * l1 * c2 * math.sin(q2)
    m11 = I2 + m2 * c2 * c2
    m01 = m11 + m2 * l1 * c2 * cos2
    m00 = I1 + m1 * c1 * c1 + m11 + m2 * l1 * (l1 + 2.0 * c2 * cos2)
    g2 = m2 * c2 * gravity * math.cos(q1 + q2)
    b0 = -h * (2.0 * qd1 * qd2 + qd2 * qd2) + (m1 * c1 + m2 * l1) * gravity * math.cos(q1) + g2
    b1 = h * qd1 * qd1 + g2
    return m00, m01, m11, b0, b1


@jit
def _arm_dynamics(q, qdot, links, l1, gravity):
    n = q.shape[0]
    mass = np.empty((n, 2, 2))
    bias = np.empty((n, 2))
    for i in range(n):
        p = links[i]
        m00, m01, m11, bias[i, 0], bias[i, 1] = arm_dynamics_at(
            q[i, 0], q[i, 1], qdot[i, 0], qdot[i, 1], p[0], p[1], p[2], p[3], p[4], p[5], l1, gravity
        )
        mass[i, 0, 0], mass[i, 0, 1], mass[i, 1, 0], mass[i, 1, 1] = m00, m01, m01, m11
    return mass, bias


def arm_dynamics(q, qdot, links: LinkInertia, l1: float = 1.0, gravity: float = GRAVITY):
    """M(q) (N, 2, 2), kg m², and C(q, q̇) q̇ + G(q) (N, 2), N m, of N arms (:func:`arm_dynamics_at`).

    Args:
        q: joint angles (N, 2), rad.
        qdot: joint rates (N, 2), rad/s.
        links: the links' mass properties, floats or (N,) arrays.
        l1: length of link 1, m.
        gravity: g along −y, m/s².
    """
    q = np.ascontiguousarray(np.asarray(q, dtype=float).reshape(-1, 2))
    qdot = np.ascontiguousarray(np.asarray(qdot, dtype=float).reshape(-1, 2))
    params = np.stack([np.broadcast_to(np.asarray(v, dtype=float), (q.shape[0],)) for v in links], axis=-1)
    return _arm_dynamics(q, qdot, np.ascontiguousarray(params), float(l1), float(gravity))
