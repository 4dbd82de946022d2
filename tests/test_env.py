"""ContactForce-v0: API conformance, determinism, the inner loop, the wall, control rates, bad input."""

import copy
import inspect
import pickle
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import rcforce_gym
from rcforce_gym.agents import ReactionCompensation
from rcforce_gym.env import ContactForceEnv

MODES = ("residual", "torque", "gains")
TASKS = ("regulation", "tracking")


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("task", TASKS)
def test_checkers_pass_without_warnings(mode, task):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make("ContactForce-v0", action_mode=mode, task=task).unwrapped, skip_render_check=True)
        sb3_check_env(ContactForceEnv(action_mode=mode, task=task), warn=True)


def _episode(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, info))
        if te or tr:
            break
    return out


def _same(a, b):
    for (o1, r1, i1), (o2, r2, i2) in zip(a, b, strict=True):
        assert np.array_equal(o1, o2) and r1 == r2
        assert i1.keys() == i2.keys()
        for k in i1:
            assert np.array_equal(np.asarray(i1[k]), np.asarray(i2[k])), k


def test_same_seed_same_episode_bit_for_bit():
    env = gym.make("ContactForce-v0", randomize=True, action_mode="torque", force_noise_std=0.05)
    actions = np.random.default_rng(3).uniform(-1, 1, (300, 2))
    _same(_episode(env, 7, actions), _episode(env, 7, actions))
    other = _episode(env, 8, actions)
    assert not np.array_equal(other[0][0], _episode(env, 7, actions)[0][0])


@pytest.mark.integration
def test_env_pickles_and_deepcopies_even_after_rendering_and_runs_in_vector_envs():
    env = gym.make("ContactForce-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        o1, *_ = env.step(np.zeros(2))
        o2, *_ = clone.step(np.zeros(2))
        assert np.array_equal(o1, o2)
        env.reset(seed=0)
        env.render()

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    # "module:id" makes each worker process import rcforce_gym and so register the id
    venv = make_vec_env("rcforce_gym:ContactForce-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    obs = venv.reset()
    for _ in range(5):
        obs, _rew, _done, _infos = venv.step(np.zeros((2, 2), dtype=np.float32))
    assert obs.shape == (2, len(rcforce_gym.OBSERVATION_NAMES)) and np.all(np.isfinite(obs))
    venv.close()

    genv = gym.make_vec("ContactForce-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = genv.reset(seed=0)
    obs, _rew, _te, _tr, _ = genv.step(np.zeros((2, 2), dtype=np.float32))
    assert obs.shape == (2, len(rcforce_gym.OBSERVATION_NAMES))
    genv.close()


def test_reward_terms_sum_to_the_reward_and_info_is_complete():
    env = gym.make("ContactForce-v0", action_mode="gains", frame_skip=5)
    env.reset(seed=0)
    for _ in range(100):
        _, r, te, tr, info = env.step(env.action_space.sample())
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) == 4 and r == pytest.approx(sum(terms), abs=1e-12)
        dense = r - info["reward_termination"]
        assert -0.4 - 1e-12 <= dense <= 0.9 + 1e-12  # the mean over the control steps of the step (default w = 0)
        if te or tr:
            env.reset()
            continue
        for key in (
            "time",
            "force",
            "force_true",
            "force_desired",
            "position",
            "position_desired",
            "torque",
            "contact",
            "clipped",
            "sim_unstable",
            "unsafe_force",
            "wall_normal",
            "gains",
        ):
            assert key in info
        assert np.asarray(info["force"]).shape == (2,) and np.asarray(info["torque"]).shape == (2,)
        assert len(info["substeps"]) == 5 and info["substeps"][-1]["time"] == info["time"]


@pytest.mark.parametrize(
    "weight, cap, before", [(None, None, False), (2.0, None, False), (0.5, 4.0, False), (2.0, 20.0, True)]
)
def test_force_reward_is_the_documented_kernels_and_quadratic_after_contact(weight, cap, before):
    """r_force = 0.3/(1 + (e/2)²) + 0.3/(1 + (e/ft)²) − w min((e/2)², (c/2)²) σ (w = reward_force_error,
    default 0; c = reward_force_error_cap, default 10 N), e against the target before contact and fd after it; σ switches on with the first
    sensed contact (throughout with reward_force_error_before_contact)."""
    kwargs = {} if weight is None else {"reward_force_error": weight}
    kwargs.update({} if cap is None else {"reward_force_error_cap": cap})
    kwargs.update({"reward_force_error_before_contact": True} if before else {})
    w, c = 0.0 if weight is None else weight, 10.0 if cap is None else cap
    env = gym.make("ContactForce-v0", action_mode="gains", **kwargs)
    _, info = env.reset(seed=0)
    ft, phases = info["force_target"], set()
    for _ in range(400):  # 0.4 s: the approach, the impact and the settling
        _, _, te, tr, info = env.step(np.full(3, 0.8))
        in_contact = info["contact_time"] is not None
        phases.add(in_contact)
        fn = float(np.dot(info["force_true"], info["wall_normal"]))
        goal = float(np.dot(info["force_desired"], info["wall_normal"])) if in_contact else ft
        e = goal - fn
        expected = (
            0.3 / (1 + (e / 2) ** 2)
            + 0.3 / (1 + (e / ft) ** 2)
            - w * min((e / 2) ** 2, (c / 2) ** 2) * (in_contact or before)
        )
        assert info["reward_force"] == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert not (te or tr)
    assert phases == {False, True}
    with pytest.raises(ValueError, match="reward_force_error"):
        gym.make("ContactForce-v0", reward_force_error=-1.0)
    with pytest.raises(ValueError, match="reward_force_error_cap"):
        gym.make("ContactForce-v0", reward_force_error_cap=0.0)
    with pytest.raises(ValueError, match="reward_force_error_before_contact"):
        gym.make("ContactForce-v0", reward_force_error_before_contact="yes")


def test_free_motion_follows_the_error_dynamics_and_contact_settles_at_45N():
    """Residual action 0: Ka ëp + Kv ėp + Kp ep = 0 within 1 mm up to contact (1 kHz servo); then 45 N."""
    env = gym.make("ContactForce-v0")
    _obs, info = env.reset(seed=0)
    x0 = info["position"]
    ep0 = np.array([1.5, 0.886]) - x0
    wn = 10.0  # rad/s: kp/ka = 100, kv/ka = 20, critically damped
    worst = 0.0
    done = False
    while not done:
        _obs, _, te, tr, info = env.step(np.zeros(2))
        done = te or tr
        if info["contact_time"] is None:
            t = info["time"]
            expected = np.array([1.5, 0.886]) - ep0 * (1 + wn * t) * np.exp(-wn * t)
            worst = max(worst, np.linalg.norm(info["position"] - expected))
    assert worst < 1e-3
    assert info["force_true"][0] == pytest.approx(150.0 * (1.5 - 1.2), rel=0.01)


def test_wall_force_through_the_impact():
    """Regulation scenario: the force is ke (x − x0)⁺ at every step (measured now, not a step late)."""
    env = gym.make("ContactForce-v0", residual_base="none")
    pol = ReactionCompensation(env)
    obs, info = env.reset(seed=0)
    done, n_contact = False, 0
    while not done:
        obs, _, te, tr, info = env.step(pol.predict(obs)[0])
        done = te or tr
        spring = 150.0 * max(0.0, info["position"][0] - 1.2)
        assert abs(info["force_true"][0] - spring) < 1e-9
        assert info["force_true"][1] == 0.0
        n_contact += spring > 0
    assert n_contact > 1800
    assert env.unwrapped.physics.warning_count()[0] == 0


def test_random_actions_raise_no_mujoco_warning():
    for mode in MODES:
        env = gym.make("ContactForce-v0", action_mode=mode)
        env.reset(seed=1)
        env.action_space.seed(1)
        done = False
        while not done:
            *_, te, tr, _info = env.step(env.action_space.sample())
            done = te or tr
        assert env.unwrapped.physics.warning_count()[0] == 0, mode


def test_control_rates_run_and_the_paper_gains_warn_below_their_sampled_bound():
    for hz, stable in ((500.0, True), (250.0, False)):
        env = gym.make("ContactForce-v0", control_frequency=hz, residual_base="none")
        assert env.unwrapped.dt == pytest.approx(1 / hz) and env.metadata["render_fps"] == round(hz)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            pol = ReactionCompensation(env)
        messages = [str(w.message) for w in caught]
        if stable:
            assert not messages
        else:
            assert any("sampled once per period" in m and "385 Hz" in m for m in messages), messages
        obs, info = env.reset(seed=0)
        n, done = 0, False
        while not done:
            obs, _, te, tr, info = env.step(pol.predict(obs)[0])
            n, done = n + 1, te or tr
        assert te != stable
        if stable:
            assert n == 1000 and info["time"] == pytest.approx(2.0)
            assert info["force_true"][0] == pytest.approx(20.0, abs=0.01)


def test_physics_substeps_when_the_control_period_is_long():
    env = gym.make("ContactForce-v0", control_frequency=300.0).unwrapped
    assert env.config.substeps == 4 and env.config.physics_timestep == pytest.approx(1 / 1200)
    with pytest.raises(ValueError, match="physics_timestep"):
        gym.make("ContactForce-v0", physics_timestep=0.0003)  # does not divide 1 ms


def test_bad_actions_are_refused_and_change_nothing():
    env = gym.make("ContactForce-v0")
    env.reset(seed=0)
    before = env.unwrapped.core.now.copy()
    bad = (
        [np.nan, 0.0],
        [0.0, np.inf],
        np.zeros(3),
        None,
        "0.5",
        ["0.1", "0.2"],
        [10**400, 0],
        np.array(["2026-01-01", "2026-01-02"], dtype="datetime64[D]"),
        np.ma.masked_array([0.1, 0.2], mask=[0, 1]),
        [[0.1, 0.2]],
        {"a": 1},
    )
    for action in bad:
        with pytest.raises(ValueError, match="action"):
            env.step(action)
    assert env.unwrapped.core.now.tobytes() == before.tobytes()
    assert env.unwrapped.core.step_count[0] == 0
    obs, r, _te, _tr, info = env.step(np.array([5.0, 0.0]))
    assert info["clipped"] and np.isfinite(r) and np.all(np.isfinite(obs))
    obs, r, _te, _tr, info = env.step(np.zeros(2))
    assert not info["clipped"]


def test_step_before_reset_or_after_the_end_raises():
    env = ContactForceEnv(frame_skip=100)
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(2))
    with pytest.raises(ResetNeeded):
        ContactForceEnv(render_mode="rgb_array").render()
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, _ = env.step(np.zeros(2))
        done = te or tr
    with pytest.raises(ResetNeeded, match="reset"):
        env.step(np.zeros(2))
    env.reset()
    env.step(np.zeros(2))


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"action_mode": "velocity"}, "action_mode"),
        ({"task": "juggling"}, "task"),
        ({"task": ["regulation"]}, "task"),
        ({"wall_stiffness": 0.0}, "wall_stiffness"),
        ({"wall_stiffness": -150.0}, "wall_stiffness"),
        ({"wall_stiffness": "150"}, "wall_stiffness"),
        ({"stiffness_estimate": -1.0}, "stiffness_estimate"),
        ({"stiffness_estimate": True}, "stiffness_estimate"),
        ({"wall_position": 2.5}, "wall_position"),
        ({"wall_position": 0.9}, "wall_position"),
        ({"force_noise_std": -0.1}, "force_noise_std"),
        ({"frame_skip": 0}, "frame_skip"),
        ({"frame_skip": 2.0}, "frame_skip"),
        ({"torque_limit": -5.0}, "torque_limit"),
        ({"force_target": float("nan")}, "force_target"),
        ({"control_frequency": 5.0}, "control_frequency"),
        ({"integrator": "leapfrog"}, "integrator"),
        ({"sensor_delay": 1.5}, "sensor_delay"),
        ({"force_filter_hz": 0.0}, "force_filter_hz"),
        ({"force_bias": (0.1,)}, "force_bias"),
        ({"randomize": {"wall_stiffnes": (1, 2)}}, "randomize"),
        ({"randomize": {"wall_position": (1.1, 1.7)}}, "randomize"),
        ({"width": 0}, "width"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"decide_at_contact": "yes"}, "decide_at_contact"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode='ascii'")  # gym.make's own warning, before the env's error
def test_bad_constructor_arguments_name_the_argument_and_range(kwargs, argument):
    with pytest.raises(ValueError, match=re.escape(argument)) as err:
        gym.make("ContactForce-v0", **kwargs)
    assert re.search(r"must|valid|unknown", str(err.value))


def test_every_argument_is_defined_once_and_every_face_states_it():
    """The signature, the docstring's table and the validators all come from one definition per argument."""
    from rcforce_gym.arguments import ARGUMENTS, GROUPS, arguments_table
    from rcforce_gym.sb3 import ContactForceSB3VecEnv
    from rcforce_gym.vector import ContactForceVectorEnv

    assert {a.group for a in ARGUMENTS.values()} == set(GROUPS)
    own = {"self", "num_envs", "nthread", "autoreset_mode", "env_options"}
    for face in (ContactForceEnv, ContactForceVectorEnv, ContactForceSB3VecEnv):
        params = inspect.signature(face.__init__).parameters
        stated = {k: p.default for k, p in params.items() if k not in own}
        assert stated == {k: ARGUMENTS[k].default for k in stated}, face.__name__
    assert set(inspect.signature(ContactForceEnv.__init__).parameters) - {"self"} == set(ARGUMENTS)
    assert arguments_table() in inspect.cleandoc(ContactForceEnv.__doc__)
    rows = re.findall(r"^\| ``(\w+)`` \| (\w+) \| ([^|]+) \|", arguments_table(), flags=re.MULTILINE)
    assert [name for name, _, _ in rows] == list(ARGUMENTS)
    for name, group, default in rows:
        assert group == ARGUMENTS[name].group, name
        assert default.strip().strip("`") == repr(ARGUMENTS[name].default).replace("'", '"'), name


def test_the_configuration_holds_every_argument_of_the_definitions_as_an_attribute():
    """EnvConfig lists no argument of its own: each is an attribute holding its validated value, but where a
    derived field of the same name holds what the core reads (the task, the resolved physics step)."""
    from rcforce_gym.arguments import ARGUMENTS, RENDER_ARGUMENTS
    from rcforce_gym.config import CONFIG_ARGUMENTS, make_config
    from rcforce_gym.tasks import TASKS

    assert set(CONFIG_ARGUMENTS) == set(ARGUMENTS) - set(RENDER_ARGUMENTS)
    config = make_config(task="tracking", frame_skip=4, control_frequency=500.0, force_bias=(0.5, 0), tare_force=True)
    assert config.arguments["force_bias"] == (0.5, 0.0) and config.frame_skip == 4 and config.tare_force is True
    derived = {"task": TASKS["tracking"], "physics_timestep": 0.001}
    for name in CONFIG_ARGUMENTS:
        assert getattr(config, name) == derived.get(name, config.arguments[name]), name
    assert config.arguments["task"] == "tracking" and config.arguments["physics_timestep"] is None


def test_a_misspelled_argument_is_a_type_error_that_names_the_close_match():
    with pytest.raises(TypeError, match=r"'wall_stifness'.*did you mean 'wall_stiffness'"):
        gym.make("ContactForce-v0", wall_stifness=100.0)
    from rcforce_gym.sb3 import ContactForceSB3VecEnv

    with pytest.raises(TypeError, match="render argument"):
        ContactForceSB3VecEnv(2, render_mode="rgb_array")


def test_frame_skip_and_episode_length():
    env = gym.make("ContactForce-v0", task="tracking", frame_skip=10)
    assert env.unwrapped.dt == pytest.approx(0.01) and env.metadata["render_fps"] == 100
    env.reset(seed=0)
    n, done = 0, False
    while not done:
        *_, te, tr, info = env.step(np.zeros(2))
        n += 1
        done = te or tr
    assert tr and n == 400 and info["time"] == pytest.approx(4.0)
    env = gym.make("ContactForce-v0", frame_skip=3)  # 3 does not divide 2000
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, info = env.step(np.zeros(2))
        done = te or tr
    assert info["time"] == pytest.approx(2.0) and len(info["substeps"]) == 2


def test_decide_at_contact_ends_the_contact_step_at_the_impact_and_keeps_the_episode():
    """The step that first senses contact ends at that control step (the next action is chosen at
    the impact); every other step has frame_skip control steps, the episode the same duration.  A
    constant action makes the same episode either way, bit for bit (only when the agent decides moves)."""
    kw = dict(
        action_mode="gains",
        frame_skip=5,
        task="regulation",
        sensor_delay=2,
        force_filter_hz=200.0,
        force_noise_std=0.05,
    )
    records = {}
    for decide in (False, True):
        env = gym.make("ContactForce-v0", decide_at_contact=decide, **kw)
        env.reset(seed=3)
        counts, contact_step, done, subs = [], None, False, []
        while not done:
            *_, te, tr, info = env.step(np.array([0.7, 1.0, -0.3], dtype=np.float32))
            done = te or tr
            counts.append(len(info["substeps"]))
            subs.extend(info["substeps"])
            if contact_step is None and info["contact_time"] is not None:
                contact_step, tc, t_end = len(counts) - 1, info["contact_time"], info["time"]
        assert tr and not te and info["time"] == pytest.approx(2.0) and sum(counts) == 2000
        records[decide] = subs
        if decide:
            assert t_end == pytest.approx(tc)  # the step ended at the control step that sensed contact
            assert counts[contact_step] == round(tc / 0.001) - 5 * contact_step < 5  # here mid-step
            assert all(c == 5 for k, c in enumerate(counts[:-1]) if k != contact_step)
        else:
            assert set(counts) == {5}
    for a, b in zip(records[False], records[True], strict=True):
        assert all(np.array_equal(a[k], b[k]) for k in a), a["time"]


def test_unsafe_force_terminates_without_nan():
    env = gym.make("ContactForce-v0", action_mode="torque", force_limit=25.0, force_target=5.0)
    env.reset(seed=0)
    done = False
    while not done:
        obs, r, te, tr, info = env.step(np.array([0.0, -1.0]))  # elbow driven into the wall
        done = te or tr
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
    assert te and info["unsafe_force"] and info["reward_termination"] == -50.0


def test_rgb_and_depth_renders_show_the_scene():
    env = gym.make("ContactForce-v0", render_mode="rgb_array", width=320, height=240)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    env.close()
    env = gym.make("ContactForce-v0", render_mode="depth_array", width=160, height=120)
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (120, 160) and depth.dtype == np.float32 and depth.std() > 0
    env.close()


def test_gymnasium_wrappers_work():
    env = gym.wrappers.RecordEpisodeStatistics(gym.make("ContactForce-v0", frame_skip=20))
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, info = env.step(np.zeros(2))
        done = te or tr
    assert info["episode"]["l"] == 100 and np.isfinite(info["episode"]["r"])
