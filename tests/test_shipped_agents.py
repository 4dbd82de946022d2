"""The trained agents that ship in agents/trained, against the fixed-gain baseline."""

import numpy as np
import pytest

from agents.evaluation import HELD_OUT_SEED, Scenario, baseline_specs, learned_spec, run_benchmark, shipped_agent_dirs

SHIPPED = {p.name: p for p in shipped_agent_dirs()}
TUNING_AGENT = "sac_gains_randomized"
EPISODES = 10


def test_the_tuning_and_replacing_agents_ship():
    assert TUNING_AGENT in SHIPPED and "ppo_residual_randomized" in SHIPPED, sorted(SHIPPED)
    for path in SHIPPED.values():
        size = sum(f.stat().st_size for f in path.iterdir())
        assert size < 2_000_000, f"{path} is {size} bytes: ship only the best model and its statistics"


def test_tuning_agent_beats_fixed_gain_reaction_compensation_on_held_out_walls():
    """Held-out seeds of the randomized benchmark (true ke 50–600 N/m, both laws keep K̂e = 150 N/m)."""
    rc = next(s for s in baseline_specs() if s.name == "reaction_compensation")
    agent = learned_spec(SHIPPED[TUNING_AGENT])
    scenario = Scenario("randomized", "randomized", {"task": "regulation", "randomize": True},
                        tuple(range(HELD_OUT_SEED, HELD_OUT_SEED + EPISODES)))  # fmt: skip
    rows = run_benchmark([rc, agent], [scenario], progress=False)

    def values(policy, metric):
        return np.array([r[metric] for r in rows if r["policy"] == policy], dtype=float)

    for metric in ("rms_force_error_N", "overshoot_pct"):
        assert np.nanmean(values(agent.name, metric)) < np.nanmean(values(rc.name, metric)), metric
    assert np.all(np.isfinite(values(agent.name, "rms_force_error_N")))  # every episode reached the wall
    assert values(agent.name, "peak_torque_Nm").mean() <= values(rc.name, "peak_torque_Nm").mean()
    assert values(agent.name, "peak_torque_Nm").max() <= values(rc.name, "peak_torque_Nm").max()
    assert not values(agent.name, "terminated").any()


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_agent_loads_and_acts(name):
    from agents.learned import load_agent

    agent = load_agent(SHIPPED[name])
    obs = np.zeros(25, dtype=np.float32)
    action, _ = agent.predict(obs)
    assert action.shape == ((3,) if agent.action_mode == "gains" else (2,))
