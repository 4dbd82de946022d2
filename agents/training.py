"""Training of SB3 agents on ContactForce-v0 (the importable core of ``train.py``).

A run folder holds: ``config.yml`` (the resolved configuration), ``agent.json`` (algorithm, seed,
the env arguments the agent acts in, package versions), ``model.zip`` and ``vecnormalize.pkl``
(final), ``best_model.zip`` and ``best_vecnormalize.pkl`` (EvalCallback's best),
``checkpoints/``, ``tb/`` (TensorBoard), ``evaluations.npz`` and ``evaluation.json`` (the agent
beside the analytic baselines, from the evaluate harness).
"""

from __future__ import annotations

import copy
import json
import platform
import time
from dataclasses import dataclass, field
from importlib import metadata, resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .learned import AGENT_FILE, BEST_STATS_FILE, MODEL_FILE, STATS_FILE, algorithm_class

ENV_ID = "ContactForce-v0"
#: keys of a hyperparameter block that are not arguments of the SB3 algorithm
NON_ALGO_KEYS = ("n_timesteps", "policy", "normalize", "n_envs", "env_kwargs", "noise_type", "noise_std")
#: env arguments that define how an agent acts (kept for evaluation); the rest define the scenario
INTERFACE_KWARGS = ("action_mode", "frame_skip", "torque_limit")
PACKAGES = ("rcforce_gym", "gymnasium", "mujoco", "numpy", "stable_baselines3", "torch")


@dataclass
class TrainConfig:
    """What to train.

    Attributes:
        algo: "sac" (default), "td3" or "ppo".
        action_mode: "gains" (tune the force law), "residual" (replace it: v) or "torque".
        task: "regulation" or "tracking".
        randomize: train on the randomized benchmark (wall, stiffness, target, start, noise).
        timesteps: environment steps; None takes the YAML's n_timesteps.
        seed: one seed for the env, the networks and the evaluation.
        n_envs: parallel environments; None takes the YAML's.
        out: parent folder of the run folder.
        name: run folder name; default "{algo}_{action_mode}_{task}[_rand]_s{seed}".
        overrides: hyperparameters that replace the YAML's (e.g. {"learning_rate": 1e-3}).
        env_overrides: environment arguments that replace the YAML's env_kwargs.
        eval_freq: environment steps between EvalCallback evaluations (per env).
        eval_episodes: episodes per evaluation.
        checkpoint_freq: environment steps between checkpoints (per env).
        final_eval_episodes: episodes of the final comparison with the baselines.
        progress_bar: show SB3's progress bar.
    """

    algo: str = "sac"
    action_mode: str = "gains"
    task: str = "regulation"
    randomize: bool = False
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    out: str = "runs"
    name: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    env_overrides: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 5000
    eval_episodes: int = 5
    checkpoint_freq: int = 25000
    final_eval_episodes: int = 10
    progress_bar: bool = True


def hyperparams_file(algo: str, action_mode: str) -> Path:
    return Path(str(resources.files("agents") / "hyperparams" / f"{algo}_{action_mode}.yml"))


def load_hyperparams(algo: str, action_mode: str) -> dict[str, Any]:
    """The YAML's ``default`` block updated by its ``ContactForce-v0`` block."""
    path = hyperparams_file(algo, action_mode)
    if not path.exists():
        raise FileNotFoundError(f"no hyperparameter file {path} for algo={algo!r}, action_mode={action_mode!r}")
    data = yaml.safe_load(path.read_text())
    merged = copy.deepcopy(data.get("default", {}))
    merged.update(copy.deepcopy(data.get(ENV_ID, {})))
    return merged


def resolve(cfg: TrainConfig) -> dict[str, Any]:
    """The full configuration of a run: hyperparameters, env arguments, budget, seed."""
    algorithm_class(cfg.algo)  # validates the name
    hp = load_hyperparams(cfg.algo, cfg.action_mode)
    hp.update(cfg.overrides)
    env_kwargs = dict(hp.pop("env_kwargs", {}) or {})
    env_kwargs.update({"action_mode": cfg.action_mode, "task": cfg.task, "randomize": bool(cfg.randomize)})
    env_kwargs.update(cfg.env_overrides)
    timesteps = int(cfg.timesteps if cfg.timesteps is not None else hp.get("n_timesteps", 100_000))
    n_envs = int(cfg.n_envs if cfg.n_envs is not None else hp.get("n_envs", 1))
    if timesteps <= 0 or n_envs <= 0:
        raise ValueError(f"timesteps and n_envs must be positive, got {timesteps} and {n_envs}")
    name = cfg.name or f"{cfg.algo}_{cfg.action_mode}_{cfg.task}{'_rand' if cfg.randomize else ''}_s{cfg.seed}"
    return {
        "name": name,
        "algo": cfg.algo,
        "seed": int(cfg.seed),
        "timesteps": timesteps,
        "n_envs": n_envs,
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "hyperparams": hp,
        "eval_freq": cfg.eval_freq,
        "eval_episodes": cfg.eval_episodes,
        "checkpoint_freq": cfg.checkpoint_freq,
        "final_eval_episodes": cfg.final_eval_episodes,
    }


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def make_vec_env(env_kwargs, n_envs: int, seed: int, normalize: bool, training: bool, gamma: float = 0.99):
    """``n_envs`` envs on one batched core (:class:`rcforce_gym.sb3.ContactForceSB3VecEnv`), env i
    seeded with ``seed`` + i, with episode statistics (``VecMonitor``) and optionally ``VecNormalize``."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from rcforce_gym.sb3 import ContactForceSB3VecEnv

    venv = ContactForceSB3VecEnv(n_envs, **env_kwargs)
    venv.seed(seed)
    venv = VecMonitor(venv)
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=training, training=training, gamma=gamma)
    return venv


def _algo_kwargs(hp: dict[str, Any], n_actions: int) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in NON_ALGO_KEYS}
    if hp.get("noise_type"):
        from stable_baselines3.common.noise import NormalActionNoise

        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type {hp['noise_type']!r} is not supported; use 'normal'")
        std = float(hp.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), std * np.ones(n_actions))
    return kwargs


def train(cfg: TrainConfig) -> Path:
    """Train one agent; return its run folder."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.utils import set_random_seed

    conf = resolve(cfg)
    run = Path(cfg.out) / conf["name"]
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.yml").write_text(yaml.safe_dump(conf, sort_keys=False))
    # one seeding block: python, numpy, torch and the envs all derive from conf["seed"]
    torch.set_num_threads(1)
    set_random_seed(conf["seed"])
    hp = conf["hyperparams"]
    normalize = bool(hp.get("normalize", True))
    gamma = float(hp.get("gamma", 0.99))
    venv = make_vec_env(conf["env_kwargs"], conf["n_envs"], conf["seed"], normalize, training=True, gamma=gamma)
    eval_env = make_vec_env(conf["env_kwargs"], conf["eval_episodes"], conf["seed"] + 10_000, normalize, training=False,
                            gamma=gamma)  # fmt: skip

    class SaveStatsOnBest(BaseCallback):
        """Keep the VecNormalize statistics that go with best_model.zip."""

        def _on_step(self) -> bool:
            if normalize:
                self.model.get_vec_normalize_env().save(str(run / BEST_STATS_FILE))
            return True

    per_env = max(1, conf["n_envs"])
    callbacks = CallbackList(
        [
            EvalCallback(
                eval_env,
                n_eval_episodes=conf["eval_episodes"],
                eval_freq=max(1, conf["eval_freq"] // per_env),
                best_model_save_path=str(run),
                log_path=str(run),
                deterministic=True,
                callback_on_new_best=SaveStatsOnBest(),
                verbose=0,
            ),
            CheckpointCallback(
                save_freq=max(1, conf["checkpoint_freq"] // per_env),
                save_path=str(run / "checkpoints"),
                save_vecnormalize=normalize,
            ),
        ]
    )
    algo_cls = algorithm_class(conf["algo"])
    model = algo_cls(
        hp.get("policy", "MlpPolicy"),
        venv,
        seed=conf["seed"],
        device="cpu",
        verbose=0,
        tensorboard_log=str(run / "tb"),
        **_algo_kwargs(hp, venv.action_space.shape[0]),
    )
    start = time.time()
    model.learn(total_timesteps=conf["timesteps"], callback=callbacks, progress_bar=cfg.progress_bar)
    wall = time.time() - start
    model.save(run / MODEL_FILE)
    if normalize:
        venv.save(str(run / STATS_FILE))
    agent = {
        "name": conf["name"],
        "algo": conf["algo"],
        "seed": conf["seed"],
        "env_kwargs": {k: v for k, v in conf["env_kwargs"].items() if k in INTERFACE_KWARGS},
        "train_env_kwargs": conf["env_kwargs"],
        "timesteps": conf["timesteps"],
        "control_steps": conf["timesteps"] * int(conf["env_kwargs"].get("frame_skip", 1)),
        "train_seconds": round(wall, 1),
        "versions": package_versions(),
    }
    (run / AGENT_FILE).write_text(json.dumps(agent, indent=2))
    venv.close()
    eval_env.close()
    return run


def compare_with_baselines(run: str | Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    """Evaluate the run's agent beside the analytic baselines on its training scenario."""
    from .evaluation import compare_on_scenario

    run = Path(run)
    conf = yaml.safe_load((run / "config.yml").read_text())
    scenario = {k: v for k, v in conf["env_kwargs"].items() if k not in INTERFACE_KWARGS}
    seeds = list(range(seed + 100_000, seed + 100_000 + episodes))  # held out from training's seeds
    summary = compare_on_scenario(run, scenario, seeds)
    (run / "evaluation.json").write_text(json.dumps(summary, indent=2, allow_nan=False))
    return summary
