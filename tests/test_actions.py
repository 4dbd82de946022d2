"""The action mappings: learner-friendly defaults, the paper's semantics, their inverses."""

import itertools

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym import actions, control
from rcforce_gym.agents import Parallel, ReactionCompensation
from rcforce_gym.running.rollout import evaluate
from rcforce_gym.vector import ContactForceVectorEnv


@pytest.mark.parametrize(
    "kwargs",
    [
        {"action_mode": "residual"},
        {"action_mode": "gains"},
        {"action_mode": "residual", "residual_base": "reaction_compensation"},
    ],
)
@pytest.mark.parametrize("task", ["regulation", "tracking"])
def test_uniformly_random_actions_do_not_end_episodes_at_the_defaults(kwargs, task):
    """Learner-friendly defaults: at least 19 of 20 random-action episodes survive (frame_skip 10, nominal wall)."""
    n = 20
    envs = ContactForceVectorEnv(n, task=task, frame_skip=10, **kwargs)
    envs.action_space.seed(0)
    envs.reset(seed=0)
    ended, terminated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    while not ended.all():
        _, _, te, tr, _ = envs.step(envs.action_space.sample())
        terminated |= te & ~ended
        ended |= te | tr
    assert (~terminated).sum() >= 19


def test_the_paper_semantics_do_end_random_episodes():
    """What the defaults fix: the paper's full-range v and log-uniform gains are not explorable."""
    for kwargs in (
        {"action_mode": "residual", "residual_base": "none"},
        {"action_mode": "gains", "gains_parametrization": "paper"},
    ):
        envs = ContactForceVectorEnv(10, frame_skip=10, **kwargs)
        envs.action_space.seed(0)
        envs.reset(seed=0)
        terminated = np.zeros(10, dtype=bool)
        for _ in range(200):
            _, _, te, _tr, _ = envs.step(envs.action_space.sample())
            terminated |= te
        assert terminated.sum() >= 8, kwargs


def test_every_poles_action_is_a_stable_law_on_the_estimated_wall():
    """The poles box: continuous and 1 kHz-sampled stability for every corner and interior point."""
    g = control.PositionGains()
    grid = np.linspace(-1, 1, 5)
    for khat in (50.0, 150.0, 600.0):
        for a in itertools.product(grid, grid, grid):
            kfp, kfv, kfi = actions.action_to_pole_gains(np.array(a), khat, g.ka, g.kv, g.kp)
            assert kfp > 0 and kfv > 0 and kfi > 0
            assert kfi < control.max_stable_kfi(kfp, kfv, khat)
            assert control.sampled_loop_stable(kfp, kfv, kfi, khat, 1e-3)


def test_poles_inverse_and_the_papers_gains_inside_the_box():
    g = control.PositionGains()
    a = actions.pole_gains_to_action((1000.0, 5.0, 6000.0), 150.0, g.ka, g.kv, g.kp)
    assert np.all(np.abs(a) < 1)
    np.testing.assert_allclose(
        actions.action_to_pole_gains(a, 150.0, g.ka, g.kv, g.kp), [1000.0, 5.0, 6000.0], rtol=1e-9
    )
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, 3)
        np.testing.assert_allclose(
            actions.pole_gains_to_action(
                actions.action_to_pole_gains(a, 300.0, g.ka, g.kv, g.kp), 300.0, g.ka, g.kv, g.kp
            ),
            a,
            atol=1e-7,
        )


LOOPS = {
    "clean 1 kHz": {},
    "500 Hz, delayed, filtered": {"control_frequency": 500.0, "sensor_delay": 1, "force_filter_hz": 200.0},
}


@pytest.mark.parametrize("loop", list(LOOPS))
def test_the_stiffness_margin_box_is_stable_on_its_own_loop_up_to_the_margin(loop):
    """gains_stiffness_margin m: every action of a grid (ζ between the table's points included) is
    a law whose sampled loop, with the episode's own period, delay and filter, is stable on walls
    of K̂e to m K̂e (also those between the three the table checks), and the box is not empty: its
    fastest law on the clean loop is faster than the paper's ωf (381 rad/s)."""
    m, _g = 8.0, control.PositionGains()
    env = gym.make("ContactForce-v0", action_mode="gains", gains_stiffness_margin=m, **LOOPS[loop]).unwrapped
    env.reset(seed=0)
    alpha = env.core.ep["alpha"][0]
    grid = np.linspace(-1, 1, 7)
    for a in itertools.product(grid, np.linspace(-1, 1, 15), grid):
        kfp, kfv, kfi = env.action_to_gains(np.array(a))
        for ke in 150.0 * np.array([1.0, 2.0, 4.0, 6.0, m]):
            delay = LOOPS[loop].get("sensor_delay", 0)
            assert control.sampled_loop_stable(
                kfp, kfv, kfi, 150.0, env.control_period, ke, sensor_delay=delay, filter_alpha=alpha
            ), (a, ke)
        if a[2] <= 0:  # the inverse map, where the slow pole (p ≤ 3 1/s) is told apart from the fast pair
            np.testing.assert_allclose(env.gains_to_action((kfp, kfv, kfi)), a, atol=1e-7)
    top = env.core.ep["wf_top"][0]
    assert np.all(np.diff(top[:-1]) >= 0) and (top.max() > 381.0) == (loop == "clean 1 kHz")
    # the kernel's law is the public map's
    env.step(np.array([1.0, 0.3, -0.3]))
    np.testing.assert_allclose(env.core.gains[0], env.action_to_gains(np.array([1.0, 0.3, -0.3])), rtol=1e-12)


def test_the_stiffness_margin_keeps_a_fast_low_damping_law_stable_on_a_stiff_wall():
    """The fastest, least damped action (ωf 500 rad/s, ζ 0.5 without a margin) on a wall 6 K̂e:
    the plain box's law is unstable there (the sampled loop's limit is about 308 rad/s) and ends
    the episode; under a margin of 8 the same action is a slower law that regulates."""
    kw = {
        "action_mode": "gains",
        "frame_skip": 5,
        "wall_stiffness": 900.0,
        "stiffness_estimate": 150.0,
        "wall_position": 1.25,
    }

    class Fixed:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([1.0, -1.0, -0.3]), state

    plain = evaluate(Fixed(), kw, [0])[0]
    margin = evaluate(Fixed(), {**kw, "gains_stiffness_margin": 8.0}, [0])[0]
    assert plain.metrics["terminated"]
    assert not margin.metrics["terminated"] and margin.metrics["rms_force_error_N"] < 2.0


def test_the_stiffness_margin_is_checked():
    with pytest.raises(ValueError, match=r"gains_stiffness_margin.*\[1"):
        gym.make("ContactForce-v0", action_mode="gains", gains_stiffness_margin=0.5)
    with pytest.raises(ValueError, match="needs gains_parametrization='poles'"):
        gym.make("ContactForce-v0", action_mode="gains", gains_parametrization="paper", gains_stiffness_margin=8.0)


def test_paper_maps_invert():
    a = np.linspace(-1, 1, 11)
    np.testing.assert_allclose(actions.v_to_action(actions.action_to_v(a)), a, atol=1e-12)
    g = np.array([[100.0, 0.5, 600.0], [1000.0, 5.0, 6000.0], [1e4, 50.0, 6e4]])
    np.testing.assert_allclose(actions.gains_to_action(g), [[-1, -1, -1], [0, 0, 0], [1, 1, 1]], atol=1e-12)
    np.testing.assert_allclose(actions.action_to_gains(actions.gains_to_action(g)), g, rtol=1e-12)


def test_reaction_compensation_base_with_zero_action_is_the_papers_law():
    rc = evaluate(ReactionCompensation, {"task": "tracking", "residual_base": "none"}, [0])[0]
    env = gym.make("ContactForce-v0", task="tracking", residual_base="reaction_compensation")
    env.reset(seed=0)
    forces, done = [], False
    while not done:
        *_, te, tr, info = env.step(np.zeros(2))
        forces.append(info["force_true"][0])
        done = te or tr
    np.testing.assert_allclose(forces, rc.record["force"][1:], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "loop",
    [
        {},
        {
            "control_frequency": 500.0,
            "sensor_delay": 1,
            "force_filter_hz": 200.0,
            "force_noise_std": 0.05,
            "force_bias": (0.02, -0.01),
        },
    ],
)
@pytest.mark.parametrize("task", ["regulation", "tracking"])
@pytest.mark.parametrize("mode", ["residual", "torque"])
def test_poles_base_with_zero_action_is_its_constant_gains_law(loop, task, mode):
    """residual_base="poles" (torque_base="poles") with a zero action is the gains mode's law of
    poles_base_action held constant (same box, same margin), on the clean loop and on the realistic
    sensor's: the same force, up to the float32 observation the base law reads its integral from (≤ 1e-5 N)."""
    kw = {
        "frame_skip": 5,
        "task": task,
        "gains_stiffness_margin": 8.0,
        "randomize": {"wall_stiffness": (50.0, 600.0)},
        **loop,
    }
    base = (0.9, 0.5, 0.2)

    class Fixed:
        def __init__(self, a):
            self.a = np.asarray(a, dtype=np.float32)

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return self.a, state

    law = evaluate(Fixed(base), {**kw, "action_mode": "gains"}, [3])[0]
    on_base = {"action_mode": mode, f"{mode}_base": "poles"}
    corrected = evaluate(Fixed((0.0, 0.0)), {**kw, **on_base, "poles_base_action": base}, [3])[0]
    assert not law.metrics["terminated"] and law.metrics["contact_time_s"] is not None
    np.testing.assert_allclose(corrected.record["force"], law.record["force"], rtol=0, atol=1e-5)
    other = evaluate(Fixed((0.0, 0.0)), {**kw, **on_base}, [3])[0]
    assert np.max(np.abs(other.record["force"] - law.record["force"])) > 0.1  # the base action matters


def test_the_poles_base_is_checked():
    for bad in ((0.0, 0.0), (0.0, 2.0, 0.0), (0.0, float("nan"), 0.0), "fast"):
        with pytest.raises(ValueError, match=r"poles_base_action(\[\d\])? must be (3 numbers|a number) in \[-1, 1\]"):
            gym.make("ContactForce-v0", residual_base="poles", poles_base_action=bad)
    with pytest.raises(ValueError, match="residual_base='poles' .* needs gains_parametrization='poles'"):
        gym.make("ContactForce-v0", residual_base="poles", gains_parametrization="paper")
    with pytest.raises(ValueError, match="torque_base='poles' .* needs gains_parametrization='poles'"):
        gym.make("ContactForce-v0", action_mode="torque", torque_base="poles", gains_parametrization="paper")


def test_torque_poles_base_adds_the_correction_to_the_laws_servo():
    """torque_base="poles": a torque action adds s_τ a to the base law's servo torque (the first control
    step, before the action has moved the arm: same state, same law; that the law drives the servo is
    test_poles_base_with_zero_action_is_its_constant_gains_law)."""
    kw = {"action_mode": "torque", "torque_base": "poles", "torque_scale": 7.0, "frame_skip": 1}
    env, ref = gym.make("ContactForce-v0", **kw).unwrapped, gym.make("ContactForce-v0", **kw).unwrapped
    env.reset(seed=4), ref.reset(seed=4)
    info = env.step(np.array([0.5, -1.0], dtype=np.float32))[-1]
    info_ref = ref.step(np.zeros(2, dtype=np.float32))[-1]
    assert env.torque_action_max == 7.0
    np.testing.assert_allclose(info["torque"] - info_ref["torque"], [3.5, -7.0], rtol=0, atol=1e-9)


def test_torque_servo_base_with_zero_action_is_position_control():
    env = gym.make("ContactForce-v0", action_mode="torque")
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, info = env.step(np.zeros(2))
        done = te or tr
    assert info["force_true"][0] == pytest.approx(150.0 * 0.3, rel=0.01)  # position only pushes to 45 N


def test_public_maps_follow_the_env_options():
    env = gym.make("ContactForce-v0").unwrapped
    assert env.action_to_v(np.array([1.0, -0.5])).tolist() == [100.0, -50.0] and env.v_to_action(50.0) == 0.5
    env = gym.make("ContactForce-v0", action_mode="torque", torque_scale=20.0).unwrapped
    assert env.torque_action_max == 20.0 and env.action_to_torque(np.array([0.5, -1.0])).tolist() == [10.0, -20.0]
    env = gym.make("ContactForce-v0", action_mode="gains", stiffness_estimate=300.0).unwrapped
    np.testing.assert_allclose(env.action_to_gains(env.gains_to_action([1000.0, 5.0, 6000.0])), [1000.0, 5.0, 6000.0])


@pytest.mark.filterwarnings(
    "ignore::rcforce_gym.agents.StabilityWarning"
)  # the gains outside the poles box are also unstable
def test_analytic_residual_policies_need_the_papers_full_range():
    with pytest.raises(ValueError, match="residual_base='none'"):
        Parallel(gym.make("ContactForce-v0"))
    with pytest.raises(ValueError, match="gains_parametrization='paper'"):
        ReactionCompensation(gym.make("ContactForce-v0", action_mode="gains"), kfp=20000.0, kfv=0.1, kfi=10.0)
    # the paper's gains are representable in both gains parametrizations
    for parametrization in ("poles", "paper"):
        ReactionCompensation(gym.make("ContactForce-v0", action_mode="gains", gains_parametrization=parametrization))


def test_action_summary_says_what_an_action_sets_with_its_scale_and_period():
    """The one line evaluate.py prints per learned configuration: tuning, correcting or replacing the law,
    the mode's scale from the env's options (not a default), and the decision period."""
    from rcforce_gym.config import make_config

    line = make_config(action_mode="residual", residual_scale=37.0, frame_skip=4).action_summary()
    assert "replaces the force law from scratch" in line and "37 N · a" in line and "per 4 ms" in line
    line = make_config(
        action_mode="residual",
        residual_base="poles",
        residual_scale=10.0,
        residual_contact_scale=500.0,
        poles_base_action=(1.0, 1.0, -0.3),
        gains_stiffness_margin=8.0,
    ).action_summary()
    assert "corrects" in line and "(10 N free, 500 N loaded)" in line and "[1.0, 1.0, -0.3]" in line and "8 K̂e" in line
    line = make_config(action_mode="torque", torque_base="poles", torque_scale=12.0, frame_skip=5).action_summary()
    assert "corrects" in line and "12 N·m · a" in line and "per 5 ms" in line
    assert "tunes the force law" in make_config(action_mode="gains").action_summary()
    line = make_config(action_mode="torque", torque_base="none", torque_limit=80.0).action_summary()
    assert "raw joint torques: τ = 80 N·m · a" in line
    combos = [{"action_mode": "gains", "gains_parametrization": p} for p in actions.GAINS_PARAMETRIZATIONS]
    combos += [{"action_mode": "residual", "residual_base": b} for b in actions.RESIDUAL_BASES]
    combos += [{"action_mode": "torque", "torque_base": b} for b in actions.TORQUE_BASES]
    lines = [make_config(**kwargs).action_summary() for kwargs in combos]
    assert len(set(lines)) == len(combos)


# --- rated_authority: the action's authority on a rated drive ------------------------------------------------------
_ARM = (0.0005, 0.0, 0.0005)  # a light arm (kg m², M diagonal) on which the drive's rate limit binds
_DRIVE = {"motor": (0.0, 0.0), "limit": (87.0, 87.0), "rate_step": 1.0, "period": 1e-3, "rated": (2.62, 2.62)}


def _authority(qdot, added, base_acc=(0.0, 0.0), inertia=_ARM, **drive):
    d = {**_DRIVE, **drive}
    return actions.rated_authority_at(tuple(qdot), inertia, tuple(base_acc), (0.0, 0.0), tuple(added), d["motor"],
                                      d["limit"], d["rate_step"], d["period"], d["rated"])  # fmt: skip


def test_rated_authority_keeps_what_the_drive_can_take_back_before_the_rated_speed():
    """The stated model: from rest, a torque τ kept as g τ moves the motor by e = min(g τ, τ̇max T) in a period and
    takes e T (1 + e / (2 τ̇max T)) / I of speed to ramp back; g is the largest that keeps that under
    AUTHORITY_SPEED of the rated speed (to the bisection's 2⁻¹⁰ of the window)."""
    limit = actions.AUTHORITY_SPEED * 2.62
    assert _authority((0.0, 0.0), (0.1, -0.1)) == 1.0  # a small torque: all of it
    tau = 10.0
    g = _authority((0.0, 0.0), (tau, 0.0))
    e = -1.0 + np.sqrt(1.0 + 2.0 * limit * _ARM[0] / 1e-3)  # e (1 + e / 2) T / I = limit, τ̇max T = 1 N m
    assert e < 1.0 and abs(g - e / tau) <= 2.0**-10 and g <= e / tau
    # on a joint near the rated speed: the window, 1 up to AUTHORITY_FULL of it, 0 from AUTHORITY_SPEED
    full, none = actions.AUTHORITY_FULL * 2.62, actions.AUTHORITY_SPEED * 2.62
    assert _authority((full, 0.0), (1e-6, 0.0)) == 1.0 and _authority((0.0, -none), (0.0, 0.0)) == 0.0
    halfway = 0.5 * (full + none)
    assert _authority((halfway, 0.0), (-1e-6, 0.0)) == pytest.approx(0.5)  # slowing the joint: the window only
    # a torque the drive has already committed (the motor far from the servo's): the servo's own, g = 0
    assert _authority((2.0, 0.0), (1e-6, 0.0), motor=(80.0, 0.0)) == 0.0
    # the servo's own acceleration counts where it speeds a joint up
    assert _authority((1.0, 0.0), (1.0, 0.0), base_acc=(2000.0, 0.0)) < _authority((1.0, 0.0), (1.0, 0.0))
    # ideal drives keep all of it, whatever the torque and the speed
    ideal = {"limit": (np.inf, np.inf), "rate_step": np.inf, "rated": (np.inf, np.inf)}
    assert _authority((50.0, -50.0), (1e6, -1e6), base_acc=(1e4, 1e4), **ideal) == 1.0


def test_rated_authority_on_ideal_drives_replays_the_map_without_it_bit_for_bit():
    """rated_authority changes nothing on ideal drives (the v1 residual, torque and oracle ids act as their v0):
    every observation, reward and torque of random-action episodes, in each mode it governs."""
    for kwargs in ({"frame_skip": 5}, {"action_mode": "torque", "frame_skip": 10},
                   {"action_mode": "gains", "gains_stiffness_margin": 2.0, "tare_force": True}):  # fmt: skip
        runs = []
        for on in (False, True):
            env = gym.make("ContactForce-v0", rated_authority=on, **kwargs)
            env.action_space.seed(1)
            obs, _ = env.reset(seed=1)
            steps, done = [obs], False
            while not done:  # the whole episode: the approach and the contact
                obs, r, te, tr, info = env.step(env.action_space.sample())
                steps += [obs, np.array([r]), info["torque"]]
                done = te or tr
            runs.append(np.concatenate(steps))
        assert np.array_equal(runs[0], runs[1]), kwargs


def test_rated_authority_sets_the_raw_torque_range_to_the_drives_rating():
    """Raw torques span the rated drive's 87 N m with rated_authority (v0's 100 N m clips its top 13 % always),
    torque_limit where it is lower; without the argument, or on ideal drives, v0's range."""
    from rcforce_gym.actuator import RATED_ARM
    from rcforce_gym.config import make_config

    raw = {"action_mode": "torque", "torque_base": "none", **RATED_ARM}
    assert make_config(**raw).torque_action_max == 100.0
    assert make_config(**raw, rated_authority=True).torque_action_max == 87.0
    assert make_config(**raw, rated_authority=True, torque_limit=60.0).torque_action_max == 60.0
    assert make_config(action_mode="torque", torque_base="none", rated_authority=True).torque_action_max == 100.0
    env = gym.make("ContactForce-v0", **raw, rated_authority=True).unwrapped
    assert env.torque_action_max == 87.0 and env.action_to_torque(np.array([1.0, -0.5])).tolist() == [87.0, -43.5]
    assert "τ = 87 N·m · a" in env.config.action_summary()


def test_the_rated_gains_parametrization_spans_the_rated_arms_gains():
    """gains_parametrization="rated": on a rated drive the raw gains are log-uniform on RATED_GAIN_RANGES (the
    env's law runs the public map's gains, the same arithmetic), which hold the rated arm's tuned RC gains; on
    ideal drives the paper's ranges, as "paper" maps them."""
    from rcforce_gym.actuator import RATED_ARM

    lo, hi = np.array(actions.RATED_GAIN_RANGES).T
    tuned = np.array([5.62, 0.316, 46.4])  # the rated arm's tuned RC (agents/tuning_grids/rated/tuned.json)
    assert np.all((lo < tuned) & (tuned < hi)) and np.all(tuned < np.array(actions.GAIN_RANGES)[:, 0])
    np.testing.assert_allclose(actions.gains_to_action(lo, actions.RATED_GAIN_RANGES), -1.0, atol=1e-12)
    a = np.array([0.3, -0.7, 0.9], dtype=np.float32)
    for arm, ranges in (({}, actions.GAIN_RANGES), (RATED_ARM, actions.RATED_GAIN_RANGES)):
        env = gym.make("ContactForce-v0", action_mode="gains", gains_parametrization="rated", **arm)
        env.reset(seed=0)
        gains = env.step(a)[4]["gains"]
        assert np.array_equal(gains, actions.action_to_gains(a.astype(float), ranges))
        assert np.array_equal(gains, env.unwrapped.action_to_gains(a.astype(float)))
    with pytest.raises(ValueError, match="ranges must be GAIN_RANGES"):
        actions.action_to_gains(a, ((1.0, 2.0),) * 3)
