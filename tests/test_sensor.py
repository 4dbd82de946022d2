"""The force/torque sensor model: delay, bias, low-pass, noise, saturation, and how the env uses it."""

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from agents import ReactionCompensation
from rcforce_gym import sensor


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
@pytest.mark.filterwarnings("ignore::agents.StabilityWarning")  # 7 steps at 500 Hz: RC ends unstable, the delay holds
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
        sensed, state.head[0] = sensor.sensor_step(np.array([[10.0, 0.0]]), zeros, np.zeros(n), state.noise_block,
                                                   state.noise_pos, alpha, state.filtered, state.delay_line,
                                                   state.head[0], np.zeros(n, dtype=np.int64))  # fmt: skip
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
    sensed, _ = sensor.sensor_step(np.array([[3e4, -3e4]]), np.zeros((1, 2)), np.zeros(1), state.noise_block,
                                   state.noise_pos, np.ones(1), state.filtered, state.delay_line, 0,
                                   np.zeros(1, dtype=np.int64))  # fmt: skip
    assert sensed.tolist() == [[sensor.SENSOR_RANGE, -sensor.SENSOR_RANGE]]


def test_metrics_and_reward_use_the_true_force():
    """The episode record (hence the metrics) holds the true normal force, not the biased reading."""
    from agents import Parallel
    from rcforce_gym.rollout import evaluate

    biased = evaluate(Parallel, {"task": "regulation", "force_bias": (0.2, 0.0), "residual_base": "none"}, [0])[0]
    sensed, true, _, _ = _episode(force_bias=(0.2, 0.0))
    assert biased.metrics["contact_time_s"] is not None
    force = biased.record["force"]
    assert force[0] == 0.0 and force.max() > 20.0  # true: zero in free space, where the sensor reads 0.2 N
    assert np.all(sensed[:, 0] - true[:, 0] == pytest.approx(0.2, abs=1e-12))


def test_reaction_compensation_winds_up_on_a_biased_sensor():
    """Before contact fd = 0, so ef = −bias, and the paper's kfi = 6000 1/s integrates it in free space."""
    from rcforce_gym.rollout import evaluate

    biased = evaluate(ReactionCompensation, {"task": "regulation", "force_bias": (0.05, 0.0), "residual_base": "none"}, [0])[0]
    assert biased.metrics["terminated"] or biased.metrics["rms_tangential_error_m"] > 0.01
