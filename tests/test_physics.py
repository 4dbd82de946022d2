"""Physics queries against the closed-form two-link rod model, and the wall spring."""

import mujoco
import numpy as np
import pytest

from rcforce_gym.physics import ArmWallPhysics

L1 = L2 = 1.0
M1 = M2 = 1.0
LC = 0.5
I_ROD = 1.0 / 12.0
G = 9.81


def closed_form(q, qd):
    """M(q), C(q, q̇)q̇ + G(q) and J(q) of two uniform rods (design.md §1)."""
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m11 = M1 * LC**2 + I_ROD + M2 * (L1**2 + LC**2 + 2 * L1 * LC * c2) + I_ROD
    m12 = M2 * (LC**2 + L1 * LC * c2) + I_ROD
    m22 = M2 * LC**2 + I_ROD
    h = M2 * L1 * LC * s2
    coriolis = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    g1 = (M1 * LC + M2 * L1) * G * np.cos(q[0]) + M2 * LC * G * np.cos(q[0] + q[1])
    g2 = M2 * LC * G * np.cos(q[0] + q[1])
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s12, c12 = np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    jac = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    jdot_qdot = np.array(
        [
            -L1 * c1 * qd[0] ** 2 - L2 * c12 * (qd[0] + qd[1]) ** 2,
            -L1 * s1 * qd[0] ** 2 - L2 * s12 * (qd[0] + qd[1]) ** 2,
        ]
    )
    return np.array([[m11, m12], [m12, m22]]), coriolis + np.array([g1, g2]), jac, jdot_qdot


def test_dynamics_match_closed_form_at_random_states():
    p = ArmWallPhysics(wall_position=1.2)
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 50:
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-5, 5, 2)
        tip_x = L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1])
        if tip_x > 1.2:  # keep the wall spring out of it: it is not part of M, C or G
            continue
        p.set_state(q, qd)
        mass, bias, jac, jdq = closed_form(q, qd)
        np.testing.assert_allclose(p.mass_matrix(), mass, atol=1e-9, rtol=0)
        np.testing.assert_allclose(p.bias_torques(), bias, atol=1e-9, rtol=0)
        np.testing.assert_allclose(p.jacobian(), jac, atol=1e-9, rtol=0)
        np.testing.assert_allclose(p.jacobian_dot_qdot(), jdq, atol=1e-9, rtol=0)
        np.testing.assert_allclose(p.tip_velocity(), jac @ qd, atol=1e-9, rtol=0)
        checked += 1


def _pose_for_tip(x, y):
    c2 = (x * x + y * y - 2.0) / 2.0
    q2 = np.arccos(c2)
    return np.array([np.arctan2(y, x) - np.arctan2(np.sin(q2), 1 + np.cos(q2)), q2])


@pytest.mark.parametrize("y", [0.686, 0.886, 1.086])
def test_quasi_static_force_is_the_linear_spring(y):
    """Tip held at rest in the wall: sensed force = ke (x − x0) within 1 % from 5 to 40 N."""
    ke, x0 = 150.0, 1.2
    p = ArmWallPhysics(x0, ke)
    for f in np.linspace(5, 40, 8):
        p.set_state(_pose_for_tip(x0 + f / ke, y), np.zeros(2))
        sensed = p.wall_force()
        assert abs(sensed[0] - f) < 0.01 * f
        assert abs(sensed[1]) < 1e-4 * f  # tangential leak of the far anchor
        # MuJoCo applies that same force to the arm: qfrc_passive = −Jᵀ f
        np.testing.assert_allclose(p.data.qfrc_passive, -p.jacobian().T @ sensed, atol=1e-6)


def test_no_force_before_contact():
    p = ArmWallPhysics(1.2, 150.0)
    for x in (1.0, 1.1, 1.19999):
        p.set_state(_pose_for_tip(x, 0.886), np.zeros(2))
        assert np.all(p.wall_force() == 0.0)


def test_set_wall_moves_the_spring():
    p = ArmWallPhysics(1.2, 150.0)
    p.set_wall(1.3, 400.0)
    p.set_state(_pose_for_tip(1.35, 0.9), np.zeros(2))
    assert p.wall_force()[0] == pytest.approx(400.0 * 0.05, rel=1e-6)


def test_model_loads_and_steps_without_warnings():
    p = ArmWallPhysics()
    p.set_state(np.array([0.0, np.pi / 2]), np.zeros(2))
    assert p.step(np.array([5.0, -3.0]), n_steps=1000)
    assert p.warning_count() == 0
    m = p.model
    for objtype, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                           (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                           (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)):
        for i in range(1 if objtype == mujoco.mjtObj.mjOBJ_BODY else 0, count):
            name = mujoco.mj_id2name(m, objtype, i)
            assert name and name == name.lower(), f"unnamed or non-snake_case {objtype} {i}: {name!r}"
