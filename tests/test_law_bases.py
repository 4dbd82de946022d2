"""The classic laws as torque bases (``torque_base="hybrid"``, ``"impedance"``): a zero action is the tuned
baseline's row, bit for bit, through the evaluation's own runner; the defaults are the tuned gains; the law
functions replay the baselines' arithmetic; and what the new presets refuse."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym import actions
from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.agents import Hybrid, Impedance
from rcforce_gym.config import make_config
from rcforce_gym.law_bases import hybrid_v_at, impedance_v_at, sent_v_at
from rcforce_gym.observation import OBS_INDEX
from rcforce_gym.policies.specs import BASE_LAW, TUNED_GAINS, PolicySpec
from rcforce_gym.presets import preset
from rcforce_gym.protocol.scenarios import development_scenarios
from rcforce_gym.running.runner import run_benchmark

CLASSIC = {"hybrid": "ContactForceTorqueHybrid-v0", "impedance": "ContactForceTorqueImpedance-v0"}


@pytest.mark.parametrize("law", sorted(CLASSIC))
def test_default_gains_are_the_tuned_ones(law):
    """The bases' default gains are the rated benchmark's tuned gains of the baseline (tuned.json), exactly."""
    tuned = json.loads(TUNED_GAINS.read_text())["policies"][law]["params"]
    assert tuple(tuned.values()) == actions.BASE_LAW_GAINS[law]


@pytest.mark.parametrize("law", sorted(CLASSIC))
def test_zero_action_is_the_baseline_bit_for_bit(law):
    """Through the evaluation's runner, the preset's zero action (its base-law row) and the tuned baseline give the
    same metrics to the last bit on development episodes of every kind the split holds: the nominal wall, a tilted
    tracking (the normal the hybrid law is not told), the sensor loop at 500 Hz (its frame skip rescaled) and the
    randomized hardware; the step-by-step records too where the runner keeps them (the rated and tilted groups)."""
    wanted = {"dev_rated_regulation", "dev_rated_tilted_tracking_+0.2", "dev_rated_sensor_tracking",
              "dev_rated_hardware"}  # fmt: skip
    scenarios = [s for s in development_scenarios(2) if s.name in wanted]
    assert len(scenarios) == len(wanted)
    env_id = CLASSIC[law]
    base = PolicySpec(law + "_zero", BASE_LAW, {"env_id": env_id, "env_kwargs": preset(env_id).interface(),
                                                 "mode": "torque", "of": "ppo_torque_" + law})  # fmt: skip
    rows = run_benchmark([PolicySpec(law, law, tuned=True), base], scenarios, progress=False)
    by = {}
    for r in rows:
        by.setdefault((r["scenario"], r["seed"]), {})[r["policy"]] = r
    assert len(by) == 5
    for pair in by.values():
        a, b = pair[law], pair[law + "_zero"]
        for key, value in a.items():
            if key in ("policy", "env_id", "episode_return"):
                continue  # the name and the interface differ, and so the return (a decision per 5 ms against 1 ms)
            if isinstance(value, dict):  # the episode's record, step by step
                assert value.keys() == b[key].keys()
                for name, series in value.items():
                    assert np.array_equal(series, b[key][name]), (key, name)
            else:
                assert value == b[key], key


def _random_observation(rng) -> np.ndarray:
    """A float32 observation of mixed magnitudes (both force components nonzero, as on a tilted wall)."""
    scale = rng.choice([1e-3, 1.0, 10.0, 100.0], size=len(OBS_INDEX))
    return (rng.standard_normal(len(OBS_INDEX)) * scale).astype(np.float32)


def test_law_functions_replay_the_baselines():
    """hybrid_v_at and impedance_v_at, given the observation widened to float64, return the baselines' v exactly."""
    env = gym.make("ContactForcePaper-v0")
    hybrid, impedance = Hybrid(env, 7.5, 0.3, 70.0), Impedance(env, 0.3, 21.5, 30.0)
    g = env.unwrapped.position_gains
    rng = np.random.default_rng(5)
    for _ in range(500):
        o = _random_observation(rng)
        x = {n: float(o[i]) for n, i in OBS_INDEX.items()}
        ep = (x["x_des"] - x["x"], x["y_des"] - x["y"])
        ed = (x["x_dot_des"] - x["x_dot"], x["y_dot_des"] - x["y_dot"])
        ef, fd = (x["ef_x"], x["ef_y"]), (x["f_des_x"], x["f_des_y"])
        h = hybrid_v_at(*ep, *ed, x["x_ddot_des"], x["y_ddot_des"], x["x_dot"], x["y_dot"], *ef, x["int_ef_x"],
                        x["int_ef_y"], *fd, 7.5, 0.3, 70.0, 1.0, 0.0, g.ka, g.kv, g.kp)  # fmt: skip
        m = impedance_v_at(*ep, *ed, *ef, *fd, 0.3, 21.5, 30.0, g.ka, g.kv, g.kp)
        assert tuple(hybrid.v(o[None])[0]) == h  # (a zero's sign through the baseline's S product is its BLAS's)
        assert tuple(impedance.v(o[None])[0]) == m and tuple(np.signbit(impedance.v(o[None])[0])) == tuple(
            np.signbit(m)
        )
    # before the force phase (fd = 0) both send a zero with the law's sign, which the full-range map keeps
    o = _random_observation(rng)
    o[[OBS_INDEX["f_des_x"], OBS_INDEX["f_des_y"]]] = 0.0
    assert not np.any(hybrid.v(o[None])[0]) and not np.any(impedance.v(o[None])[0])


def test_sent_v_is_the_paper_interfaces():
    """v as the baselines send it: through the full-range map and back, clipped (and flagged) above 3e4 N, a NaN
    sent as 0 (the baselines' nan_to_num), an infinity as the range's end."""
    assert sent_v_at(5.0e4)[1] and sent_v_at(-5.0e4)[1] and not sent_v_at(2.0e4)[1]
    assert sent_v_at(5.0e4)[0] == pytest.approx(actions.RESIDUAL_V_MAX) and sent_v_at(np.inf)[0] == sent_v_at(5.0e4)[0]
    assert sent_v_at(np.nan) == (0.0, False)
    v = 123.456
    assert sent_v_at(v)[0] == actions.action_to_v(actions.v_to_action(v))  # the baselines' own round trip


def test_refusals():
    """base_law_gains only with a classic torque base; the impedance law's gains positive; no speed governor on a
    law that must stay its baseline."""
    with pytest.raises(ValueError, match="base_law_gains"):
        make_config(action_mode="torque", torque_base="poles", base_law_gains=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="must be > 0"):
        make_config(action_mode="torque", torque_base="impedance", base_law_gains=(0.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="rated_authority"):
        make_config(action_mode="torque", torque_base="hybrid", rated_authority=True, **RATED_ARM)
    assert make_config(action_mode="torque", torque_base="hybrid").law_base_gains == actions.BASE_LAW_GAINS["hybrid"]
    given = make_config(action_mode="torque", torque_base="hybrid", base_law_gains=(5.0, 0.0, 50.0))
    assert given.law_base_gains == (5.0, 0.0, 50.0)
