"""Registered presets: every id makes, passes Gymnasium's checker and runs; the baselines and the
shipped agents act through their ids with nothing else; rl_zoo3 trains a recipe from its conf file alone."""

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import shipped_agents
from gymnasium.utils.env_checker import check_env

import rcforce_gym
from rcforce_gym.agents import Admittance, Hybrid, Impedance, Parallel, PositionOnly, ReactionCompensation, StablePoles
from rcforce_gym.config import make_config
from rcforce_gym.presets import PAPER_ID, PRESETS, STABLE_GAINS_ID, by_name, preset

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("env_id", list(PRESETS))
def test_every_preset_makes_checks_and_runs(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, reward, terminated, _truncated, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(reward) and not terminated
    # the id's arguments are the env's, and make() can still override one
    arguments = env.unwrapped.config.arguments
    own = make_config(**PRESETS[env_id].kwargs).arguments  # some arguments need others (a tool needs an actuator)
    assert all(arguments[k] == own[k] for k in PRESETS[env_id].kwargs)
    assert gym.make(env_id, task="tracking").unwrapped.config.arguments["task"] == "tracking"
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert envs.unwrapped.config.arguments == arguments
    envs.close()


@pytest.mark.parametrize("policy", [PositionOnly, Parallel, ReactionCompensation, Impedance, Admittance, Hybrid])
def test_the_papers_baselines_run_on_the_papers_id_with_no_other_argument(policy):
    env = gym.make(PAPER_ID)
    pol = policy(env)
    assert pol.env_id == PAPER_ID
    obs, _ = env.reset(seed=0)
    for _ in range(200):
        action, _ = pol.predict(obs)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    assert obs[rcforce_gym.OBSERVATION_NAMES.index("x")] > 1.0  # on its way to the wall


def test_stable_poles_runs_on_its_id_and_a_wrong_env_names_the_id():
    env = gym.make(STABLE_GAINS_ID)
    pol = StablePoles(env)
    obs, _ = env.reset(seed=0)
    action, _ = pol.predict(obs)
    assert env.step(action)[4]["gains"][0] > 0
    with pytest.raises(ValueError, match=STABLE_GAINS_ID):
        StablePoles(gym.make("ContactForce-v0"))
    with pytest.raises(ValueError, match=PAPER_ID):
        ReactionCompensation(gym.make("ContactForce-v0"))


def test_every_shipped_agent_names_the_id_of_its_interface():
    for run in shipped_agents().values():  # every agent the repository ships, checked
        meta = json.loads((run / "agent.json").read_text())
        p = preset(meta["env_id"])
        assert meta["name"].startswith(f"{meta['algo']}_{p.name}_s"), run.name
        # its interface is the preset's with its recipe's own env arguments over it (the YAML's env_kwargs)
        from rcforce_gym.training.config import load_hyperparams

        recipe = load_hyperparams(meta["algo"], meta["env_id"]).get("env_kwargs", {})
        expected = make_config(**{**p.interface(), **recipe}).arguments
        assert expected == make_config(**meta["env_kwargs"]).arguments, run.name


def test_preset_lookups_name_the_registered_ids():
    assert by_name("gains").id == "ContactForceGains-v0" and preset("rcforce_gym:ContactForce-v0").name == "default"
    with pytest.raises(ValueError, match="registered: ContactForce-v0"):
        preset("ContactForceGain-v0")
    with pytest.raises(ValueError, match="names: default"):
        by_name("gain")


def test_a_retired_id_makes_nothing_and_names_its_successor(monkeypatch):
    """None is retired yet, so the test retires one: gymnasium.make and make_vec of it raise Gymnasium's
    DeprecatedEnv naming the successor; a table that retires a preset, or names no preset, is refused."""
    from gymnasium.envs.registration import registry
    from gymnasium.error import DeprecatedEnv

    from rcforce_gym import presets

    old = "ContactForceRetired-v0"
    monkeypatch.setattr(presets, "RETIRED", {old: "ContactForceGains-v0"})
    try:
        presets.register_ids()
        message = r"v0 for `ContactForceRetired` is deprecated\. Please use `ContactForceGains-v0` instead"
        with pytest.raises(DeprecatedEnv, match=message):
            gym.make(old)
        with pytest.raises(DeprecatedEnv, match=message):
            gym.make_vec(old, num_envs=2, vectorization_mode="vector_entry_point")
    finally:
        registry.pop(old, None)
    for table in ({"ContactForceGains-v0": "ContactForce-v0"}, {old: "ContactForceGains-v9"}):
        monkeypatch.setattr(presets, "RETIRED", table)
        with pytest.raises(ValueError, match="RETIRED"):
            presets.register_ids()
    assert gym.make("ContactForceGains-v0").unwrapped.config.action_mode == "gains"


@pytest.mark.slow  # 9 s of rl_zoo3 training: the slow tier, beside the other rl_zoo3 checks
def test_rl_zoo_trains_the_gains_recipe_from_its_conf_file_alone(tmp_path):
    """rl_zoo3 applies a conf file's env_kwargs to its training env only; the preset's id carries the
    arguments, so its periodic evaluation runs in the gains mode too (the loop observed: 28 entries;
    an evaluation env in the default mode would crash on the 25-entry observation)."""
    logs = tmp_path / "logs"
    res = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "ContactForceGains-v0", "--gym-packages",
         "rcforce_gym", "--conf-file", str(ROOT / "agents/hyperparams/ppo_gains.yml"), "-n", "256", "--eval-freq",
         "64", "--eval-episodes", "1", "--log-folder", str(logs), "-params", "n_envs:2", "n_steps:64",
         "batch_size:64", "n_epochs:1"],
        cwd=ROOT, check=False, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"},
    )  # fmt: skip
    assert res.returncode == 0, (res.stdout[-2000:], res.stderr[-3000:])
    evaluations = np.load(next(logs.rglob("evaluations.npz")))
    assert len(evaluations["timesteps"]) >= 1 and np.all(np.isfinite(evaluations["results"]))
    args = (next(logs.rglob("args.yml"))).read_text()
    assert "env_kwargs: null" in args or "env_kwargs: {}" in args or "- null" in args
