"""The plant's per-simulation link parameters and the closed-form arm model the servo keeps.

MuJoCo's M and bias are O(1–30) in kg m² and N m; double round-off in either computation is about
1e-14, so 1e-10 absolute leaves room for it and still catches any wrong term (the smallest, the
1e-6 kg m² axial inertia, does not enter a planar arm's dynamics).
"""

import pickle

import mujoco
import numpy as np
import pytest

from rcforce_gym.arm_model import GRAVITY, LinkInertia, arm_dynamics, arm_dynamics_at, lumped_links, model_path
from rcforce_gym.physics import ArmWallPhysics

pytestmark = pytest.mark.fast

ATOL = 1e-10


def _random_states(rng, n):
    return rng.uniform(-np.pi, np.pi, (n, 2)), rng.uniform(-5.0, 5.0, (n, 2))


def _gravity(p):
    assert list(p.model.opt.gravity) == [0.0, -GRAVITY, 0.0]  # the arm model's g is the MJCF's, along −y
    return GRAVITY


def _assert_matches_mujoco(p, links):
    """M and C q̇ + G of every simulation equal the closed form of ``links`` at its current state."""
    mass, bias = arm_dynamics(
        p.joint_positions(), p.joint_velocities(), links, l1=p.link_lengths[0], gravity=_gravity(p)
    )
    np.testing.assert_allclose(p.mass_matrix(), mass, atol=ATOL, rtol=0)
    np.testing.assert_allclose(p.bias_torques(), bias, atol=ATOL, rtol=0)


def test_closed_form_at_nominal_links_equals_mujoco():
    n = 20
    p = ArmWallPhysics(n)
    rng = np.random.default_rng(31)
    p.set_state(None, *_random_states(rng, n))
    mass, bias, nominal = p.mass_matrix(), p.bias_torques(), lumped_links()
    q, qd = p.joint_positions(), p.joint_velocities()
    for i in range(n):
        m00, m01, m11, b0, b1 = arm_dynamics_at(
            q[i, 0], q[i, 1], qd[i, 0], qd[i, 1], *nominal, p.link_lengths[0], _gravity(p)
        )
        np.testing.assert_allclose(mass[i], [[m00, m01], [m01, m11]], atol=ATOL, rtol=0)
        np.testing.assert_allclose(bias[i], [b0, b1], atol=ATOL, rtol=0)
    assert np.abs(bias).max() > 5.0  # the states exercise gravity and the velocity terms


def test_set_links_gives_each_simulation_its_own_dynamics():
    n = 20
    p = ArmWallPhysics(n)
    rng = np.random.default_rng(7)
    p.set_state(None, *_random_states(rng, n))
    heavy = lumped_links(mass_scale=1.2, tip_mass=0.5)
    drawn = [lumped_links(s, t) for s, t in zip(rng.uniform(0.7, 1.3, 6), rng.uniform(0.0, 3.0, 6), strict=True)]
    p.set_links(range(7), heavy)  # floats broadcast over the simulations
    p.set_links([7, 9, 11, 13, 15, 17], LinkInertia(*np.array(drawn).T))  # one value each
    expected = [lumped_links()] * n
    expected[0:7] = [heavy] * 7
    expected[7:18:2] = drawn
    expected = LinkInertia(*np.array(expected).T)
    for got, want in zip(p.link_inertia(), expected, strict=True):
        np.testing.assert_array_equal(got, want)
    for i in (0, 7, 19):  # the subtree masses MuJoCo's COM kinematics divides by follow (world, link1, link2)
        total = expected.m1[i] + expected.m2[i]
        np.testing.assert_allclose(p.mj_model(i).body_subtreemass, [total, total, expected.m2[i]], rtol=1e-15)
    _assert_matches_mujoco(p, expected)  # current right after set_links, at the state set before it
    for _ in range(50):  # and after every step of the plant
        assert p.step(rng.uniform(-20.0, 20.0, (n, 2)), n_steps=2).all()
        _assert_matches_mujoco(p, expected)
    p.set_state(None, *_random_states(rng, n))
    _assert_matches_mujoco(p, expected)
    # the fields are per simulation: at one common state the three kinds of arm differ
    p.set_state(None, np.tile([0.3, 1.2], (n, 1)), np.tile([1.0, -2.0], (n, 1)))
    mass, bias = p.mass_matrix(), p.bias_torques()
    for a, b in ((0, 7), (0, 19), (7, 9), (9, 19)):
        assert np.abs(mass[a] - mass[b]).max() > 0.01 and np.abs(bias[a] - bias[b]).max() > 0.1


def test_lumped_links_against_hand_computed_rod_and_point_mass():
    rod = 1.0 / 12.0
    got = lumped_links(tip_mass=1.0)
    assert got.m1 == 1.0 and got.c1 == 0.5 and got.I1 == pytest.approx(rod, rel=1e-15)
    assert got.m2 == 2.0 and got.c2 == 0.75
    assert got.I2 == pytest.approx(rod + 1.0 * 0.25**2 + 1.0 * 0.25**2, rel=1e-15)  # 0.2083… kg m²
    # scaled rods and a payload: about link 2's joint I = 1.2/3 + 0.5·1² = 0.9 kg m², and about the COM
    # c2 = (1.2·0.5 + 0.5·1) / 1.7 it is 0.9 − 1.7 c2² = 3.2/17 kg m²
    got = lumped_links(mass_scale=1.2, tip_mass=0.5)
    assert got.m1 == pytest.approx(1.2, rel=1e-15) and got.I1 == pytest.approx(0.1, rel=1e-15)
    assert got.m2 == pytest.approx(1.7, rel=1e-15) and got.c2 == pytest.approx(1.1 / 1.7, rel=1e-15)
    assert got.I2 == pytest.approx(3.2 / 17.0, rel=1e-14)
    assert lumped_links(2.0) == pytest.approx((2.0, 0.5, 2.0 * rod, 2.0, 0.5, 2.0 * rod), rel=1e-14)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(mass_scale=0.0), "mass_scale"),
        (dict(mass_scale=-1.0), "mass_scale"),
        (dict(mass_scale=float("nan")), "mass_scale"),
        (dict(mass_scale=float("inf")), "mass_scale"),
        (dict(tip_mass=-0.1), "tip_mass"),
        (dict(tip_mass=float("nan")), "tip_mass"),
        (dict(tip_mass=float("inf")), "tip_mass"),
    ],
)
def test_lumped_links_rejects_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        lumped_links(**kwargs)


def test_set_links_rejects_bad_values():
    p = ArmWallPhysics(2)
    for field, value in (("m1", 0.0), ("I2", -1.0), ("c2", float("nan")), ("m2", float("inf"))):
        with pytest.raises(ValueError, match=f"links.{field}"):
            p.set_links(None, lumped_links()._replace(**{field: value}))


def test_untouched_physics_keeps_the_mjcf_links():
    model = mujoco.MjModel.from_xml_path(model_path())
    bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in ("link1", "link2")]
    mjcf = [(model.body_mass[b], model.body_ipos[b, 0], model.body_inertia[b, 2]) for b in bodies]
    assert lumped_links() == mjcf[0] + mjcf[1]
    p = ArmWallPhysics(3)
    p.set_state(None, np.tile([0.2, 1.5], (3, 1)), np.zeros((3, 2)))
    for got, want in zip(p.link_inertia(), mjcf[0] + mjcf[1], strict=True):
        assert got.shape == (3,) and np.all(got == want)
    for name in ("body_mass", "body_ipos", "body_inertia", "body_subtreemass"):
        assert p.batch.expanded(name) is None  # the shared model, as before set_links existed


def test_nominal_links_set_explicitly_step_bit_for_bit_like_untouched():
    """Writing the MJCF's own values into the per-simulation fields changes no bit of a trajectory."""
    rng = np.random.default_rng(3)
    start, torques = _random_states(rng, 4), rng.uniform(-20.0, 20.0, (100, 4, 2))
    runs = []
    for set_nominal in (False, True):
        p = ArmWallPhysics(4)
        if set_nominal:
            p.set_links(None, lumped_links())
        p.set_state(None, *start)
        for tau in torques:
            p.step(tau)
        runs.append((p.batch.bind("qpos").copy(), p.batch.bind("qvel").copy(), p.mass_matrix(), p.bias_torques()))
    for a, b in zip(*runs, strict=True):
        assert np.array_equal(a, b)


def test_turned_wall_still_turns_after_set_links():
    """set_links leaves the wall frame's flags alone: a wall turned afterwards measures along its normal."""
    p = ArmWallPhysics(1)
    p.set_links(None, lumped_links(1.2, 0.5))
    angle, point = 0.3, np.array([1.2, 0.95])
    p.set_walls(None, [point], [angle], [150.0])
    p.set_state(None, [[0.2, 0.9]], np.zeros((1, 2)))
    normal = np.array([np.cos(angle), np.sin(angle)])
    assert p.penetration()[0] == pytest.approx((p.tip_position()[0] - point) @ normal, abs=1e-12)
    assert p.penetration()[0] != pytest.approx(p.tip_position()[0, 0] - point[0], abs=1e-3)


def test_pickling_keeps_the_set_links():
    rng = np.random.default_rng(5)
    p = ArmWallPhysics(3)
    p.set_links([0, 2], LinkInertia(*np.array([lumped_links(1.2, 0.5), lumped_links(0.9, 2.0)]).T))
    p.set_state(None, *_random_states(rng, 3))
    for _ in range(10):
        p.step(np.full((3, 2), 2.0))
    clone = pickle.loads(pickle.dumps(p))
    for a, b in zip(p.link_inertia(), clone.link_inertia(), strict=True):
        assert np.array_equal(a, b)
    for _ in range(20):
        p.step(np.full((3, 2), -1.0))
        clone.step(np.full((3, 2), -1.0))
    assert np.array_equal(p.batch.bind("qpos"), clone.batch.bind("qpos"))
    assert np.array_equal(p.mass_matrix(), clone.mass_matrix())
    _assert_matches_mujoco(clone, p.link_inertia())
    # and an untouched physics stays untouched through a pickle
    assert pickle.loads(pickle.dumps(ArmWallPhysics(2))).batch.expanded("body_mass") is None
