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


def _v0_of(env_id: str) -> str:
    return env_id.replace("-v1", "-v0")


def test_a_random_action_survives_the_rated_arm_on_the_v1_not_the_v0():
    """The learner presets on the rated arm (RATED_ARM over their arguments), 20 episodes each of uniformly random
    actions: v0 ends every one at the rated speed (the gains and the rated ids here, every learner id in the slow
    test), v1 (rated_authority, the rated arm's box) survives at least 19."""
    from rcforce_gym.random_policy import random_survival

    for env_id in ("ContactForceGains-v1", "ContactForceRated-v1"):
        assert random_survival(_v0_of(env_id), rated=True)[0] == 0, env_id
        assert random_survival(env_id, rated=True)[0] >= 19, env_id


@pytest.mark.slow  # 23 presets x 40 random episodes: about 15 s
def test_every_learner_preset_has_a_v1_that_a_random_action_survives_on_the_rated_arm():
    """Every preset a random action explores on the ideal arm (>= 19 of 20 survive: the learner presets) has a v1,
    and on the rated arm at least 19 of 20 random episodes survive on it (and on ContactForceRated-v1); the
    reference's table (random_policy.MEASURED) is what they do, to an episode (a chaotic episode may end otherwise
    on another CPU)."""
    from rcforce_gym.random_policy import MEASURED, measure

    measured = measure()
    assert list(measured) == list(MEASURED) == list(PRESETS)
    for env_id, (own, _, rated, _) in measured.items():
        assert abs(own - MEASURED[env_id][0]) <= 1 and abs(rated - MEASURED[env_id][2]) <= 1, env_id
        learner = own >= 19 and env_id.endswith("-v0") and env_id != "ContactForce-v0"
        if learner or env_id == "ContactForceRated-v0":
            v1 = env_id.replace("-v0", "-v1")
            assert v1 in PRESETS and measured[v1][2] >= 19, env_id
    assert measured["ContactForce-v0"][0] >= 19 and measured["ContactForceRated-v1"][2] >= 19  # its v1 on the rated arm


def test_a_v1_keeps_its_v0_and_changes_only_the_rated_arms_arguments():
    """Each v1 is its v0's arguments with rated_authority (and the rated arm's box or base law, or the anchor's
    rated ranges) over them; the v0 stays registered and makes what it made; by_name gives the v0."""
    from rcforce_gym.presets import V1_CHANGES

    changed = {"rated_authority", "gains_stiffness_margin", "poles_base_action"}
    for v1 in [p for p in PRESETS if p.endswith("-v1")]:
        old, new = PRESETS[_v0_of(v1)].kwargs, PRESETS[v1].kwargs
        assert PRESETS[v1].name == PRESETS[_v0_of(v1)].name and by_name(PRESETS[v1].name).id == _v0_of(v1)
        diff = {k for k in new if old.get(k) != new[k]}
        assert diff <= (changed if v1 != "ContactForceAdaptive-v1" else {"gains_parametrization"}), (v1, diff)
        assert set(old) <= set(new)
    assert {k.replace("-v0", "-v1") for k in V1_CHANGES} | {"ContactForceAdaptive-v1"} == {
        p for p in PRESETS if p.endswith("-v1")
    }
    assert not gym.make("ContactForceGains-v0").unwrapped.config.rated_authority


def test_the_adaptive_anchor_acts_through_its_v1_with_the_gains_the_rated_arm_holds():
    """On the rated arm's soft wall the anchor's identified law (ωf 30 rad/s, ζ 4 on 80 N/m) has kfp ≈ 19, kfi ≈ 34: v1
    sends them (within the float32 action's rounding), v0 clips them to the paper's floors (100, 0.5, 600); on
    the ideal arm both ids give the same gains bit for bit.  Its placement arguments are checked."""
    from rcforce_gym.actuator import RATED_ARM
    from rcforce_gym.agents.adaptive import AdaptivePoles
    from rcforce_gym.presets import ADAPTIVE_ID

    assert AdaptivePoles.env_id == ADAPTIVE_ID == "ContactForceAdaptive-v1"

    def identified_gains(env_id, arm):
        env = gym.make(env_id, wall_stiffness=80.0, **arm)
        policy = AdaptivePoles(env, action=(-1.0, 1.0, 0.0), identified_wf=30.0, identified_zeta=4.0)
        obs, _ = env.reset(seed=0)
        for _ in range(600):
            obs, _, te, tr, info = env.step(policy.predict(obs)[0])
            if np.isfinite(policy.estimates()[0]) or te or tr:
                break
        obs, *_, info = env.step(policy.predict(obs)[0])
        return info["gains"], policy.estimates()[0]

    v1, estimate = identified_gains("ContactForceAdaptive-v1", RATED_ARM)
    v0, _ = identified_gains("ContactForceAdaptive-v0", RATED_ARM)
    assert 60.0 < estimate < 100.0
    assert v1[0] < 100.0 and v1[2] < 600.0 and np.allclose(v0[[0, 2]], [100.0, 600.0])  # kfp, kfi at v0's floors
    kfp, _, kfi = actions_of_placement(30.0, 4.0, 3.0, float(1.1 ** round(np.log(estimate) / np.log(1.1))))
    np.testing.assert_allclose([v1[0], v1[2]], [kfp, kfi], rtol=1e-5)
    assert np.array_equal(identified_gains("ContactForceAdaptive-v1", {})[0],
                          identified_gains("ContactForceAdaptive-v0", {})[0])  # fmt: skip
    env = gym.make(ADAPTIVE_ID)
    for bad in ({"identified_wf": 20.0}, {"identified_wf": 0.5, "identified_zeta": 2.0},
                {"identified_wf": 20.0, "identified_zeta": float("nan")}):  # fmt: skip
        with pytest.raises(ValueError, match="identified_"):
            AdaptivePoles(env, **bad)


def actions_of_placement(wf, zeta, p, stiffness):
    """RC's gains (kfp, kfv, kfi) that place (ωf, ζ, p) on ``stiffness`` with the servo's position gains."""
    from rcforce_gym import actions
    from rcforce_gym.control import PositionGains

    g = PositionGains()
    return actions.poles_to_gains(wf, zeta, p, stiffness, g.ka, g.kv, g.kp)
