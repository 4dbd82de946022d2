"""The rated arm's paths, each on a case the issue reproduced: the torque limit below the holding torque, the
friction check on every path that sets the friction, the tared reading of a saturated sensor, a start square
behind a tilted wall, a refused reset, a copy of a tilted wall, and the clear messages of bad input."""

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

from rcforce_gym.arm_model import GRAVITY
from rcforce_gym.sb3 import ContactForceSB3VecEnv
from rcforce_gym.sensor import SENSOR_RANGE
from rcforce_gym.vector import ContactForceVectorEnv

# --- 1. the drives' torque limit at a reset ---------------------------------------------------------------
#: the nominal arm held at rest at q = (0, π/2) (link 1 level, link 2 upright, the 0.1 kg tool at the tip 1 m out):
#: the shoulder carries g (1 kg × 0.5 m + 1 kg × 1 m + 0.1 kg × 1 m), the upright elbow nothing
HOLDING_TORQUE = (GRAVITY * 1.6, 0.0)


def test_the_reset_reports_the_held_torque_and_a_low_limit_is_never_exceeded():
    env = gym.make("ContactForceRated-v0")
    _, info = env.reset(seed=0)
    assert info["torque"] == pytest.approx(HOLDING_TORQUE, abs=1e-9)  # the drives hold the arm at rest
    env = gym.make("ContactForceRated-v0", torque_limit=5.0)
    _, info = env.reset(seed=0)
    assert info["torque"] == pytest.approx((5.0, 0.0), abs=1e-9)  # the most a 5 N m drive holds
    for _ in range(50):
        torque = env.step(np.zeros(2))[4]["torque"]
        assert np.all(np.abs(torque) <= 5.0), torque


def test_a_drawn_torque_limit_bounds_every_episode_from_its_reset():
    env = gym.make("ContactForceRated-v0", randomize={"torque_limit": (5.0, 30.0)})
    below = 0
    for seed in range(40):
        _, info = env.reset(seed=seed)
        limit = np.array(info["torque_limit"])
        below += limit[0] < HOLDING_TORQUE[0]
        assert info["torque"] == pytest.approx(np.clip(HOLDING_TORQUE, -limit, limit), abs=1e-9)
        for _ in range(5):
            assert np.all(np.abs(env.step(np.zeros(2))[4]["torque"]) <= limit)
    assert below > 5  # the case the issue met: limits under the holding torque are drawn


# --- 2. the friction check on every path ----------------------------------------------------------------
SLOW_RATED = {"control_frequency": 100.0}
TOO_MUCH_FRICTION = {"randomize": {"friction_scale": (10.0, 10.0)}}


def test_friction_that_would_reverse_a_joint_is_refused_on_every_path():
    with pytest.raises(ValueError, match="friction_scale 10"):
        gym.make("ContactForceRated-v0", **SLOW_RATED, friction_scale=10.0)
    env = gym.make("ContactForceRated-v0", **SLOW_RATED)
    with pytest.raises(ValueError, match="friction_scale 10"):
        env.reset(seed=0, options=TOO_MUCH_FRICTION)
    with pytest.raises(ValueError, match="friction_scale 10"):  # the worst corner of a range, not the draw
        env.reset(seed=0, options={"randomize": {"friction_scale": (0.0, 10.0)}})
    with pytest.raises(ValueError, match=r"env_options\[1\].*friction_scale 10"):
        gym.make_vec("ContactForceRated-v0", 2, vectorization_mode="vector_entry_point", **SLOW_RATED,
                     env_options=[{}, TOO_MUCH_FRICTION])  # fmt: skip
    with pytest.raises(ValueError, match="friction_scale 10"):
        ContactForceSB3VecEnv(1, env_options=[TOO_MUCH_FRICTION], **gym.spec("ContactForceRated-v0").kwargs,
                              **SLOW_RATED)  # fmt: skip
    # the lightest links of a range with an override: 3 N m s/rad takes 1.19 of a joint's speed per 10 ms on links
    # of half the mass, 0.65 on the nominal
    env.reset(seed=0, options={"viscous_friction": 3.0})
    with pytest.raises(ValueError, match="link_mass_scale 0.5"):
        env.reset(seed=0, options={"viscous_friction": 3.0, "randomize": {"link_mass_scale": (0.5, 1.0)}})
    env.reset(seed=0, options={"randomize": {"friction_scale": (0.5, 2.0)}})  # a range the loop takes passes


# --- 3. the tared reading of a saturated sensor --------------------------------------------------------
def test_a_tared_reading_of_a_saturated_sensor_stays_within_the_observation_space():
    env = gym.make("ContactForcePaper-v0", wall_stiffness=1e5, force_limit=float("inf"), force_bias=(-100.0, 0.0),
                   tare_force=True)  # fmt: skip
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(5):  # the fifth presses 1.6e4 N into the wall (and the sixth goes unstable)
        obs, _, _, _, info = env.step(np.array([1.0, 0.0]))
        assert env.observation_space.contains(obs), obs
    # the gauges saturate on the raw reading, offset included (1e4 N); less the tare (−100 N) it reads the range
    assert info["force_true"][0] > SENSOR_RANGE + 100.0
    assert info["force"][0] == obs[14] == SENSOR_RANGE


# --- 4. a start square behind a tilted wall ----------------------------------------------------------
TILTED = {"wall_normal_angle": 0.6, "wall_position": 1.25}


def test_a_start_square_that_reaches_behind_a_tilted_wall_is_refused_at_make():
    with pytest.raises(ValueError) as refused:
        gym.make("ContactForceRated-v0", **TILTED, randomize={"start_offset": 0.2})
    message = str(refused.value)
    for name in ("start_offset", "wall_normal_angle", "wall_position", "0.6", "1.25", "0.2"):
        assert name in message, message
    assert "np." not in message, message
    with pytest.raises(ValueError, match="start_offset"):  # the lowest wall and the steepest angle of the ranges
        gym.make("ContactForceRated-v0", randomize={"start_offset": 0.05, "wall_position": (1.1, 1.25),
                                                    "wall_normal_angle": (-0.2, 0.6)})  # fmt: skip
    with pytest.raises(ValueError, match=r"env_options\[0\].*start_offset"):
        ContactForceVectorEnv(1, env_options=[{"randomize": {"start_offset": 0.2}}], **TILTED)


def test_an_accepted_tilted_wall_never_refuses_a_reset():
    # the largest square in front of this wall: (0.25 cos 0.6 − 0.0456 sin 0.6) / (cos 0.6 + sin 0.6) = 0.1300 m
    env = gym.make("ContactForceRated-v0", **TILTED, randomize={"start_offset": 0.129})
    for seed in range(200):
        env.reset(seed=seed)
    with pytest.raises(ValueError, match=r"start_offset must be below 0\.1299 m"):
        gym.make("ContactForceRated-v0", **TILTED, randomize={"start_offset": 0.131})
    # a reset's own randomization is held to the same worst case, whatever it draws
    env = gym.make("ContactForceRated-v0", **TILTED)
    with pytest.raises(ValueError, match="start_offset"):
        env.reset(seed=0, options={"randomize": {"start_offset": 0.2}})
    with pytest.raises(ValueError, match=r"start \(1\.2, 1\.2\) m") as refused:
        env.reset(seed=0, options={"start_position": (1.2, 1.2)})
    assert "np." not in str(refused.value)


def test_the_batched_faces_refuse_the_square_at_make_and_autoreset_an_accepted_one_for_good():
    rated = gym.spec("ContactForceRated-v0").kwargs
    for face in (ContactForceVectorEnv, ContactForceSB3VecEnv):  # their autoresets would retry a failing draw
        with pytest.raises(ValueError, match="start_offset"):
            face(2, **rated, **TILTED, randomize={"start_offset": 0.2})
    venv = ContactForceVectorEnv(2, **rated, **TILTED, randomize={"start_offset": 0.12}, frame_skip=50)
    sb3 = ContactForceSB3VecEnv(2, **rated, **TILTED, randomize={"start_offset": 0.12}, frame_skip=50)
    venv.reset(seed=0)
    sb3.reset()
    for _ in range(200):  # five episodes each
        venv.step(np.zeros((2, 2)))
        sb3.step(np.zeros((2, 2)))


# --- 5. a refused reset changes nothing -------------------------------------------------------------
def _steps(env, n):
    """The observations of up to ``n`` steps of a small constant action, to the episode's end."""
    out = []
    for _ in range(n):
        obs, _, terminated, truncated, _ = env.step(np.full(2, 0.01))
        out.append(obs)
        if terminated or truncated:
            break
    return out


def test_a_refused_reset_leaves_the_env_as_its_untouched_twin():
    env, twin = gym.make("ContactForceRated-v0", randomize=True), gym.make("ContactForceRated-v0", randomize=True)
    for e in (env, twin):
        e.reset(seed=1)
        _steps(e, 5)
    for bad in ({"payload": -1.0}, {"nothing": 1}, {"randomize": {"start_offset": 0.5}}):
        with pytest.raises(ValueError):
            env.reset(seed=999, options=bad)
    assert env.unwrapped.np_random_seed == twin.unwrapped.np_random_seed == 1
    np.testing.assert_array_equal(_steps(env, 300), _steps(twin, 300))  # the same episode goes on
    for _ in range(2):  # and the next episodes draw from the same generator
        np.testing.assert_array_equal(env.reset()[0], twin.reset()[0])
        np.testing.assert_array_equal(_steps(env, 200), _steps(twin, 200))


def test_a_refused_vector_reset_leaves_every_env_as_its_untouched_twin():
    venv, twin = (ContactForceVectorEnv(2, **gym.spec("ContactForceRated-v0").kwargs, randomize=True) for _ in "ab")
    for v in (venv, twin):
        v.reset(seed=1)
    for options in ({"payload": [0.1, -1.0]}, {"reset_mask": [True]}, {"payload": 0.1, "task": "nothing"}):
        with pytest.raises(ValueError):
            venv.reset(seed=999, options=options)
    assert venv.np_random_seed == twin.np_random_seed
    for _ in range(3):
        np.testing.assert_array_equal(venv.step(np.zeros((2, 2)))[0], twin.step(np.zeros((2, 2)))[0])
    np.testing.assert_array_equal(venv.reset()[0], twin.reset()[0])


# --- 6. a copy of a tilted wall --------------------------------------------------------------------------
def test_a_copy_of_a_tilted_wall_continues_bit_for_bit():
    # an angle that arctan2 of its own normal misses by an ulp
    angle = 0.33020446182217744
    assert np.arctan2(np.sin(angle), np.cos(angle)) != angle
    env = gym.make("ContactForceRated-v0", wall_normal_angle=angle)
    env.reset(seed=0)
    for _ in range(600):
        env.step(np.zeros(2))
    for clone in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        assert clone.unwrapped.physics.wall_angle.tolist() == [angle]
        a, b = copy.deepcopy(env), clone
        for _ in range(300):  # the same computation replayed: the same bits
            fa, fb = a.step(np.zeros(2))[4]["force_true"], b.step(np.zeros(2))[4]["force_true"]
            assert fa.tolist() == fb.tolist()
        assert np.any(fa != 0.0)  # it pressed the wall


# --- minor: clear messages ----------------------------------------------------------------------------------
def test_a_ragged_action_is_refused_with_the_projects_message():
    env = gym.make("ContactForce-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be a real numeric array of shape \(2,\)"):
        env.step([[1.0, 2.0], [3.0]])
    venv = ContactForceVectorEnv(2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must be a real numeric array of shape \(2, 2\)"):
        venv.step([[1.0, 2.0], [3.0]])


def test_complex_torques_are_refused_without_a_complex_warning():
    from rcforce_gym.config import make_config
    from rcforce_gym.core import ContactForceCore

    core = ContactForceCore(make_config(action_mode="torque", torque_base="none"), 1)
    core.reset(seeds=[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="torques must be real"):
            core.step(np.zeros((1, 2)), torques=np.array([[1.0 + 1.0j, 0.0]]))
        with pytest.raises(ValueError, match="torques must be real"):
            core.step(np.zeros((1, 2)), torques=[[1.0, 2.0], [3.0]])
    assert core.ep["step_count"].tolist() == [0]


def test_huge_finite_actions_are_clipped_without_a_numpy_warning():
    venv = gym.make_vec("ContactForce-v0", 2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        info = venv.step(np.full((2, 2), 1e308))[4]
    assert info["clipped"].all()


def test_a_refused_value_is_shown_as_the_plain_number_it_holds():
    env = gym.make("ContactForceRated-v0")
    with pytest.raises(ValueError, match=r"got -1\.0$"):
        env.reset(seed=0, options={"payload": np.float64(-1.0)})
    with pytest.raises(ValueError, match=r"got \(0\.2, 0\.1\)$"):
        gym.make("ContactForceRated-v0", randomize={"payload": (np.float64(0.2), np.float64(0.1))})
