"""Training's checkpoint selection: the development validation's scenarios and seeds, the pick that never takes
a checkpoint with a terminated episode, and the candidate joined to each scenario as the evaluation joins an
agent."""

import pytest

from rcforce_gym.agents.agent_data import shipped_agent_dirs
from rcforce_gym.protocol.scenarios import development_scenarios
from rcforce_gym.protocol.splits import DEVELOPMENT_SEED, TEST_SEED
from rcforce_gym.training.config import TrainConfig, resolve
from rcforce_gym.training.selection import DEVELOPMENT_VALIDATION_EPISODES, best_checkpoint, development_validation


def _row(score, terminations):
    return {"timesteps": 0, "score": score, "terminations": terminations, "episodes": 102}


def test_the_pick_is_the_lowest_score_among_validations_without_a_terminated_episode():
    # the lowest score of all (0.5 N) had a terminated episode: never picked, however low
    rows = [_row(3.0, 0), _row(0.5, 1), _row(1.9, 0), _row(1.2, 3), _row(1.9, 0), _row(2.5, 0)]
    assert best_checkpoint(rows) == 2  # the earliest of the equal feasible 1.9 N
    assert best_checkpoint([_row(0.1, 1), _row(0.2, 2)]) is None  # none feasible: the run says so
    assert best_checkpoint([]) is None
    assert best_checkpoint([_row(9.0, 0), _row(0.1, 1)]) == 0


def test_the_development_validation_covers_every_development_scenario_in_at_least_100_episodes():
    scenarios = development_validation()
    names = [s.name for s in development_scenarios()]
    assert [s.name for s in scenarios] == names  # every development scenario, both tasks, tilts, sensor, hardware
    assert {"dev_rated_tilted_tracking_+0.4", "dev_rated_randomized_ood", "dev_rated_hardware",
            "dev_rated_randomized_sensor_tracking", "dev_rated_sensor_regulation"} <= set(names)  # fmt: skip
    total = sum(len(s.seeds) for s in scenarios)
    assert DEVELOPMENT_VALIDATION_EPISODES == 100 and 100 <= total <= 110
    for s, twin in zip(scenarios, development_scenarios(1), strict=True):
        assert s.env_kwargs == twin.env_kwargs and s.split == "development"
        # a fixed scenario on its one development seed, a randomized one on the first of its development block
        assert s.seeds[0] == twin.seeds[0] and (len(s.seeds) == 1) == ("randomize" not in s.env_kwargs)
        assert all(DEVELOPMENT_SEED <= seed < TEST_SEED for seed in s.seeds), s.name
    with pytest.raises(ValueError, match=r"validation_episodes of a development validation must be an integer >= 18"):
        development_validation(10)


def test_a_rated_run_validates_on_the_development_split_and_other_conditions_per_condition(tmp_path):
    rated = resolve(TrainConfig(env_id="ContactForceTorquePoles-v1", out=str(tmp_path)))
    assert rated.validation == "development" and rated.validation_scenarios == development_validation()
    assert rated.validation_episodes == sum(len(s.seeds) for s in rated.validation_scenarios) >= 100
    assert rated.eval_freq is None and rated.record()["eval_seconds"] == 60.0  # by the clock, by default
    other = resolve(TrainConfig(env_id="ContactForceTorquePoles-v1", conditions="all", out=str(tmp_path)))
    assert other.validation == "conditions" and [s.name for s in other.validation_scenarios] == [
        c.name for c in other.conditions
    ]
    assert all(len(s.seeds) == 4 for s in other.validation_scenarios)
    for cfg, message in (({"validation": "test"}, "validation must be one of"),
                         ({"validation": "conditions", "validation_episodes": 0}, "per condition must be"),
                         ({"eval_seconds": 0.0}, "eval_seconds must be"), ({"eval_freq": 0}, "eval_freq must be")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            resolve(TrainConfig(env_id="ContactForceTorquePoles-v1", out=str(tmp_path), **cfg))


def test_the_candidate_runs_each_validation_scenario_as_the_evaluation_runs_a_saved_agent():
    """The snapshot's spec (training's) and a saved agent's (the evaluation's) give the runner the same env
    arguments on every development scenario: the agent's interface joined to the scenario's."""
    from rcforce_gym.policies.specs import learned_spec, loaded_agent
    from rcforce_gym.running.runner import env_kwargs_for
    from rcforce_gym.training.run import candidate_spec

    folder = next(p for p in shipped_agent_dirs() if p.name.startswith("ppo_torque_poles"))
    saved, live = learned_spec(folder), candidate_spec(loaded_agent(folder))
    for s in development_validation():
        joined = env_kwargs_for(live, s)
        assert joined == env_kwargs_for(saved, s), s.name
        assert joined["action_mode"] == "torque" and joined["torque_base"] == "poles"  # the interface is there
