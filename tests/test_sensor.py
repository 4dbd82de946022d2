"""The force/torque sensor model: delay, bias, low-pass, noise, saturation, and how the env uses it."""

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym
from rcforce_gym import sensor
from rcforce_gym.agents import ReactionCompensation


def _episode(**kwargs):
    """RC on the regulation scenario; the per-control-step sensed and true forces (n, 2)."""
    env = gym.make("ContactForce-v0", residual_base="none", **kwargs)
    policy = ReactionCompensation(env)
    obs, info = env.reset(seed=0)
    sensed, true = [info["force"]], [info["force_true"]]
    done = False
    while not done:
        obs, _, te, tr, info = env.step(policy.predict(obs)[0])
        sensed.append(info["force"])
        true.append(info["force_true"])
        done = te or tr
    return np.array(sensed), np.array(true), obs, info


@pytest.mark.parametrize("delay", [1, 3, 7])
@pytest.mark.filterwarnings(
    "ignore::rcforce_gym.agents.StabilityWarning"
)  # 7 steps at 500 Hz: RC ends unstable, the delay holds
def test_delay_is_exactly_k_control_steps(delay):
    sensed, true, _, _ = _episode(sensor_delay=delay, control_frequency=500.0)
    assert np.array_equal(sensed[delay:], true[:-delay])
    assert np.array_equal(sensed[:delay], np.repeat(true[:1], delay, axis=0))  # settled on the first reading
    assert true[:, 0].max() > 15.0  # it went through the impact


def test_bias_shifts_the_reading_exactly():
    bias = (0.05, -0.03)
    sensed, true, obs, _ = _episode(force_bias=bias)
    np.testing.assert_array_equal(sensed - true, np.broadcast_to(np.add(true, bias) - true, true.shape))
    # the observation's force, force error and its integral use the sensed force
    idx = {n: i for i, n in enumerate(rcforce_gym.OBSERVATION_NAMES)}
    assert obs[idx["f_y"]] == pytest.approx(sensed[-1, 1], abs=1e-7)


def test_filter_step_response_is_first_order():
    period, cutoff = 0.001, 50.0
    n = 1
    state = sensor.SensorState.empty(n, 0, 4)
    alpha = sensor.filter_coefficient(np.array([cutoff]), period)
    zeros = np.zeros((n, 2))  # the empty state is settled on a zero reading
    out = []
    for _ in range(200):
        sensed, state.head[0] = sensor.sensor_step(
            np.array([[10.0, 0.0]]),
            zeros,
            np.zeros(n),
            state.noise_block,
            state.noise_pos,
            alpha,
            state.filtered,
            state.delay_line,
            state.head[0],
            np.zeros(n, dtype=np.int64),
        )
        out.append(sensed[0, 0])
    t = period * np.arange(1, 201)
    expected = 10.0 * (1.0 - np.exp(-2.0 * np.pi * cutoff * t))
    assert np.max(np.abs(np.array(out) - expected)) <= 0.01 * 10.0
    np.testing.assert_allclose(out, expected, rtol=1e-12, atol=1e-12)  # exact at the samples (held input)


def test_filter_in_the_env_is_the_first_order_response_of_the_true_force():
    cutoff, period = 100.0, 1 / 1000.0
    sensed, true, _, _ = _episode(force_filter_hz=cutoff)
    a = 1.0 - np.exp(-2.0 * np.pi * cutoff * period)
    y = np.empty_like(true)
    y[0] = true[0]
    for k in range(1, len(true)):
        y[k] = y[k - 1] + a * (true[k] - y[k - 1])
    np.testing.assert_allclose(sensed, y, rtol=0, atol=1e-9)


def test_noise_has_its_std_and_is_reproducible():
    sensed, true, _, _ = _episode(force_noise_std=0.2, contact_threshold=0.1)
    err = sensed - true
    assert err.std() == pytest.approx(0.2, rel=0.05)
    assert abs(err.mean()) < 0.02
    again, _, _, _ = _episode(force_noise_std=0.2, contact_threshold=0.1)
    assert np.array_equal(sensed, again)


def test_reading_saturates_at_the_range():
    state = sensor.SensorState.empty(1, 0, 4)
    sensed, _ = sensor.sensor_step(
        np.array([[3e4, -3e4]]),
        np.zeros((1, 2)),
        np.zeros(1),
        state.noise_block,
        state.noise_pos,
        np.ones(1),
        state.filtered,
        state.delay_line,
        0,
        np.zeros(1, dtype=np.int64),
    )
    assert sensed.tolist() == [[sensor.SENSOR_RANGE, -sensor.SENSOR_RANGE]]


def test_metrics_and_reward_use_the_true_force():
    """The episode record (hence the metrics) holds the true normal force, not the biased reading."""
    from rcforce_gym.agents import Parallel
    from rcforce_gym.running.rollout import evaluate

    biased = evaluate(Parallel, {"task": "regulation", "force_bias": (0.2, 0.0), "residual_base": "none"}, [0])[0]
    sensed, true, _, _ = _episode(force_bias=(0.2, 0.0))
    assert biased.metrics["contact_time_s"] is not None
    force = biased.record["force"]
    assert force[0] == 0.0 and force.max() > 20.0  # true: zero in free space, where the sensor reads 0.2 N
    assert np.all(sensed[:, 0] - true[:, 0] == pytest.approx(0.2, abs=1e-12))


def test_reaction_compensation_winds_up_on_a_biased_sensor():
    """Before contact fd = 0, so ef = −bias, and the paper's kfi = 6000 1/s integrates it in free space."""
    from rcforce_gym.running.rollout import evaluate

    biased = evaluate(
        ReactionCompensation, {"task": "regulation", "force_bias": (0.05, 0.0), "residual_base": "none"}, [0]
    )[0]
    assert biased.metrics["terminated"] or biased.metrics["rms_tangential_error_m"] > 0.01


def test_observe_loop_appends_the_loop_and_changes_nothing_else():
    """observe_loop=True: the observation ends with T (s), the delay (control steps) and the
    filter's α, per episode as randomized; the 25 entries before them are those without it."""
    ranges = {"sensor_delay": (0, 3), "force_filter_hz": (50.0, 400.0)}
    kwargs = dict(action_mode="gains", control_frequency=500.0, randomize=ranges, frame_skip=5)
    plain, looped = gym.make("ContactForce-v0", **kwargs), gym.make("ContactForce-v0", observe_loop=True, **kwargs)
    assert looped.observation_space.shape == (len(rcforce_gym.OBSERVATION_NAMES) + 3,)
    assert looped.unwrapped.observation_names[-3:] == rcforce_gym.LOOP_OBSERVATION_NAMES
    seen = set()
    for seed in range(6):
        a, _ = plain.reset(seed=seed)
        b, _ = looped.reset(seed=seed)
        core = looped.unwrapped.core
        delay, cutoff = int(core.params["sensor_delay"][0]), float(core.params["force_filter_hz"][0])
        seen.add(delay)
        expected = [0.002, delay, 1.0 - np.exp(-2.0 * np.pi * cutoff * 0.002)]
        for _ in range(3):
            assert np.array_equal(a, b[:25]) and looped.observation_space.contains(b)
            np.testing.assert_allclose(b[25:], expected, rtol=1e-6)
            action = np.full(3, 0.2 * seed - 0.5)
            a, *_ = plain.step(action)
            b, *_ = looped.step(action)
    assert len(seen) > 1  # the delay was drawn per episode
    # no filter: α = 1; a bad value names the argument
    obs, _ = gym.make("ContactForce-v0", observe_loop=True).reset(seed=0)
    np.testing.assert_array_equal(obs[25:], np.array([0.001, 0.0, 1.0], dtype=np.float32))
    with pytest.raises(ValueError, match="observe_loop"):
        gym.make("ContactForce-v0", observe_loop="yes")


def test_observe_loop_in_the_batched_interfaces():
    """The vector env and the SB3 adapter (including its terminal and reset observations) carry the loop."""
    from rcforce_gym.sb3 import ContactForceSB3VecEnv
    from rcforce_gym.vector import ContactForceVectorEnv

    venv = ContactForceVectorEnv(3, observe_loop=True, sensor_delay=2)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 28) and venv.single_observation_space.shape == (28,)
    np.testing.assert_array_equal(obs[:, 25:], np.tile(np.float32([0.001, 2.0, 1.0]), (3, 1)))
    sb3 = ContactForceSB3VecEnv(2, observe_loop=True, action_mode="torque", torque_base="none", frame_skip=100)
    sb3.seed(0)
    assert sb3.reset().shape == (2, 28) and sb3.observation_space.shape == (28,)
    for _ in range(25):  # a full-torque push ends the episodes: terminal and fresh observations both carry the loop
        obs, _, dones, infos = sb3.step(np.ones((2, 2)))
        assert obs.shape == (2, 28) and np.all(obs[:, 25] == np.float32(0.001))
        if dones.any():
            assert infos[int(np.flatnonzero(dones)[0])]["terminal_observation"].shape == (28,)
            break
    else:
        raise AssertionError("the push never ended an episode")
