"""The protocol: training, the development split and the test split on disjoint seeds; every decision (the
baselines' gains, the agents' checkpoints) made on the development split; every shipped agent trained from a
committed tree, none a failed seed."""

import json
import re

import pytest
from conftest import shipped_agents

from rcforce_gym.policies.specs import TUNED_GAINS
from rcforce_gym.protocol.scenarios import benchmark_scenarios, development_scenarios
from rcforce_gym.protocol.splits import DEVELOPMENT_SEED, HELD_OUT_SEED, TEST_SEED, split_seeds
from rcforce_gym.training.config import VALIDATION_SEED, TrainConfig, resolve

SHIPPED = list(shipped_agents().values())  # every agent the repository ships, checked: else the loops test nothing


def test_the_splits_are_named_and_their_seeds_disjoint():
    test = [s for s in benchmark_scenarios("full", episodes=50) if s.split == "test"]
    dev = development_scenarios(episodes=50)
    assert {s.split for s in benchmark_scenarios("full")} == {"paper", "test"}
    assert {s.split for s in dev} == {"development"} and all(s.name.startswith("dev_") for s in dev)
    # every episode of the test split is drawn from a test seed, every development episode from a development seed:
    # no episode of one is an episode of the other, and neither draws from the ideal arm's held-out range, on which
    # the earlier recipes were compared
    test_seeds = {seed for s in test for seed in s.seeds}
    dev_seeds = {seed for s in dev for seed in s.seeds}
    assert min(test_seeds) >= TEST_SEED
    assert DEVELOPMENT_SEED <= min(dev_seeds) and max(dev_seeds) < HELD_OUT_SEED < TEST_SEED
    assert not test_seeds & dev_seeds
    # within a split, each randomized distribution has its own seeds (the fixed scenarios share the split's one)
    drawn = [s for s in dev if len(s.seeds) > 1]
    assert len({seed for s in drawn for seed in s.seeds}) == sum(len(s.seeds) for s in drawn) == 6 * 50
    with pytest.raises(ValueError, match="split"):
        split_seeds("training", "randomized", 1)
    with pytest.raises(ValueError, match="episodes"):
        split_seeds("test", "randomized", 25_001)


def test_every_test_scenario_has_a_development_twin_on_disjoint_seeds():
    """The twin of test scenario NAME is dev_NAME: the same group and env arguments (its distribution), on
    development seeds; the fixed ones differ in their seed only (their noise and drift), the randomized ones
    have as many episodes as asked."""
    for content in ("full", "headline"):
        test = [s for s in benchmark_scenarios(content, episodes=7) if s.split == "test"]
        dev = {s.name: s for s in development_scenarios(episodes=7)}
        assert len(test) == (15 if content == "full" else 11)
        for s in test:
            twin = dev[f"dev_{s.name}"]
            assert (twin.group, twin.env_kwargs, twin.stiffness_error) == (s.group, s.env_kwargs, s.stiffness_error)
            assert len(twin.seeds) == len(s.seeds) and not set(twin.seeds) & set(s.seeds), s.name
            assert all(DEVELOPMENT_SEED <= seed < HELD_OUT_SEED for seed in twin.seeds)
    # beyond the twins: tracking and the realistic sensor on randomized walls
    extra = set(dev) - {f"dev_{s.name}" for s in benchmark_scenarios("full") if s.split == "test"}
    assert extra == {"dev_rated_randomized_tracking", "dev_rated_randomized_sensor_regulation",
                     "dev_rated_randomized_sensor_tracking"}  # fmt: skip


def test_training_draws_below_the_development_split_and_validates_on_it(tmp_path):
    spec = resolve(TrainConfig(env_id="ContactForceTorquePoles-v0", out=str(tmp_path)))
    # env i of a run starts at the run's seed + i (its generator runs on from there): below the development split
    assert spec.seed + spec.n_envs < DEVELOPMENT_SEED
    assert VALIDATION_SEED == DEVELOPMENT_SEED
    # a run whose envs would reach the development split is refused, naming the seed's range
    with pytest.raises(ValueError, match=r"seed must be in \[0, 499968\]"):
        resolve(TrainConfig(env_id="ContactForceTorquePoles-v0", out=str(tmp_path), seed=DEVELOPMENT_SEED - 8))
    for s in spec.validation_scenarios:
        assert s.split == "development" and DEVELOPMENT_SEED <= min(s.seeds) and max(s.seeds) < TEST_SEED
    for agent in SHIPPED:
        meta = json.loads((agent / "agent.json").read_text())
        config = (agent / "config.yml").read_text()
        n_envs = int(re.search(r"^n_envs: (\d+)$", config, re.MULTILINE).group(1))
        assert meta["seed"] + n_envs < DEVELOPMENT_SEED, agent.name


def test_the_baselines_gains_were_chosen_on_the_development_split():
    doc = json.loads(TUNED_GAINS.read_text())
    assert doc["policies"], "no tuned baseline"
    for name, entry in doc["policies"].items():
        for scenario, seeds in entry["scenarios"].items():
            assert scenario.startswith("dev_"), (name, scenario)
            assert all(DEVELOPMENT_SEED <= s < TEST_SEED for s in seeds), (name, scenario)


@pytest.mark.parametrize("agent", SHIPPED, ids=[p.name for p in SHIPPED])
def test_every_shipped_agent_was_trained_from_a_committed_tree_and_learned(agent):
    meta = json.loads((agent / "agent.json").read_text())
    # a commit, and no uncommitted change in the tree it was trained from
    assert re.fullmatch(r"[0-9a-f]{40}", meta["git_commit"]), meta["git_commit"]
    # not a failed seed: its shipped checkpoint is a trained network, not its initial one
    assert "failed" not in meta
    first = meta["initial_validation"]["timesteps"]
    assert meta["validation"]["timesteps"] > first, (meta["validation"]["timesteps"], first)
    with open(agent / "curve.csv") as fh:
        rows = fh.read().splitlines()[1:]
    assert int(rows[0].split(",")[0]) == first  # the curve's first validation is the initial network's
