"""The trained agents that ship in agents/trained: three seeds per configuration, within budget,
and none that terminates or passes the drives' limits on quick versions of the rated benchmark's hardest splits."""

import json

import numpy as np
import pytest
from conftest import shipped_agents

from rcforce_gym.actuator import FRANKA_RESEARCH_3
from rcforce_gym.measurement.statistics import configuration_of
from rcforce_gym.policies.specs import learned_spec
from rcforce_gym.protocol.scenarios import benchmark_scenarios
from rcforce_gym.running.runner import run_benchmark

SHIPPED = shipped_agents()  # every agent the repository ships, checked: else the cases below would skip
CONFIGURATIONS = {}
for _name in SHIPPED:
    CONFIGURATIONS.setdefault(configuration_of(_name), []).append(_name)
#: one configuration per approach: tuning the law's gains, correcting the tuned law with joint torques, the same
#: correction with memory, and torques from scratch on the position servo
REQUIRED = {"ppo_gains", "ppo_torque_poles", "ppo_memory", "ppo_torque"}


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
def test_the_corrections_and_the_torque_agents_finish_the_hardest_splits_within_the_drives_limits():
    """Quick versions of the rated benchmark's hardest randomized splits (the first 3 test episodes of the
    out-of-range walls and of the randomized hardware), every shipped agent but the gains agents (whose faster laws
    end 3 of those 300 episodes ✗ in the --full run, as the README's table says): none terminates (past the rated
    speed, an unsafe force or an unstable simulation), every motor torque and joint speed within the drives'
    ratings, every episode reaches the wall (evaluate.py runs the full set; the tracking tasks on the tilted wall
    and the realistic sensor, where most agents end ✗, are in its table)."""
    keep = {"rated_randomized_ood", "rated_hardware"}
    scenarios = [s for s in benchmark_scenarios("headline", episodes=3) if s.name in keep]
    agents = [p for name, p in SHIPPED.items() if configuration_of(name) != "ppo_gains"]
    assert len(agents) == 9
    rows = run_benchmark([learned_spec(p) for p in agents], scenarios, progress=False)
    assert len(rows) == len(agents) * 6
    ended = [(r["policy"], r["scenario"], r["seed"]) for r in rows if r["terminated"]]
    assert not ended, ended
    assert all(r["peak_torque_Nm"] <= min(FRANKA_RESEARCH_3.torque_limit) + 1e-9 for r in rows)
    assert all(r["peak_joint_speed_rad_s"] <= max(FRANKA_RESEARCH_3.rated_speed) for r in rows)
    assert all(np.isfinite(r["rms_error_after_contact_N"]) for r in rows)  # every episode reached the wall
