"""A privileged critic (asymmetric actor–critic) for PPO: the value function is told the episode's draws, the actor is not.

Training only.  :class:`PrivilegedVecEnv` appends to every observation the episode's wall, arm and sensor
(:data:`PRIVILEGED_FEATURES`, each scaled to O(1) by fixed constants), read from the batched cores' per-env
episode records; :class:`PrivilegedActorCriticPolicy` is SB3's MLP actor-critic whose actor reads only the
environment's own columns (of every stacked frame) and whose critic reads them all.  The actor is a plain MLP on
the environment's observation, so the shipped agent (:func:`rcforce_gym.agents.sb3_models.policy_of`, which cuts
the observation statistics to the actor's columns) acts on the evaluation's envs, which have no privileged columns.

A hyperparameter YAML asks for it with ``privileged_critic: true`` (PPO only; :func:`rcforce_gym.training.config.resolve`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import FlattenExtractor, MlpExtractor
from stable_baselines3.common.utils import get_device
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from rcforce_gym.config import EnvConfig
from rcforce_gym.core import ContactForceCore
from rcforce_gym.faces import single_spaces
from rcforce_gym.sb3 import ContactForceSB3VecEnv, MixtureVecEnv

#: the torque limit (N m) that reads 1 (the torque-limited conditions' 100 N m); an unlimited joint reads 0
TORQUE_LIMIT_SCALE = 100.0


def _ep(field: str, column: int | None = None, scale: float = 1.0, offset: float = 0.0) -> Callable:
    """(core → (N,)): (the episode record's ``field`` [column] − offset) / scale."""

    def read(core: ContactForceCore) -> np.ndarray:
        v = core.ep[field] if column is None else core.ep[field][:, column]
        return (v - offset) / scale

    return read


def _param(key: str, scale: float, offset: float = 0.0) -> Callable:
    """(core → (N,)): (the episode's physical parameter ``key`` − offset) / scale."""
    return lambda core: (core.params[key] - offset) / scale


#: The critic's extra columns, in order: name → (core → (N,) values of the running episodes).  Each is scaled by a
#: fixed constant of the order of training's ranges (never by running statistics: VecNormalize normalizes them
#: after, as it does the rest of the observation).
PRIVILEGED_FEATURES: dict[str, Callable[[ContactForceCore], np.ndarray]] = {
    # the wall: ln(Ke / 300 N/m) (training's walls 50–600 N/m), ln(Ke / K̂e) (the estimate's error), its place
    # (x0 − 1.175 m) / 0.1 m (training's 1.1–1.25 m) and its unit normal
    "wall_stiffness": lambda core: np.log(core.ep["wall_stiffness"] / 300.0),
    "wall_mismatch": lambda core: np.log(core.ep["wall_stiffness"] / core.ep["stiffness_estimate"]),
    "wall_position": _param("wall_position", 0.1, 1.175),
    "wall_normal_x": _ep("normal", 0),
    "wall_normal_y": _ep("normal", 1),
    # the arm: each joint's torque limit as 100 N m / limit (0: none), the drives' torque constant (fraction of
    # nominal) − 1 over 0.1, Coulomb friction in N m, viscous friction over 0.1 N m s/rad, the payload over 0.5 kg,
    # the links' mass scale − 1 over 0.1 (the rated hardware's ranges; an ideal arm reads 0 but the limits)
    "torque_limit_1": lambda core: TORQUE_LIMIT_SCALE / core.ep["joint_limit"][:, 0],
    "torque_limit_2": lambda core: TORQUE_LIMIT_SCALE / core.ep["joint_limit"][:, 1],
    "torque_constant": _ep("torque_constant", None, 0.1, 1.0),
    "coulomb_1": _ep("coulomb", 0),
    "coulomb_2": _ep("coulomb", 1),
    "viscous_1": _ep("viscous", 0, 0.1),
    "viscous_2": _ep("viscous", 1, 0.1),
    "payload": _param("payload", 0.5),
    "link_mass_scale": _param("link_mass_scale", 0.1, 1.0),
    # the sensor: noise std over 0.05 N, offset over 0.05 N, its drift over 0.02 N/s, the delay over 2 control
    # steps, the low-pass's α (1: none) (training's sensor ranges)
    "noise_std": _ep("noise_std", None, 0.05),
    "bias_x": _ep("bias", 0, 0.05),
    "bias_y": _ep("bias", 1, 0.05),
    "drift_x": _ep("drift", 0, 0.02),
    "drift_y": _ep("drift", 1, 0.02),
    "sensor_delay": _ep("delay", None, 2.0),
    "filter_alpha": _ep("alpha"),
}
PRIVILEGED_NAMES = tuple(PRIVILEGED_FEATURES)


def privileged_values(core: ContactForceCore) -> np.ndarray:
    """(N, len(PRIVILEGED_NAMES)) float32: the running episodes' privileged columns of ``core``'s envs."""
    values = np.column_stack([f(core) for f in PRIVILEGED_FEATURES.values()]).astype(np.float32)
    if not np.isfinite(values).all():  # never a NaN into an observation
        bad = sorted({PRIVILEGED_NAMES[j] for j in np.argwhere(~np.isfinite(values))[:, 1]})
        raise ValueError(f"privileged columns {bad} are not finite for these episodes' draws")
    return values


def _cores_of(venv: VecEnv) -> list[ContactForceCore]:
    """The batched cores under ``venv`` (through wrappers), in the order of its envs."""
    while not isinstance(venv, (ContactForceSB3VecEnv, MixtureVecEnv)):
        if not hasattr(venv, "venv"):
            raise TypeError(f"PrivilegedVecEnv needs a ContactForceSB3VecEnv or MixtureVecEnv under it, got "
                            f"{type(venv).__name__}")  # fmt: skip
        venv = venv.venv
    if isinstance(venv, MixtureVecEnv):
        return [c for part in venv.parts for c in _cores_of(part)]
    return [venv.core]


class PrivilegedVecEnv(VecEnvWrapper):
    """The observation with the episode's privileged columns (:data:`PRIVILEGED_NAMES`) appended.

    Wraps the batched env (or a wrapper of it, such as the base law's) inside ``VecMonitor`` and
    ``VecNormalize``.  After an auto-reset the observation is the new episode's, and so are its
    privileged columns; ``info["terminal_observation"]`` carries the ended episode's.

    Args:
        venv: a :class:`~rcforce_gym.sb3.ContactForceSB3VecEnv` or :class:`~rcforce_gym.sb3.MixtureVecEnv`,
            possibly wrapped, with a Box observation space.
    """

    def __init__(self, venv: VecEnv):
        self.cores = _cores_of(venv)
        if sum(c.num_envs for c in self.cores) != venv.num_envs:
            raise ValueError("PrivilegedVecEnv: the cores under the env do not hold its envs")
        space = venv.observation_space
        if not isinstance(space, gymnasium.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"PrivilegedVecEnv needs a flat Box observation space, got {space}")
        #: the environment's own observation columns (the actor's), before the privileged ones
        self.n_actor = int(space.shape[0])
        k = len(PRIVILEGED_NAMES)
        low = np.concatenate([space.low, np.full(k, -np.inf, dtype=np.float32)])
        high = np.concatenate([space.high, np.full(k, np.inf, dtype=np.float32)])
        super().__init__(venv, observation_space=gymnasium.spaces.Box(low, high, dtype=np.float32))
        self._running: np.ndarray | None = None

    def privileged(self) -> np.ndarray:
        """(N, len(PRIVILEGED_NAMES)) the running episodes' privileged columns, env order."""
        return np.concatenate([privileged_values(c) for c in self.cores])

    def _with(self, obs: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(obs, dtype=np.float32), values], axis=-1)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._running = self.privileged()
        return self._with(obs, self._running)

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(actions)

    def step_wait(self):
        if self._running is None:
            raise RuntimeError("PrivilegedVecEnv: reset() before step()")
        ended = self._running  # the episodes that ran this step (values change only at a reset)
        obs, rewards, dones, infos = self.venv.step_wait()
        self._running = self.privileged()  # read after the step: a reset env's values are its new episode's
        for i in np.flatnonzero(dones):
            if "terminal_observation" in infos[i]:
                infos[i]["terminal_observation"] = self._with(infos[i]["terminal_observation"], ended[i])
        return self._with(obs, self._running), rewards, dones, infos


class _ActorSliceExtractor(MlpExtractor):
    """SB3's MLP extractor whose policy net reads only the columns ``actor_index`` of the features (the value net
    reads them all; ``columns``: their indices).  The policy net stays a plain Linear/activation stack on those columns."""

    def __init__(self, feature_dim: int, net_arch, activation_fn, device, columns: np.ndarray):
        super().__init__(feature_dim, net_arch, activation_fn, device)
        actor = MlpExtractor(len(columns), net_arch, activation_fn, device)
        self.policy_net, self.latent_dim_pi = actor.policy_net, actor.latent_dim_pi
        index = torch.as_tensor(np.asarray(columns), dtype=torch.long, device=get_device(device))
        self.register_buffer("actor_index", index, persistent=False)  # not a weight: rebuilt from the kwargs

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features.index_select(-1, self.actor_index))


def actor_index(obs_dim: int, n_actor: int, n_privileged: int) -> np.ndarray:
    """The actor's columns of a (possibly frame-stacked) observation of ``obs_dim`` entries, each frame
    ``n_actor`` environment columns followed by ``n_privileged`` privileged ones."""
    width = n_actor + n_privileged
    if n_actor < 1 or n_privileged < 0 or obs_dim % width:
        raise ValueError(f"n_actor ({n_actor}) >= 1 and n_privileged ({n_privileged}) >= 0 must split an observation "
                         f"of {obs_dim} entries into frames of n_actor + n_privileged")  # fmt: skip
    return (np.arange(obs_dim // width)[:, None] * width + np.arange(n_actor)).ravel()


class PrivilegedActorCriticPolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic (MlpPolicy) whose actor sees only the environment's columns.

    The observation is frames of ``n_actor`` environment columns followed by ``n_privileged`` privileged ones
    (:class:`PrivilegedVecEnv`, stacked oldest first by ``VecFrameStack``); the actor's MLP reads the
    environment's columns of every frame, the critic's the whole observation.  The features extractor is the
    shared flatten (no weights), so the actor is a plain MLP on the environment's (stacked) observation.

    Args:
        n_actor: environment columns per frame.
        n_privileged: privileged columns per frame (default: :data:`PRIVILEGED_NAMES`').
        *args, **kwargs: :class:`~stable_baselines3.common.policies.ActorCriticPolicy`'s.
    """

    def __init__(self, *args, n_actor: int, n_privileged: int = len(PRIVILEGED_NAMES), **kwargs):
        if kwargs.get("share_features_extractor", True) is not True:
            raise ValueError("PrivilegedActorCriticPolicy shares its (weightless) flatten extractor")
        if kwargs.get("features_extractor_class", FlattenExtractor) is not FlattenExtractor:
            raise ValueError("PrivilegedActorCriticPolicy takes only the flatten extractor")
        self.n_actor, self.n_privileged = int(n_actor), int(n_privileged)
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        index = actor_index(self.features_dim, self.n_actor, self.n_privileged)
        self.mlp_extractor = _ActorSliceExtractor(self.features_dim, self.net_arch, self.activation_fn, self.device,
                                                  index)  # fmt: skip

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "n_actor": self.n_actor, "n_privileged": self.n_privileged}


def privileged_policy(algo: str, algo_kwargs: dict[str, Any], config: EnvConfig) -> tuple[type, dict[str, Any]]:
    """A run's policy and algorithm arguments with a privileged critic (the YAML's ``privileged_critic: true``):
    :class:`PrivilegedActorCriticPolicy` on ``config``'s observation (the actor's columns), the arguments a copy."""
    if algo != "ppo":
        raise ValueError(f"privileged_critic (a hyperparameter) needs PPO's actor-critic, not {algo}")
    n_actor = int(single_spaces(config)[0].shape[0])  # the env's own observation, whatever it observes
    kwargs = copy.deepcopy(algo_kwargs)
    kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "n_actor": n_actor,
                               "n_privileged": len(PRIVILEGED_NAMES)}  # fmt: skip
    return PrivilegedActorCriticPolicy, kwargs
