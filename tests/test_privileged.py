"""The privileged critic (rcforce_gym.training.privileged): the critic is told the episode's draws, the actor is not."""

import dataclasses
import json

import numpy as np
import pytest
import torch
from gymnasium.utils import seeding
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.agents import sb3_models
from rcforce_gym.agents.learned import load_agent
from rcforce_gym.episode import episode_draw
from rcforce_gym.presets import preset
from rcforce_gym.protocol.distributions import RATED_HARDWARE_RANDOMIZATION
from rcforce_gym.sb3 import ContactForceSB3VecEnv, MixtureVecEnv
from rcforce_gym.training.config import TrainConfig, resolve
from rcforce_gym.training.privileged import (
    PRIVILEGED_NAMES,
    PrivilegedActorCriticPolicy,
    PrivilegedVecEnv,
    actor_index,
)
from rcforce_gym.training.run import train

ENV_ID = "ContactForceTorquePoles-v1"
#: the rated arm's randomized hardware: every group of privileged columns varies
KWARGS = {**preset(ENV_ID).kwargs, **RATED_ARM, "task": "regulation", "randomize": RATED_HARDWARE_RANDOMIZATION}
#: draws without sensor noise, so that an env's episodes replay from its seed alone
NOISELESS = {"wall_stiffness": (50.0, 600.0), "wall_position": (1.1, 1.25), "payload": (0.0, 0.5),
             "force_bias": (-0.05, 0.05), "sensor_delay": (0, 2)}  # fmt: skip
K = len(PRIVILEGED_NAMES)


def _venv(n=4, seed=3, randomize=None):
    env = ContactForceSB3VecEnv(n, **{**KWARGS, **({"randomize": randomize} if randomize else {})})
    env.seed(seed)
    return env


@pytest.mark.parametrize("frames", [1, 2])
def test_the_actor_is_blind_to_the_privileged_columns_and_the_critic_is_not(frames):
    """Perturbing every privileged column (of every stacked frame) leaves the actor's distribution and its
    deterministic action exactly as they were (the same computation on the same columns), and moves the value."""
    venv = PrivilegedVecEnv(_venv())
    env = VecFrameStack(VecNormalize(VecMonitor(venv)), frames) if frames > 1 else VecNormalize(VecMonitor(venv))
    model = PPO(PrivilegedActorCriticPolicy, env, policy_kwargs={"n_actor": venv.n_actor, "net_arch": [16, 16]},
                n_steps=8, batch_size=8, seed=0, device="cpu")  # fmt: skip
    obs = np.concatenate([env.reset(), *(env.step(np.zeros((4, 2)))[0] for _ in range(3))])
    width = venv.n_actor + K
    assert obs.shape == (16, frames * width)
    privileged = np.zeros(obs.shape[1], dtype=bool)
    for f in range(frames):
        privileged[f * width + venv.n_actor : (f + 1) * width] = True
    assert not privileged[actor_index(obs.shape[1], venv.n_actor, K)].any()
    perturbed = obs.copy()
    perturbed[:, privileged] = np.random.default_rng(0).normal(0.0, 3.0, (len(obs), privileged.sum()))
    policy = model.policy
    with torch.no_grad():
        a, b = (torch.as_tensor(x) for x in (obs, perturbed))
        da, db = policy.get_distribution(a).distribution, policy.get_distribution(b).distribution
        assert torch.equal(da.mean, db.mean) and torch.equal(da.stddev, db.stddev)
        assert torch.equal(policy._predict(a, deterministic=True), policy._predict(b, deterministic=True))
        values_a, values_b = policy.predict_values(a), policy.predict_values(b)
    assert (values_a != values_b).all()
    # the actor is a plain MLP on the env's columns: the data format's actor of the env's own observation
    assert policy.mlp_extractor.policy_net[0].in_features == frames * venv.n_actor


def test_the_privileged_columns_after_an_auto_reset_are_the_new_episodes():
    """An env whose episode ends returns its next episode's first observation: its privileged columns are that
    episode's draws (replayed from the env's seed), the terminal observation's the ended episode's."""
    # a mixture: env i's columns from its part's core
    venv = PrivilegedVecEnv(MixtureVecEnv([_venv(1, 3, NOISELESS), _venv(2, 4, NOISELESS)]))
    obs = venv.reset()
    n = venv.n_actor
    stiffness = PRIVILEGED_NAMES.index("wall_stiffness")
    payload = PRIVILEGED_NAMES.index("payload")
    config = venv.cores[0].config
    seeds = (3, 4, 5)  # each part's env j is seeded with its part's seed + j
    draws = []
    for s in seeds:  # the first two episodes' draws of each env, from its seed (no sensor noise: no other draw)
        rng = seeding.np_random(s)[0]
        draws.append([episode_draw(rng, config.ranges, config.fixed)[0] for _ in range(2)])
    np.testing.assert_allclose(obs[:, n + stiffness], [np.log(d[0]["wall_stiffness"] / 300.0) for d in draws],
                               rtol=1e-6)  # fmt: skip
    ended = np.zeros(3, dtype=bool)
    for _ in range(2000):
        obs, _, dones, infos = venv.step(np.zeros((3, 2)))
        for i in np.flatnonzero(dones & ~ended):
            first, second = draws[i]
            assert obs[i, n + stiffness] == pytest.approx(np.log(second["wall_stiffness"] / 300.0), rel=1e-6)
            assert obs[i, n + payload] == pytest.approx(second["payload"] / 0.5, rel=1e-6)
            terminal = infos[i]["terminal_observation"]
            assert terminal.shape == (n + K,)
            assert terminal[n + stiffness] == pytest.approx(np.log(first["wall_stiffness"] / 300.0), rel=1e-6)
        ended |= dones
        if ended.all():
            break
    assert ended.all()
    assert np.isfinite(obs).all()


def test_a_privileged_run_ships_an_actor_that_acts_on_the_evaluations_envs(tmp_path):
    """A short run with ``privileged_critic: true``: the agent loads, observes the env's own columns (its
    statistics cut to them), acts on a plain env, gives the SB3 model's own deterministic action (within 1e-6:
    float32 matrix products of torch and numpy, summed in other orders) and exports to ONNX."""
    cfg = TrainConfig(algo="ppo", env_id=ENV_ID, timesteps=2000, seed=0, n_envs=6, out=str(tmp_path),
                      overrides={"n_steps": 64, "batch_size": 64, "n_epochs": 1, "privileged_critic": True,
                                 "policy_kwargs": {"net_arch": [16, 16]}},
                      eval_freq=10**6, validation="conditions", validation_episodes=1, final_eval_episodes=0, progress_bar=False)  # fmt: skip
    spec = resolve(cfg)
    assert spec.privileged_critic and spec.policy is PrivilegedActorCriticPolicy
    run = train(spec)
    agent = load_agent(run)
    env = ContactForceSB3VecEnv(3, **{**agent.env_kwargs(), "randomize": True})
    n = env.observation_space.shape[0]
    assert agent.actor.architecture.obs_dim == n and agent.normalizer.mean.shape == (n,)
    assert "privileged_critic: true" in (run / "config.yml").read_text()
    model = sb3_models.algorithm_class("ppo").load(run / "model.zip", device="cpu")  # our own file: trusted
    stats = json.loads((run / "normalization.json").read_text())
    env.seed(11)
    obs, rng = env.reset(), np.random.default_rng(0)
    for _ in range(20):
        actions, _ = agent.predict(obs)
        assert actions.shape == (3, 2) and np.isfinite(actions).all()
        normalized = np.clip((obs - stats["mean"]) / np.sqrt(np.array(stats["var"]) + stats["epsilon"]), -10, 10)
        told = np.concatenate([normalized, rng.normal(0.0, 3.0, (3, K))], axis=1).astype(np.float32)
        expected, _ = model.predict(told, deterministic=True)
        assert np.abs(actions - expected).max() < 1e-6
        obs, _, _, _ = env.step(actions)
    ort = pytest.importorskip("onnxruntime")
    from rcforce_gym.agents.onnx_export import export_onnx

    path = export_onnx(agent, tmp_path / "agent.onnx")  # the actor alone, on the env's own observation
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = session.run(["action"], {"observation": obs.astype(np.float32)})[0]
    assert np.abs(got - agent.predict(obs)[0]).max() < 1e-5  # test_onnx's tolerance for the same actor


@pytest.mark.parametrize("frames", [1, 3])
def test_the_snapshot_cuts_the_live_statistics_to_the_actors_columns(frames):
    """policy_of on a live model behind VecNormalize (and VecFrameStack) keeps the first n_actor entries of its
    statistics, so the snapshot on the env's own observations (its stack rebuilt from them) acts as the model on
    the normalized, stacked privileged ones (within 1e-6: torch's and numpy's float32 products)."""
    venv = PrivilegedVecEnv(_venv())
    n, norm = venv.n_actor, VecNormalize(VecMonitor(venv))
    env = VecFrameStack(norm, frames) if frames > 1 else norm
    model = PPO(PrivilegedActorCriticPolicy, env, policy_kwargs={"n_actor": n, "net_arch": [8]}, n_steps=8,
                batch_size=8, seed=0, device="cpu")  # fmt: skip
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(30):  # statistics of their own
        env.step(rng.uniform(-1, 1, (4, 2)))
    norm.training = False
    policy = sb3_models.policy_of(model, norm, preset(ENV_ID).kwargs, "snapshot", frames, ENV_ID)
    np.testing.assert_array_equal(policy.normalizer.mean, norm.obs_rms.mean[:n])
    np.testing.assert_array_equal(policy.normalizer.var, norm.obs_rms.var[:n])
    stacked, state, start = env.reset(), None, np.ones(4, dtype=bool)
    for _ in range(10):
        expected, _ = model.predict(stacked, deterministic=True)
        actions, state = policy.predict(norm.get_original_obs()[:, :n], state, episode_start=start)
        assert np.abs(actions - expected).max() < 1e-6
        stacked, _, start, _ = env.step(expected)


def test_a_privileged_critic_is_refused_where_it_does_not_apply(tmp_path):
    with pytest.raises(ValueError, match="privileged_critic .* needs PPO"):
        sac = TrainConfig(algo="sac", env_id="ContactForceTorque-v0", out=str(tmp_path))
        resolve(dataclasses.replace(sac, overrides={"privileged_critic": True}))
    with pytest.raises(ValueError, match="privileged_critic must be true or false"):
        resolve(TrainConfig(env_id=ENV_ID, out=str(tmp_path), overrides={"privileged_critic": "yes"}))
    with pytest.raises(ValueError, match="n_actor"):
        actor_index(50, 28, K)
