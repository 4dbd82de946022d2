"""train.py's machinery on tiny budgets: every algorithm trains, saves, reloads, reproduces."""

import csv
import dataclasses
import json
import math
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

import rcforce_gym
import rcforce_gym.training.config
from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.agents import sb3_models
from rcforce_gym.agents.learned import load_agent
from rcforce_gym.config import make_config
from rcforce_gym.presets import PRESETS
from rcforce_gym.protocol.splits import DEVELOPMENT_SEED, TEST_SEED
from rcforce_gym.training import cli as train_script
from rcforce_gym.training.config import (
    CONDITIONS,
    TrainConfig,
    check_run,
    load_hyperparams,
    part_kwargs,
    resolve,
)
from rcforce_gym.training.run import train

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "sac": {"learning_starts": 50, "batch_size": 32, "buffer_size": 1000},
    "td3": {"learning_starts": 50, "batch_size": 32, "buffer_size": 1000},
    "ppo": {"n_steps": 64, "batch_size": 32, "n_epochs": 1},
}


pytestmark = pytest.mark.integration


def _tiny(algo, out, seed=0, name=None, env_id="ContactForceGains-v0", conditions="task"):
    """A run of 150 env steps (PPO: one rollout), validated at its first step and at its end."""
    cfg = TrainConfig(
        algo=algo,
        env_id=env_id,
        conditions=conditions,
        timesteps=150,
        seed=seed,
        n_envs=6,
        out=str(out),
        name=name,
        overrides=TINY[algo],
        eval_freq=10**6,
        validation_episodes=1,
        final_eval_episodes=0,
        progress_bar=False,
    )
    return train(resolve(cfg))


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    """One tiny PPO run on every training condition, shared by the tests that read a run folder."""
    return _tiny("ppo", tmp_path_factory.mktemp("ppo"), name="cmp", conditions="all")


@pytest.mark.parametrize("algo", ["sac", "td3", "ppo"])
def test_each_algorithm_trains_saves_and_reloads(algo, tmp_path, ppo_run):
    run = ppo_run if algo == "ppo" else _tiny(algo, tmp_path)
    for name in ("config.yml", "agent.json", "policy.safetensors", "normalization.json", "final_policy.safetensors",
                 "final_normalization.json", "model.zip", "final_model.zip", "curve.csv"):  # fmt: skip
        assert (run / name).exists(), name
    assert not list(run.glob("*.pkl")) and not (run / "INCOMPLETE").exists()  # no pickle is written
    meta = json.loads((run / "agent.json").read_text())
    assert meta["seed"] == 0 and meta["algo"] == algo and "torch" in meta["versions"]
    assert meta["samples"] >= 150 and meta["train_seconds"] > 0 and meta["git_commit"]
    assert 0 <= meta["impacts"] <= meta["episodes"]  # the ended training episodes, and those that met the wall
    # PPO's run: every evaluation condition, one env each; the others: one task
    assert len(meta["conditions"]) == (6 if algo == "ppo" else 1)
    config = (run / "config.yml").read_text()
    assert "n_timesteps" not in config and "timesteps: 150" in config  # no stale budget beside the real one
    agent = load_agent(run)
    # the agent acts at the decision period it trained at (its preset's frame skip) and names its id
    gains = PRESETS["ContactForceGains-v0"].kwargs
    assert agent.action_mode == "gains" and agent.env_id == meta["env_id"] == "ContactForceGains-v0"
    assert agent.env_kwargs()["frame_skip"] == gains["frame_skip"]
    # it observes what its preset says (the gains preset: the loop's entries too)
    n_obs = len(rcforce_gym.OBSERVATION_NAMES) + 3 * bool(gains.get("observe_loop"))
    assert agent.actor.architecture.obs_dim == n_obs and agent.env_kwargs().get("observe_loop", False) == (n_obs > 25)
    obs = np.zeros(n_obs, dtype=np.float32)
    action, _ = agent.predict(obs)
    assert action.shape == (3,) and np.all(np.abs(action) <= 1)
    # the numpy forward pass gives SB3's own deterministic predict (squashed or clipped) within 1e-6
    model = sb3_models.algorithm_class(algo).load(run / "model.zip", device="cpu")  # our own file: trusted
    stats = json.loads((run / "normalization.json").read_text())
    batch = np.random.default_rng(0).normal(0.0, 3.0, (64, n_obs)).astype(np.float32)
    normalized = np.clip((batch - stats["mean"]) / np.sqrt(np.array(stats["var"]) + stats["epsilon"]), -10, 10)
    expected, _ = model.predict(normalized.astype(np.float32), deterministic=True)
    fast, _ = agent.predict(batch)
    assert fast.shape == (64, 3) and np.abs(fast - expected).max() < 1e-6


def test_same_seed_same_parameters(tmp_path):
    a, b, c = (load_file(str(_tiny("sac", tmp_path, seed=s, name=n) / "final_policy.safetensors"))
               for s, n in ((0, "a"), (0, "b"), (1, "c")))  # fmt: skip
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert not all(np.array_equal(a[k], c[k]) for k in a)


def test_hyperparameters_resolve_from_yaml_and_overrides(tmp_path):
    hp = load_hyperparams("sac", "ContactForceResidual-v0")
    assert hp["policy"] == "MlpPolicy" and "env_kwargs" not in hp  # the preset sets the env
    spec = resolve(
        TrainConfig(
            algo="td3",
            env_id="ContactForceTorque-v0",
            out=str(tmp_path),
            overrides={"learning_rate": 0.01},
            env_overrides={"torque_scale": 20.0},
        )
    )
    assert spec.hyperparams["learning_rate"] == 0.01 and spec.env_kwargs["torque_scale"] == 20.0
    assert spec.env_id == "ContactForceTorque-v0" and spec.env_kwargs["action_mode"] == "torque"
    assert spec.name.startswith("td3_torque_")
    with pytest.raises(ValueError, match="not an rcforce_gym id"):
        resolve(TrainConfig(env_id="ContactForce-v9", out=str(tmp_path)))
    with pytest.raises(ValueError, match="algorithm"):
        resolve(TrainConfig(algo="dqn", out=str(tmp_path)))


def _force_error_weights(spec):
    return {
        c.name: make_config(**part_kwargs(spec.env_kwargs, c.env_kwargs)).reward_weights.force_error
        for c in spec.conditions
    }


def test_the_gains_yaml_trains_on_the_rated_conditions_with_tilts_from_the_tuned_law(tmp_path):
    spec = resolve(TrainConfig(env_id="ContactForceGains-v0", out=str(tmp_path)))
    # the preset's quadratic force-error term on every rated condition, each on the rated arm
    assert _force_error_weights(spec) == {c: 2.0 for c, _, _ in CONDITIONS["rated_tilted"]}
    assert all(c.make_kwargs["actuator"] == RATED_ARM["actuator"] for c in spec.conditions)
    # the shipped recipe's box and start: stable up to 32 K̂e, PPO from the stable-poles law tuned on the
    # development split (agents/tuning_grids/rated/tuned.json)
    assert spec.env_kwargs["gains_stiffness_margin"] == 32.0
    assert spec.hyperparams["initial_action"] == [-0.9, 1.0, 0.0]
    # its validation episodes are on the development split's seeds
    assert all(s.split == "development" and DEVELOPMENT_SEED <= min(s.seeds) < TEST_SEED
               for s in spec.validation_scenarios)  # fmt: skip


def test_condition_overrides_reach_only_their_condition(monkeypatch, tmp_path):
    bare = {"policy": "MlpPolicy"}
    monkeypatch.setattr("rcforce_gym.training.config.load_hyperparams", lambda algo, env_id: dict(bare))
    spec = resolve(
        TrainConfig(
            out=str(tmp_path),
            env_overrides={"reward_force_error": 2.0},
            condition_overrides={"sensor_tracking": {"reward_force_error": 0.0}},
        )
    )
    assert _force_error_weights(spec) == {
        "regulation": 2.0,
        "tracking": 2.0,
        "torque_limited_regulation": 2.0,
        "torque_limited_tracking": 2.0,
        "sensor_regulation": 2.0,
        "sensor_tracking": 0.0,
    }
    # the command line's override goes over the YAML's train_py block
    monkeypatch.setattr(
        "rcforce_gym.training.config.load_hyperparams",
        lambda algo, env_id: {
            **bare,
            "condition_env_kwargs": {
                "tracking": {"reward_force_error": 1.0},
                "sensor_tracking": {"reward_force_error": 3.0},
            },
        },
    )
    spec = resolve(TrainConfig(out=str(tmp_path), condition_overrides={"sensor_tracking": {"reward_force_error": 0.0}}))
    kw = {c.name: c.env_kwargs.get("reward_force_error") for c in spec.conditions}
    assert kw["tracking"] == 1.0 and kw["sensor_tracking"] == 0.0 and kw["regulation"] is None
    assert "condition_env_kwargs" not in spec.hyperparams
    # one task: the YAML's entry for that task applies, the rest wait for their conditions; a
    # misspelt condition is an error in the YAML and on the command line
    spec = resolve(TrainConfig(out=str(tmp_path), conditions="task", task="tracking"))
    assert [c.env_kwargs.get("reward_force_error") for c in spec.conditions] == [1.0]
    with pytest.raises(ValueError, match="name no training condition"):
        resolve(
            TrainConfig(
                out=str(tmp_path),
                conditions="task",
                condition_overrides={"sensor_tracking": {"reward_force_error": 0.0}},
            )
        )
    monkeypatch.setattr(
        "rcforce_gym.training.config.load_hyperparams",
        lambda algo, env_id: {**bare, "condition_env_kwargs": {"trackign": {"reward_force_error": 1.0}}},
    )
    with pytest.raises(ValueError, match="YAML's condition_env_kwargs"):
        resolve(TrainConfig(out=str(tmp_path)))
    # the module's condition table is left as it was
    assert "reward_force_error" not in CONDITIONS["all"][5][2]


def test_a_run_is_resolved_once_into_a_frozen_spec_that_train_executes(tmp_path):
    """resolve() derives every part of the run (the YAML's train_py options among them); config.yml's
    record is the spec's; train() takes nothing else."""
    spec = resolve(TrainConfig(env_id="ContactForceGains-v0", out=str(tmp_path), seed=3))
    assert spec.run == tmp_path / "ppo_gains_rated_tilted_s3" and spec.frame_stack == 1 and spec.base is None
    assert spec.initial_action == (-0.9, 1.0, 0.0) and spec.normalize and spec.policy == "MlpPolicy"
    assert "initial_action" not in spec.algo_kwargs and spec.algo_kwargs["n_steps"] == 128
    assert spec.interface["frame_skip"] == 5 and "reward_force_error" not in spec.interface
    # the sensor conditions run at 500 Hz: the agent's 5 ms decision period is round(2.5) = 2 control steps
    skips = {c.name: c.make_kwargs["frame_skip"] for c in spec.conditions}
    assert skips["rated_regulation"] == 5 and skips["rated_sensor_tracking"] == 2
    # the rated conditions validate on the development split; per condition on request
    assert spec.validation == "development" and len(spec.validation_scenarios) == 18
    per = resolve(TrainConfig(env_id="ContactForceGains-v0", out=str(tmp_path), seed=3, validation="conditions"))
    assert [s.name for s in per.validation_scenarios] == [c.name for c in per.conditions]
    assert per.validation_scenarios[1].seeds == tuple(range(501_000, 501_004))  # condition k: 500 000 + 1000 k on
    assert check_run(TrainConfig(env_id="ContactForceGains-v0", out=str(tmp_path), seed=3)) == spec.record()
    anchored = resolve(TrainConfig(env_id="ContactForceAnchored-v0", out=str(tmp_path)))
    assert anchored.base == ("adaptive_poles", 0.15) and anchored.conditions[-1].name == "randomized_hardware"
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.seed = 1
    with pytest.raises(TypeError, match="RunSpec"):
        train(TrainConfig(out=str(tmp_path)))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, message",
    [
        (["--timesteps", "-5"], "--timesteps must be >= 1"),
        (["--env-kwargs", "wall_stiffness=-1"], "wall_stiffness"),
        (["--env-kwargs", "foo=1"], "foo"),
        (["--hyperparams", "garbage=1"], "garbage"),
        (["--condition-env-kwargs", "nosuch:wall_stiffness=1"], "name no training condition"),
        (["--condition-env-kwargs", "rated_sensor_tracking:wall_stiffness=-1"], "wall_stiffness"),
        (["--condition-env-kwargs", "reward_force_error=0"], "expects CONDITION:KEY=VALUE"),
        (["--hyperparams", "learning_rate=notanumber"], "learning_rate must be a finite number"),
        (["--algo", "sac", "--timesteps", "2000", "--hyperparams", "learning_starts=2000"], "no gradient step"),
        (["--seed", "-1"], "seed must be an integer in [0, 2**32)"),
        (["--seed", str(2**33)], "seed must be an integer in [0, 2**32)"),
        (["--hyperparams", "n_steps=1.5"], "n_steps must be an integer >= 2"),
        (["--hyperparams", "batch_size=0"], "batch_size must be an integer >= 2"),
        (["--hyperparams", "learning_rate=-1"], "learning_rate must be a finite number in (0, inf]"),
        (["--hyperparams", "learning_rate=.nan"], "learning_rate must be a finite number"),
        (["--hyperparams", "policy=X"], "policy must be 'MlpPolicy'"),
        (["--hyperparams", "policy_kwargs={net_arch: foo}"], "policy_kwargs must be a dict of net_arch"),
        (["--hyperparams", "gamma=2"], "gamma must be a finite number in (0, 1]"),
        (["--hyperparams", "normalize=maybe"], "normalize must be true or false"),
        (["--time-budget", "nan"], "--time-budget must be a finite number"),
        (["--env-kwargs", "control_frequency=0"], "control_frequency"),
        (["--env-kwargs", "frame_skip=0"], "frame_skip must be an integer in [1, 100]"),
        (["--env-kwargs", "randomize=true"], "every training condition sets its own randomize"),
        (["--env-kwargs", "task=tracking"], "every training condition sets its own task"),
        (["--env-kwargs", "torque_limit=50"], "every training condition sets its own torque_limit"),
        (["--env-kwargs", "action_mode=torque"], "the preset sets the action mode"),
        (["--condition-env-kwargs", "rated_regulation:frame_skip=0"], "frame_skip must be an integer in [1, 100]"),
        (["--name", "../x"], "--name must be one plain folder name"),
        (["--name", "/abs"], "--name must be one plain folder name"),
    ],
)
def test_bad_train_arguments_exit_2_with_one_line_and_write_nothing(tmp_path, args, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        train_script.main(["--out", str(tmp_path), "--no-progress", "--time-budget", "5", *args])
    err = capsys.readouterr().err
    assert exit_.value.code == 2, err[-2000:]
    assert message in err.strip().splitlines()[-1]  # the one line that says what is wrong
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "yaml_block, message",
    [({"foo": 1}, "hyperparameter 'foo' is not one of ppo's"), ({"n_steps": "128"}, "n_steps must be an integer")],
)
def test_a_yaml_with_an_unknown_key_or_a_wrong_type_exits_2(tmp_path, capsys, monkeypatch, yaml_block, message):
    real = rcforce_gym.training.config.load_hyperparams
    monkeypatch.setattr(
        rcforce_gym.training.config, "load_hyperparams", lambda algo, env_id: {**real(algo, env_id), **yaml_block}
    )
    with pytest.raises(SystemExit) as exit_:
        train_script.main(["--out", str(tmp_path), "--no-progress"])
    assert exit_.value.code == 2 and message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_an_existing_run_or_an_unusable_out_is_refused_before_anything_is_written(tmp_path, capsys):
    (tmp_path / "ppo_gains_rated_tilted_s0").mkdir()
    (tmp_path / "ppo_gains_rated_tilted_s0" / "agent.json").write_text("{}")
    with pytest.raises(SystemExit) as exit_:
        train_script.main(["--out", str(tmp_path), "--no-progress"])
    assert exit_.value.code == 2 and "is never overwritten" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["agent.json", "ppo_gains_rated_tilted_s0"]
    (tmp_path / "a_file").write_text("")
    for out, message in ((tmp_path / "a_file", "is not a folder"), (Path("/proc/x"), "is not writable")):
        with pytest.raises(SystemExit) as exit_:
            train_script.main(["--out", str(out), "--no-progress"])
        assert exit_.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.slow  # a training process interrupted mid-run: 7 s, the slow tier keeps the default suite under 3 min
def test_an_interrupted_run_leaves_a_folder_that_is_never_loaded_as_a_complete_one(tmp_path):
    """SIGINT in the middle of training: no folder takes the run's name, and the hidden partial one is
    refused by the loader with a message; a rerun with --force replaces a finished run."""
    cmd = [sys.executable, "train.py", "--out", str(tmp_path), "--name", "cut", "--no-progress", "--conditions",
           "task", "--n-envs", "2", "--time-budget", "120", "--eval-freq", "200", "--validation-episodes", "1",
           "--final-eval-episodes", "0", "--hyperparams", "n_steps=64", "batch_size=64"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".cut.partial-*/curve.csv")):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=120)
    assert not (tmp_path / "cut").exists()
    (partial,) = tmp_path.glob(".cut.partial-*")
    assert (partial / "INCOMPLETE").exists()
    with pytest.raises(ValueError, match="unfinished run"):
        load_agent(partial)


def test_the_script_exits_2_with_one_line_in_a_process_of_its_own(tmp_path):
    res = subprocess.run(
        [sys.executable, "train.py", "--out", str(tmp_path), "--no-progress", "--env-kwargs", "wall_stiffness=-1"],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "wall_stiffness" in res.stderr and "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_bare_sb3_zip_is_refused_unless_trusted_or_its_architecture_is_given(tmp_path, ppo_run):
    bare = tmp_path / "bare.zip"
    bare.write_bytes((ppo_run / "model.zip").read_bytes())
    with pytest.raises(ValueError, match="trust_pickle=True"):
        load_agent(bare)
    with pytest.warns(UserWarning, match="frame_skip"):
        agent = load_agent(bare, trust_pickle=True)
    assert agent.env_kwargs() == {"action_mode": "residual"}  # an SB3 zip records no env arguments
    # weights only: the architecture of the run's own agent.json, the statistics from its JSON beside the zip
    (tmp_path / "normalization.json").write_bytes((ppo_run / "normalization.json").read_bytes())
    gains = {"action_mode": "gains", "observe_loop": True, "frame_skip": 10}
    trusted = load_agent(bare, env_kwargs=gains, trust_pickle=True)
    assert trusted.env_kwargs()["frame_skip"] == 10
    shipped = load_agent(ppo_run)
    weights_only = load_agent(bare, env_kwargs=gains, architecture=shipped.actor.architecture, algo="ppo")
    obs = np.random.default_rng(1).normal(0.0, 2.0, (16, 28)).astype(np.float32)
    assert np.array_equal(weights_only.predict(obs)[0], trusted.predict(obs)[0])


def test_loader_errors_name_the_file(tmp_path, ppo_run):
    with pytest.raises(FileNotFoundError, match="missing.zip"):
        load_agent(tmp_path / "missing.zip")
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.zip"):
        load_agent(bad)
    run = tmp_path / "r"
    shutil.copytree(ppo_run, run)
    (run / "normalization.json").write_text("garbage")
    with pytest.raises(ValueError, match="normalization.json"):
        load_agent(run)
    (run / "normalization.json").write_text(json.dumps({"not": "stats"}))
    with pytest.raises(ValueError, match="mean, var, count"):
        load_agent(run)
    (run / "policy.safetensors").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="policy.safetensors"):
        load_agent(run)


def test_the_final_comparison_prints_a_summary_that_fits_and_no_empty_claims_table(tmp_path, capsys, ppo_run):
    from rcforce_gym.training.run import compare_with_baselines

    run = tmp_path / "cmp"
    shutil.copytree(ppo_run, run)
    summary = compare_with_baselines(run, episodes=1)
    out = capsys.readouterr().out
    assert "Headline (N)" in out and "training_scenario" in out
    rows = [line for line in out.splitlines() if line.startswith("│")]
    assert any(line.split("│")[1].strip() == "reaction_compensation" for line in rows)
    assert any(line.split("│")[1].strip() == "cmp" for line in rows)
    assert max(map(len, out.splitlines())) <= 100  # pytest's captured console is rich's 80 columns
    assert "claims" not in out and summary["paper_claims"] == []
    assert {c["configuration"] for c in summary["configurations"]} >= {"reaction_compensation", "cmp"}
    words = " ".join(out.split())  # rich wraps at its width
    assert "cmp: " in words and "one action per" in words  # the agent's action summary
    paired = {p["role"]: p for p in summary["paired_comparisons"]}
    assert set(paired) == {"best classical"}  # a gains agent corrects no law: no base-law row
    assert paired["best classical"]["pairs"] == 1
    text = (run / "evaluation.json").read_text()
    assert str(tmp_path) not in text  # no absolute paths saved


@pytest.mark.slow  # 8.5 s of wall-clock budget: the slow tier keeps the default suite under 3 min
def test_the_time_budget_holds_the_final_validation_too(tmp_path):
    """train_seconds, which counts every validation, the final one included, stays within the budget."""
    budget = 8.0
    cfg = TrainConfig(
        algo="ppo",
        env_id="ContactForceGains-v0",
        conditions="task",
        timesteps=10**7,
        time_budget=budget,
        seed=0,
        n_envs=6,
        out=str(tmp_path),
        overrides=TINY["ppo"],
        eval_freq=300,
        validation_episodes=1,
        final_eval_episodes=0,
        progress_bar=False,
    )
    meta = json.loads((train(resolve(cfg)) / "agent.json").read_text())
    assert 0.5 * budget < meta["train_seconds"] <= budget
    assert meta["samples"] < 10**7  # the budget, not the step count, ended it


def test_initial_action_starts_ppo_at_a_given_law():
    """initial_action (a YAML's train_py block): the fresh policy's deterministic action is
    that action for any observation; other algorithms and out-of-box values are refused."""
    from stable_baselines3 import PPO, SAC

    from rcforce_gym.sb3 import ContactForceSB3VecEnv
    from rcforce_gym.training.run import set_initial_action

    venv = ContactForceSB3VecEnv(2, action_mode="gains", observe_loop=True)
    model = PPO("MlpPolicy", venv, seed=0, device="cpu")
    set_initial_action(model, [0.9, 0.59, -0.3])
    obs = np.random.default_rng(0).normal(0.0, 1.0, (32, 28)).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(action, np.tile([0.9, 0.59, -0.3], (32, 1)), atol=0.05)
    with pytest.raises(ValueError, match=r"in \[-1, 1\]"):
        set_initial_action(model, [1.5, 0.0, 0.0])
    with pytest.raises(ValueError, match="Gaussian actor-critic"):
        set_initial_action(SAC("MlpPolicy", venv, seed=0, device="cpu", buffer_size=10), [0.0, 0.0, 0.0])


def test_a_frame_stacked_agent_sees_at_evaluation_what_it_saw_in_training(tmp_path):
    """frame_stack k: training wraps VecFrameStack over the normalized observations, agent.json
    records k, and the loaded policy rebuilds SB3's stacks from single observations (through
    predict's state, zeros at an episode's start) along a rollout that crosses an episode's end
    (a regulation episode is 400 decisions); a bad k is refused by name."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecFrameStack

    from rcforce_gym.agents.agent_data import LearnedPolicy
    from rcforce_gym.sb3 import ContactForceSB3VecEnv

    cfg = TrainConfig(
        algo="ppo",
        env_id="ContactForceGains-v0",
        timesteps=150,
        seed=0,
        n_envs=6,
        out=str(tmp_path),
        overrides={**TINY["ppo"], "frame_stack": 3},
        conditions="task",
        eval_freq=10**6,
        validation_episodes=1,
        final_eval_episodes=0,
        progress_bar=False,
    )
    run = train(resolve(cfg))
    assert json.loads((run / "agent.json").read_text())["frame_stack"] == 3
    agent = load_agent(run)
    assert agent.frame_stack == 3 and agent.actor.architecture.obs_dim == 3 * 28  # the loop observed
    assert agent.predict(np.zeros(28, dtype=np.float32))[0].shape == (3,)
    from rcforce_gym.policies.specs import loaded_agent as _load

    assert _load(run, "relabelled").frame_stack == 3  # evaluate.py's other label keeps the stack
    stats = agent.normalizer

    class NormalizedObs(VecEnvWrapper):  # VecNormalize's observation transform, frozen statistics
        def reset(self):
            return stats.normalize(self.venv.reset()).astype(np.float32)

        def step_wait(self):
            obs, reward, done, info = self.venv.step_wait()
            return stats.normalize(obs).astype(np.float32), reward, done, info

    def make():
        env = ContactForceSB3VecEnv(3, **agent.env_kwargs())
        env.seed(7)
        return env

    reference_env, env = VecFrameStack(NormalizedObs(make()), 3), make()
    reference, obs = reference_env.reset(), env.reset()
    frame_stack_one = LearnedPolicy(agent.actor, None, agent.env_kwargs())  # acts on a given stack
    state, start, ends = None, np.ones(3, dtype=bool), 0
    rng = np.random.default_rng(0)
    for _ in range(410):
        actions, state = agent.predict(obs, state=state, episode_start=start)
        np.testing.assert_array_equal(state, reference)
        np.testing.assert_array_equal(actions, frame_stack_one.predict(reference)[0])
        step = rng.uniform(-1.0, 1.0, (3, 3))
        reference, _, _, _ = reference_env.step(step)
        obs, _, start, _ = env.step(step)
        ends += int(start.sum())
    assert ends >= 3  # every env began a new episode on the way
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="frame_stack must be an integer >= 1"):
            resolve(TrainConfig(out=str(tmp_path), overrides={"frame_stack": bad}))


def test_a_core_install_without_the_train_extra_gets_one_line_saying_how_to_add_it(monkeypatch, capsys):
    monkeypatch.setattr(train_script, "MISSING", ImportError("No module named 'torch'", name="torch"))
    assert train_script.main(["--seed", "0"]) == 2
    err = capsys.readouterr().err
    assert "torch is not installed" in err and 'pip install "rcforce_gym[train]"' in err


def test_the_stability_box_is_computed_once_per_loop_not_per_reset(monkeypatch):
    """The ``gains_stiffness_margin`` table (an eigenvalue search) is cached by what it depends on (K̂e, the margin,
    the period, the delay, the rounded α, the gains): the cached table is the uncached search's, bit for bit, and
    a reset on a loop already met computes nothing."""
    from rcforce_gym import control
    from rcforce_gym.core import ContactForceCore

    config = make_config(**PRESETS["ContactForceGains-v0"].kwargs, sensor_delay=1, force_filter_hz=200.0)
    core = ContactForceCore(config, 2)
    core.reset(seeds=[0, 1])
    alpha = float(core.ep["alpha"][0])
    step = control.MARGIN_ALPHA_STEP
    rounded = round(max(step, math.floor(alpha / step) * step), 6)  # the cache's key: α rounded down
    uncached = control.fastest_stable_wf(config.fixed["stiffness_estimate"], 8.0, core.period, 1, rounded,
                                         config.position_gains)  # fmt: skip
    assert np.array_equal(core.ep["wf_top"][0], uncached) and np.array_equal(core.ep["wf_top"][1], uncached)
    calls = []
    real = control.fastest_stable_wf
    monkeypatch.setattr(control, "fastest_stable_wf", lambda *a, **k: calls.append(a) or real(*a, **k))
    core.reset(seeds=[2, 3])
    assert calls == [] and np.array_equal(core.ep["wf_top"][0], uncached)


def _poisoned(monkeypatch, which):
    """Validation k (from 1) in ``which`` scores 0.01 N on every episode, its first one terminated: the lowest
    score of the run, with a terminated episode."""
    import rcforce_gym.training.run as run_module

    calls = []
    real = run_module.run_benchmark

    def fake(specs, scenarios, **kw):
        rows = real(specs, scenarios, **kw)
        calls.append(len(rows))
        if len(calls) in which:
            rows = [dict(r, rms_error_after_contact_N=0.01, terminated=i == 0) for i, r in enumerate(rows)]
        return rows

    monkeypatch.setattr(run_module, "run_benchmark", fake)


def _selection_run(tmp_path):
    cfg = TrainConfig(algo="ppo", env_id="ContactForceGains-v0", conditions="task", timesteps=150, seed=0, n_envs=6,
                      out=str(tmp_path), overrides=TINY["ppo"], eval_freq=60, validation_episodes=1,
                      final_eval_episodes=0, progress_bar=False)  # fmt: skip
    run = train(resolve(cfg))
    with open(run / "curve.csv") as fh:
        rows = list(csv.DictReader(fh))
    return run, json.loads((run / "agent.json").read_text()), rows


def test_a_checkpoint_with_a_terminated_validation_episode_is_never_shipped(tmp_path, monkeypatch):
    """The second validation is the run's lowest score, with a terminated episode: the pick is another one;
    curve.csv keeps each validation's score, terminations, episodes and seconds."""
    _poisoned(monkeypatch, which={2})
    _, meta, rows = _selection_run(tmp_path)
    assert len(rows) >= 3 and float(rows[1]["score"]) == 0.01 and rows[1]["terminations"] == "1"
    assert all(r["episodes"] == "1" and float(r["validation_seconds"]) > 0 for r in rows)
    assert meta["feasible_checkpoint"] and meta["validation"]["timesteps"] != int(rows[1]["timesteps"])
    assert meta["validation"]["terminations"] == 0 and meta["validations"] == len(rows)
    assert 0 < meta["validation_share"] < 1 and meta["validation_seconds"] > 0


def test_a_run_without_a_feasible_checkpoint_ships_its_final_weights_flagged(tmp_path, monkeypatch):
    _poisoned(monkeypatch, which=set(range(1, 1000)))
    with pytest.warns(UserWarning, match="no feasible checkpoint"):
        run, meta, rows = _selection_run(tmp_path)
    assert not meta["feasible_checkpoint"] and "final weights" in meta["no_feasible_checkpoint"]
    assert "failed" not in meta and meta["validation"]["timesteps"] == int(rows[-1]["timesteps"])
    best, final = load_file(str(run / "policy.safetensors")), load_file(str(run / "final_policy.safetensors"))
    assert best.keys() == final.keys() and all(np.array_equal(best[k], final[k]) for k in best)


def test_training_without_the_distribution_checks_learns_the_same_weights_bit_for_bit(tmp_path, monkeypatch):
    """train() turns torch.distributions' argument checks off (training_torch: a speed-up of the update and the
    rollouts' forward passes); PPO's numbers are those of a run with them on, bit for bit."""
    import functools

    import torch

    import rcforce_gym.training.run as run_module

    validate = torch.distributions.Distribution._validate_args
    fast = load_file(str(_tiny("ppo", tmp_path, name="fast") / "final_policy.safetensors"))
    assert torch.distributions.Distribution._validate_args == validate  # restored after the run
    checked = functools.partial(run_module.training_torch, validate_distributions=True)
    monkeypatch.setattr(run_module, "training_torch", checked)
    slow = load_file(str(_tiny("ppo", tmp_path, name="checked") / "final_policy.safetensors"))
    assert fast.keys() == slow.keys() and all(np.array_equal(fast[k], slow[k]) for k in fast)


def test_the_run_counts_its_episodes_and_impacts():
    """Each ended training episode counts once, an impact where the env says it touched the wall."""
    from rcforce_gym.training.run import Validation

    counter = Validation.__new__(Validation)
    counter.episodes = counter.impacts = 0
    counter.locals = {"dones": np.array([True, False, True, True]),
                      "infos": [{"touched": True}, {"touched": True}, {"touched": False}, {}]}  # fmt: skip
    counter._count()
    assert (counter.episodes, counter.impacts) == (3, 1)
