"""Physics queries against the closed-form two-link rod model, at the current state after every step."""

import mujoco
import numpy as np
import pytest

from rcforce_gym.kinematics import jacobian, jacobian_dot_qdot
from rcforce_gym.physics import ArmWallPhysics

L1 = L2 = 1.0
M1 = M2 = 1.0
LC = 0.5
I_ROD = 1.0 / 12.0
G = 9.81


def closed_form(q, qd):
    """Tip x and ẋ, M(q), C(q, q̇)q̇ + G(q), J(q) and J̇q̇ of two uniform rods (docs/design.md §1)."""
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
    tip = np.array([L1 * c1 + L2 * c12, L1 * s1 + L2 * s12])
    jac = np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])
    jdot_qdot = np.array(
        [
            -L1 * c1 * qd[0] ** 2 - L2 * c12 * (qd[0] + qd[1]) ** 2,
            -L1 * s1 * qd[0] ** 2 - L2 * s12 * (qd[0] + qd[1]) ** 2,
        ]
    )
    return tip, jac @ qd, np.array([[m11, m12], [m12, m22]]), coriolis + np.array([g1, g2]), jac, jdot_qdot


def _check_current(p: ArmWallPhysics, ke: float, x0: float, atol: float = 1e-9) -> None:
    """Every query of every simulation equals the closed form of its current qpos/qvel."""
    qpos, qvel = p.batch.bind("qpos"), p.batch.bind("qvel")
    meas, dyn = p.measure(), p.dynamics()
    for i in range(p.num_sims):
        tip, vel, mass, bias, jac, jdq = closed_form(qpos[i], qvel[i])
        np.testing.assert_allclose(meas.q[i], qpos[i], atol=atol, rtol=0)
        np.testing.assert_allclose(meas.qdot[i], qvel[i], atol=atol, rtol=0)
        np.testing.assert_allclose(meas.position[i], tip, atol=atol, rtol=0)
        np.testing.assert_allclose(meas.velocity[i], vel, atol=atol, rtol=0)
        np.testing.assert_allclose(meas.wall_force[i], [ke * max(tip[0] - x0, 0.0), 0.0], atol=atol * ke, rtol=0)
        np.testing.assert_allclose(dyn.mass_matrix[i], mass, atol=atol, rtol=0)
        np.testing.assert_allclose(dyn.bias_torques[i], bias, atol=atol, rtol=0)
        np.testing.assert_allclose(dyn.jacobian[i], jac, atol=atol, rtol=0)
        np.testing.assert_allclose(dyn.jacobian_dot_qdot[i], jdq, atol=atol, rtol=0)


def test_every_query_describes_the_state_after_every_step():
    """The state after the step: after each step, sensors, M, J, J̇q̇ and the wall force are current."""
    n, ke, x0 = 4, 150.0, 1.2
    p = ArmWallPhysics(n, timestep=0.001)
    p.set_walls(None, np.tile([x0, 0.95], (n, 1)), np.zeros(n), np.full(n, ke))
    rng = np.random.default_rng(0)
    start = np.array([[0.0, np.pi / 2], [0.1, 1.4], [-0.2, 1.7], [0.3, 1.2]])
    p.set_state(None, start, rng.uniform(-1, 1, (n, 2)))
    _check_current(p, ke, x0)
    for _ in range(300):  # torques that swing the tips through the wall and back
        assert p.step(rng.uniform(-30, 30, (n, 2))).all()
        _check_current(p, ke, x0)
    assert (p.warning_count() == 0).all()


def test_closed_forms_match_mujoco_at_random_states():
    p = ArmWallPhysics(1)
    rng = np.random.default_rng(1)
    data = mujoco.MjData(p.model)
    site = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    body = mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_BODY, "link2")
    jacp = np.zeros((3, 2))
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(p.model, data)
        mujoco.mj_jacSite(p.model, data, jacp, None, site)
        np.testing.assert_allclose(jacobian(q), jacp[:2], atol=1e-12, rtol=0)
        mujoco.mj_jacDot(p.model, data, jacp, None, data.site_xpos[site], body)
        np.testing.assert_allclose(jacobian_dot_qdot(q, qd), jacp[:2] @ qd, atol=1e-12, rtol=0)


def _pose_for_tip(x, y):
    c2 = (x * x + y * y - 2.0) / 2.0
    q2 = np.arccos(c2)
    return np.array([np.arctan2(y, x) - np.arctan2(np.sin(q2), 1 + np.cos(q2)), q2])


@pytest.mark.parametrize("y", [0.686, 0.886, 1.086])
def test_quasi_static_force_is_the_linear_spring_and_normal(y):
    """Tip held at rest in the wall: force = ke (x − x0) within 1 % from 5 to 40 N, along the normal only."""
    ke, x0 = 150.0, 1.2
    p = ArmWallPhysics(1)
    p.set_walls(None, [[x0, 0.95]], [0.0], [ke])
    for f in np.linspace(5, 40, 8):
        p.set_state(None, [_pose_for_tip(x0 + f / ke, y)], np.zeros((1, 2)))
        sensed = p.wall_force()[0]
        assert abs(sensed[0] - f) < 0.01 * f
        assert abs(sensed[1]) <= 1e-8 * sensed[0]  # the tangential part (at most 1e-8)
        # MuJoCo applies that same force to the arm: the wall actuator's generalised force is −Jᵀ f
        data = p.mj_data(0)
        np.testing.assert_allclose(data.qfrc_actuator, -p.jacobian()[0].T @ sensed, atol=1e-9)


def test_wall_force_has_no_tangential_part_anywhere_in_the_workspace():
    """The site-transmission wall pushes along its normal exactly, on straight and tilted walls."""
    rng = np.random.default_rng(2)
    n = 200
    p = ArmWallPhysics(n)
    angles = rng.uniform(-0.5, 0.5, n)
    p.set_walls(None, np.column_stack([np.full(n, 1.2), np.full(n, 0.95)]), angles, np.full(n, 1e4))
    q = np.column_stack([rng.uniform(-1.0, 1.0, n), rng.uniform(0.1, 2.5, n)])  # tips all over the reach
    p.set_state(None, q, np.zeros((n, 2)))
    force = p.wall_force()
    normal = np.column_stack([np.cos(angles), np.sin(angles)])
    tangent = np.column_stack([-normal[:, 1], normal[:, 0]])
    pushing = np.einsum("ij,ij->i", force, normal)
    assert (pushing > 0).sum() > 50
    assert np.all(np.abs(np.einsum("ij,ij->i", force, tangent)) <= 1e-8 * np.maximum(pushing, 1e-300))
    # and MuJoCo's own actuator force is that normal force (acceleration stage)
    for i in np.flatnonzero(pushing > 0)[:10]:
        data = p.mj_data(int(i))
        assert -data.actuator_force[2] == pytest.approx(pushing[i], rel=1e-12)


def test_no_force_before_contact():
    p = ArmWallPhysics(1)
    for x in (1.0, 1.1, 1.19999):
        p.set_state(None, [_pose_for_tip(x, 0.886)], np.zeros((1, 2)))
        assert np.all(p.wall_force() == 0.0)


def test_set_walls_moves_and_stiffens_each_simulation():
    p = ArmWallPhysics(2)
    p.set_walls(None, [[1.2, 0.95], [1.3, 0.95]], [0.0, 0.0], [150.0, 400.0])
    p.set_state(None, [_pose_for_tip(1.35, 0.9)] * 2, np.zeros((2, 2)))
    np.testing.assert_allclose(p.wall_force()[:, 0], [150.0 * 0.15, 400.0 * 0.05], rtol=1e-9)


def test_the_drawn_wall_is_where_the_spring_is():
    """The visual slab turns and moves with the wall frame (what a rendered frame shows)."""
    import mujoco

    p = ArmWallPhysics(2)
    p.set_walls(None, [[1.2, 0.95], [1.3, 0.9]], [0.0, 0.3], [150.0, 150.0])
    wall = mujoco.mj_name2id(p.mj_model(0), mujoco.mjtObj.mjOBJ_GEOM, "wall")
    site = mujoco.mj_name2id(p.mj_model(0), mujoco.mjtObj.mjOBJ_SITE, "wall_frame")
    for sim, angle in ((0, 0.0), (1, 0.3)):
        data = p.mj_data(sim)
        np.testing.assert_allclose(data.geom_xmat[wall], data.site_xmat[site], atol=1e-12)
        np.testing.assert_allclose(
            data.geom_xmat[wall].reshape(3, 3)[:2, 0], [np.cos(angle), np.sin(angle)], atol=1e-12
        )
        # the slab's face toward the arm lies on the wall plane
        half = p.mj_model(sim).geom_size[wall, 0]
        face = data.geom_xpos[wall, :2] - half * p.wall_normal[sim]
        assert abs((face - p.wall_point[sim]) @ p.wall_normal[sim]) < 1e-12


def test_physics_pickles_with_its_state():
    import pickle

    p = ArmWallPhysics(2)
    p.set_walls(None, [[1.2, 0.95], [1.25, 0.95]], [0.0, 0.1], [150.0, 300.0])
    p.set_state(None, [[0.1, 1.5], [0.0, 1.6]], [[0.5, -0.5], [0.2, 0.1]])
    for _ in range(20):
        p.step(np.full((2, 2), 3.0))
    clone = pickle.loads(pickle.dumps(p))
    for _ in range(20):
        p.step(np.full((2, 2), -2.0))
        clone.step(np.full((2, 2), -2.0))
    assert np.array_equal(p.measure().position, clone.measure().position)
    assert np.array_equal(p.wall_force(), clone.wall_force())


def test_model_loads_and_steps_without_warnings_and_names_everything():
    p = ArmWallPhysics(1)
    p.set_state(None, [[0.0, np.pi / 2]], np.zeros((1, 2)))
    for _ in range(1000):
        assert p.step(np.array([[5.0, -3.0]])).all()
    assert p.warning_count()[0] == 0
    m = p.model
    for objtype, count in (
        (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
        (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
    ):
        for i in range(1 if objtype == mujoco.mjtObj.mjOBJ_BODY else 0, count):
            name = mujoco.mj_id2name(m, objtype, i)
            assert name and name == name.lower(), f"unnamed or non-snake_case {objtype} {i}: {name!r}"


def test_instability_is_detected_and_mujoco_warnings_never_print(capfd, tmp_path, monkeypatch):
    """A runaway simulation is flagged; MuJoCo's warning goes to Python's warnings, not stdout or a log file."""
    from rcforce_gym.physics import MujocoWarning

    monkeypatch.chdir(tmp_path)
    p = ArmWallPhysics(2)
    p.set_state(None, [[0.0, 1.5], [0.0, 1.5]], np.zeros((2, 2)))
    with pytest.warns(MujocoWarning, match="CTRL"):
        ok = p.step(np.array([[1e300, 0.0], [1.0, 0.0]]))
    assert ok.tolist() == [False, True]
    assert capfd.readouterr().out == ""
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
