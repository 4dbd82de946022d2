"""The trained agents that ship in agents/trained: three seeds per configuration, within budget,
and none that ever destabilizes, on quick versions of the evaluation's hardest scenarios."""

import json

import numpy as np
import pytest

from rcforce_gym.evaluation.policies import learned_spec, shipped_agent_dirs
from rcforce_gym.evaluation.runner import run_benchmark
from rcforce_gym.evaluation.scenarios import HELD_OUT_SEED, OUT_OF_RANGE, REALISTIC_SENSOR, Scenario
from rcforce_gym.evaluation.statistics import configuration_of
from rcforce_gym.training.config import HARDWARE_RANDOMIZATION

#: the agents shipped today trained for the ideal arm (the benchmark before the rated one): these checks
#: hold them to that arm's hardest scenarios, a 100 N m limit and the realistic sensor without its drift
TORQUE_LIMIT = 100.0
IDEAL_ARM_SENSOR = {k: v for k, v in REALISTIC_SENSOR.items() if k != "force_drift"}

SHIPPED = {p.name: p for p in shipped_agent_dirs()}
CONFIGURATIONS = {}
for _name in SHIPPED:
    CONFIGURATIONS.setdefault(configuration_of(_name), []).append(_name)
#: the tuning agent (gains), the corrections of a stable law (residual and torque on "poles") and the
#: replacing agents (residual; torque, which regulates contact)
REQUIRED = {"ppo_gains", "ppo_residual_poles", "ppo_torque_poles", "ppo_residual", "ppo_torque", "ppo_memory"}


def test_three_seeds_of_each_configuration_ship_each_trained_within_600_s():
    assert REQUIRED <= set(CONFIGURATIONS), sorted(CONFIGURATIONS)
    for config, names in CONFIGURATIONS.items():
        metas = [json.loads((SHIPPED[n] / "agent.json").read_text()) for n in names]
        assert len({m["seed"] for m in metas}) >= 3, config
        for name, meta in zip(names, metas):
            assert meta["train_seconds"] <= 600.0, (name, meta["train_seconds"])
            assert meta["samples"] > 0 and meta["command"].startswith("python train.py") and meta["git_commit"], name
            size = sum(f.stat().st_size for f in SHIPPED[name].iterdir())
            assert size < 2_000_000, f"{name} is {size} bytes: ship only the best model and its statistics"
            assert (SHIPPED[name] / "curve.csv").exists(), name
            # the training-curve figure's reference lines: the analytic laws on the same validation episodes
            refs = meta["validation_baselines"]
            assert set(refs) == {"reaction_compensation", "parallel"} and all(np.isfinite(list(refs.values()))), name


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_agent_loads_and_acts(name):
    from rcforce_gym.agents.learned import load_agent

    agent = load_agent(SHIPPED[name])
    # what it observes: the env's 25 entries, the loop's 3 where it trained with observe_loop, and 6 a
    # control step of its history where it trained with observe_history
    kwargs = agent.env_kwargs()
    n_obs = 25 + 3 * bool(kwargs.get("observe_loop", False)) + 6 * kwargs.get("observe_history", 0)
    assert agent.actor.architecture.obs_dim == n_obs, name
    obs = np.zeros(n_obs, dtype=np.float32)
    action, _ = agent.predict(obs)
    assert action.shape == ((3,) if agent.action_mode == "gains" else (2,))
    assert np.all(np.abs(action) <= 1.0)


@pytest.mark.integration
def test_no_shipped_agent_terminates_where_the_analytic_laws_struggle():
    """Quick versions of the ideal arm's hardest scenarios (the benchmark they trained for), every shipped agent,
    no termination:
    walls out of the training range, the torque limit and the realistic sensor on tracking, and
    the steepest tilt on tracking, and the four held-out hardware episodes where an agent trained on an
    untared sensor went over the force limit before its sensor was tared (evaluate.py runs the full set;
    its table is in the README)."""
    seeds = tuple(range(HELD_OUT_SEED, HELD_OUT_SEED + 4))
    hardware = tuple(HELD_OUT_SEED + 100_000 + k for k in (9, 11, 14, 23))
    hardware_kwargs = {"task": "regulation", "randomize": dict(HARDWARE_RANDOMIZATION)}
    scenarios = [
        Scenario("randomized_ood", "randomized_ood", {"task": "regulation", "randomize": dict(OUT_OF_RANGE)}, seeds),
        Scenario("randomized_hardware", "randomized_hardware", hardware_kwargs, hardware),
        Scenario("torque_limited_tracking", "torque_limited", {"task": "tracking", "torque_limit": TORQUE_LIMIT}, (0,)),
        Scenario("sensor_tracking", "sensor", {"task": "tracking", **IDEAL_ARM_SENSOR}, (0,)),
        Scenario("tilted_tracking_+0.4", "tilted", {"task": "tracking", "wall_normal_angle": 0.4}, (0,)),
    ]
    rows = run_benchmark([learned_spec(p) for p in SHIPPED.values()], scenarios, progress=False)
    assert len(rows) == len(SHIPPED) * (len(seeds) + len(hardware) + 3)
    ended = [(r["policy"], r["scenario"]) for r in rows if r["terminated"]]
    assert not ended, ended
    assert all(np.isfinite(r["rms_force_error_N"]) for r in rows)  # every episode reached the wall
