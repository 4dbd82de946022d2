"""``reward_mode="headline"``: the force term summed over an episode is the headline's squared error, and
``end_after_contact`` ends a training episode a set time after the touch (never an evaluated one)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.measurement.metrics import touch_index
from rcforce_gym.policies.specs import BASE_LAW, PolicySpec
from rcforce_gym.presets import preset
from rcforce_gym.protocol.scenarios import Scenario
from rcforce_gym.reward import RewardWeights, headline_lost_at
from rcforce_gym.running.runner import env_kwargs_for, run_benchmark

ENV_ID = "ContactForceTorqueHybrid-v0"
SCALE = RewardWeights.force_scale  # N: the term is −(e / 2 N)²


def _force_return(task: str, seed: int, **kwargs) -> tuple[float, int, float]:
    """The episode's summed force term at a zero action, its number of decisions and its target force (N)."""
    env = gym.make(ENV_ID, task=task, randomize=True, **RATED_ARM, **kwargs)
    _, info = env.reset(seed=seed)
    target = float(info["force_target"])
    total, steps = 0.0, 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        total += info["reward_force"]
        steps += 1
        if terminated or truncated:
            return total, steps, target


@pytest.mark.parametrize("task", ["regulation", "tracking"])
def test_force_term_sums_to_the_headline_squared_error(task):
    """Σ over the episode's decisions of the force term × frame skip × (2 N)² = −(scored steps) × headline², the
    headline computed by the evaluation's metrics on the same episode (the physics does not read the reward), less the
    approach's ρ target² on each step before the touch (with ρ = 0 the force term is the headline's alone).
    The tolerance is float summation's (1e-9 relative over ~2,000 terms); the errors stay below the 40 N cap."""
    seed = 123
    scenario = Scenario("check", "check", {"task": task, "randomize": True, **RATED_ARM}, (seed,))
    spec = PolicySpec("zero", BASE_LAW, {"env_id": ENV_ID, "env_kwargs": preset(ENV_ID).interface(),
                                         "mode": "torque", "of": "ppo_torque_hybrid"})  # fmt: skip
    row = run_benchmark([spec], [scenario], progress=False, records=("check",))[0]
    record = row["record"]
    touch = touch_index(record["force"])
    scored = len(record["time"]) - 1 - touch  # the steps after the touch
    assert row["terminated"] == 0.0 and scored > 500
    frame_skip = preset(ENV_ID).kwargs["frame_skip"]
    headline_squared = scored * row["rms_error_after_contact_N"] ** 2
    alone, _, _ = _force_return(task, seed, reward_headline_approach=0.0)
    assert alone * frame_skip * SCALE**2 == pytest.approx(-headline_squared, rel=1e-9)
    total, _, target = _force_return(task, seed)  # the default ρ = 0.1 on each step before the touch (1 … touch − 1)
    approach = 0.1 * (touch - 1) * target**2
    assert total * frame_skip * SCALE**2 == pytest.approx(-headline_squared - approach, rel=1e-9)


def test_end_after_contact_ends_training_episodes_only():
    """A training episode ends (truncated) end_after_contact after its touch: its decisions are fewer, its force term
    the same sum up to there; the evaluation's env arguments never carry it (nor the reward mode)."""
    full, full_steps, _ = _force_return("regulation", 7)
    short, short_steps, _ = _force_return("regulation", 7, end_after_contact=0.3)
    assert short_steps < full_steps / 2
    assert short > full  # fewer (negative) terms
    scenario = Scenario("check", "check", {"task": "regulation", **RATED_ARM}, (0,))
    # a training run's env arguments, as its validation hands them to the runner: the reward's never reach the episode
    spec = PolicySpec("zero", BASE_LAW, {"env_id": ENV_ID, "env_kwargs": {**preset(ENV_ID).kwargs,
                                                                          "end_after_contact": 0.5},
                                         "mode": "torque", "of": "ppo_torque_hybrid"})  # fmt: skip
    kwargs = env_kwargs_for(spec, scenario)
    assert "end_after_contact" not in kwargs and "reward_mode" not in kwargs


def test_lost_steps_cost_the_target():
    """A step the headline scores at its target costs min(target, cap)² / (2 N)²; above the cap, the cap's."""
    w = RewardWeights(headline=True, headline_cap=40.0).as_array()
    assert headline_lost_at(20.0, 10.0, w) == pytest.approx(-10.0 * (20.0 / SCALE) ** 2)
    assert headline_lost_at(60.0, 1.0, w) == pytest.approx(-((40.0 / SCALE) ** 2))
