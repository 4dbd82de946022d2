"""Learned agents: a saved SB3 model, its VecNormalize statistics and its frame stack as a
common-interface policy."""

from __future__ import annotations

import json
import pickle
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from rcforce_gym.presets import DEFAULT_ID, preset

from .base import Policy

ALGORITHMS = ("sac", "td3", "ppo")
#: files of a run folder (see ``agents.training``)
MODEL_FILE, BEST_MODEL_FILE = "model.zip", "best_model.zip"
STATS_FILE, BEST_STATS_FILE = "vecnormalize.pkl", "best_vecnormalize.pkl"
AGENT_FILE = "agent.json"


def check_frame_stack(frame_stack) -> int:
    """``frame_stack`` as a positive int, or ValueError naming it."""
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, (int, np.integer)) or frame_stack < 1:
        raise ValueError(f"frame_stack must be an integer >= 1 (observations stacked; 1 for none), got {frame_stack!r}")
    return int(frame_stack)


def algorithm_class(name: str):
    """The SB3 class of ``name`` ("sac", "td3" or "ppo")."""
    import stable_baselines3 as sb3

    classes = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}
    if name not in classes:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    return classes[name]


class LearnedPolicy(Policy):
    """An SB3 model with the observation normalisation it was trained with.

    Args:
        model: a loaded SB3 model.
        obs_normalizer: a ``VecNormalize`` (its statistics only are used) or None.
        env_kwargs: the interface arguments the agent acts in (action mode, frame skip, ...).
        name: label in tables and plots.
        frame_stack: observations the model sees at once (SB3's ``VecFrameStack`` over the
            normalized observation, oldest first, zeros before the episode's first); 1 for none.
            The history travels in ``predict``'s ``state``: pass back the state it returns, and
            ``episode_start`` True where an episode begins (a ``state`` of None starts every row).
        env_id: the registered id of its interface (``env_kwargs`` adds to that id's arguments).
    """

    def __init__(
        self,
        model,
        obs_normalizer=None,
        env_kwargs: dict[str, Any] | None = None,
        name: str = "learned",
        frame_stack: int = 1,
        env_id: str = DEFAULT_ID,
    ):
        self.model = model
        self.env_id = preset(env_id).id
        self.obs_normalizer = obs_normalizer
        self._env_kwargs = dict(env_kwargs or {})
        self.action_mode = self._env_kwargs.get("action_mode", "residual")
        self.name = name
        self.frame_stack = check_frame_stack(frame_stack)

    def _stack(self, obs: np.ndarray, state, episode_start) -> np.ndarray:
        """The stacked observations (as ``VecFrameStack`` builds them) of one or a batch of envs."""
        rows = obs.reshape(-1, obs.shape[-1])
        width = rows.shape[1] * self.frame_stack
        if not (isinstance(state, np.ndarray) and state.shape == (len(rows), width)):
            stack = np.zeros((len(rows), width), dtype=np.float32)
        else:
            stack = np.roll(state, -rows.shape[1], axis=1)
            if episode_start is not None:
                stack[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        stack[:, -rows.shape[1] :] = rows
        return stack

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float32)
        if self.obs_normalizer is not None and self.obs_normalizer.norm_obs:
            obs = self.obs_normalizer.normalize_obs(obs).astype(np.float32)
        if self.frame_stack > 1:
            stack = self._stack(obs, state, episode_start)
            actions, _ = self._predict(stack, None, None, deterministic)
            return (actions if obs.ndim == 2 else actions[0]), stack
        return self._predict(obs, state, episode_start, deterministic)

    def _predict(self, obs, state, episode_start, deterministic):
        policy = self.model.policy
        if not (deterministic and obs.ndim == 2 and obs.shape[1:] == policy.observation_space.shape):
            return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        # a batch, deterministic: SB3's predict without its per-call checks and mode switch, and for
        # a Gaussian actor-critic (PPO, A2C) the mean without building the distribution object
        # (together about 3/4 of SB3's time on this small network); the same arithmetic, tests hold
        # them equal
        import torch
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy, BaseModel

        if policy.training:
            policy.set_training_mode(False)
        with torch.no_grad():
            x = torch.from_numpy(obs)
            if isinstance(policy, ActorCriticPolicy) and isinstance(policy.action_dist, DiagGaussianDistribution):
                features = BaseModel.extract_features(policy, x, policy.pi_features_extractor)
                actions = policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()
            else:
                actions = policy._predict(x, deterministic=True).numpy()
        space = policy.action_space
        actions = policy.unscale_action(actions) if policy.squash_output else np.clip(actions, space.low, space.high)
        return actions, state

    def env_kwargs(self) -> dict[str, Any]:
        return dict(self._env_kwargs)


def _load_stats(path: Path):
    try:
        with open(path, "rb") as fh:
            stats = pickle.load(fh)
    except (pickle.UnpicklingError, EOFError, AttributeError, ValueError, TypeError) as err:
        raise ValueError(
            f"VecNormalize statistics file {path} is corrupt or not a VecNormalize pickle: {err}"
        ) from None
    if not hasattr(stats, "normalize_obs"):
        raise ValueError(f"{path} does not hold VecNormalize statistics (got {type(stats).__name__})")
    return stats


def load_agent(
    path: str | Path,
    algo: str | None = None,
    name: str | None = None,
    best: bool = True,
    env_kwargs: dict[str, Any] | None = None,
) -> LearnedPolicy:
    """Load a trained agent as a policy.

    Args:
        path: a run folder of ``train.py`` (holding agent.json, model.zip or best_model.zip and the
            VecNormalize statistics) or a model ``.zip`` (any SB3 model; statistics are taken from
            ``vecnormalize.pkl`` beside it, if there).
        algo: "sac", "td3" or "ppo"; read from agent.json when omitted, else each is tried.
        name: label; defaults to agent.json's name or the folder name.
        best: in a run folder, prefer the best validation checkpoint (with its statistics).
        env_kwargs: the env arguments the agent acts in (action mode, frame skip, action options);
            taken from agent.json when omitted.  Without either, a warning says that the defaults
            are assumed (an SB3 zip does not record its env's frame skip).

    Raises:
        FileNotFoundError: naming the missing file.
        ValueError: naming a corrupt file.
    """
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    meta = _read_meta(folder)
    if path.is_dir():
        candidates = [(BEST_MODEL_FILE, BEST_STATS_FILE)] if best else []
        candidates.append((MODEL_FILE, STATS_FILE))
        for model_name, stats_name in candidates:
            if (folder / model_name).exists():
                model_file, stats_file = folder / model_name, folder / stats_name
                if not stats_file.exists():
                    stats_file = folder / STATS_FILE
                break
        else:
            raise FileNotFoundError(f"no {MODEL_FILE} or {BEST_MODEL_FILE} in {folder}; train one with train.py --out")
    else:
        if not path.exists():
            raise FileNotFoundError(f"model file {path} does not exist")
        model_file, stats_file = path, folder / STATS_FILE
    if not zipfile.is_zipfile(model_file):
        raise ValueError(f"model file {model_file} is corrupt or not an SB3 .zip archive")
    algos = [algo or meta.get("algo")] if (algo or meta.get("algo")) else list(ALGORITHMS)
    model, errors = None, []
    for a in algos:
        try:
            model = algorithm_class(a).load(model_file, device="cpu")
            break
        except Exception as err:  # noqa: BLE001 - report every failed try below
            errors.append(f"{a}: {err}")
    if model is None:
        raise ValueError(f"could not load model file {model_file} ({'; '.join(errors)})")
    stats = _load_stats(stats_file) if stats_file.exists() else None
    env_id = meta.get("env_id", DEFAULT_ID)
    if env_kwargs is None:
        env_kwargs = meta.get("env_kwargs")
    if env_kwargs is not None:
        env_kwargs = {**preset(env_id).interface(), **env_kwargs}
    else:
        env_kwargs = {"action_mode": _guess_mode(model)}
        warnings.warn(
            f"no agent.json beside {model_file}: its env arguments are unknown, so {env_kwargs} with every other "
            "argument at its default (frame_skip 1) is assumed; pass env_kwargs (the training run's frame_skip and "
            "action options) or keep the run folder's agent.json",
            UserWarning,
            stacklevel=2,
        )
    return LearnedPolicy(
        model,
        stats,
        env_kwargs,
        name=name or meta.get("name") or folder.name,
        frame_stack=meta.get("frame_stack", 1),
        env_id=env_id,
    )


def _read_meta(folder: Path) -> dict[str, Any]:
    """agent.json of a run folder, or {} where there is none."""
    meta_file = folder / AGENT_FILE
    if not meta_file.exists():
        return {}
    try:
        return json.loads(meta_file.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"agent file {meta_file} is not valid JSON: {err}") from None


def _guess_mode(model) -> str:
    # without agent.json a 2-D action cannot tell residual from torque: residual, the env default
    return "gains" if model.action_space.shape == (3,) else "residual"
