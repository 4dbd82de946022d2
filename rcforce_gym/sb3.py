"""ContactForce-v0 as a stable-baselines3 ``VecEnv``: N arms on one batched core.

    from rcforce_gym.sb3 import ContactForceSB3VecEnv
    torch.set_num_threads(1)  # the cores are MuJoCo's batch's
    venv = VecNormalize(VecMonitor(ContactForceSB3VecEnv(64, action_mode="gains", randomize=True)))
    PPO("MlpPolicy", venv, n_steps=128, batch_size=1024, n_epochs=5).learn(100_000, progress_bar=True)

(the README's example: seconds, where SB3's defaults, 2,048 steps a rollout per env and 10 epochs in batches of
64, take minutes for as many steps).

SB3's conventions, not Gymnasium's: ``reset()`` returns only the observations; ``step`` resets an
env whose episode ends in the same call and returns the new episode's first observation, with the
last one in ``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` set for a time
limit; ``seed(s)`` seeds env i with s + i at the next ``reset()``, as SB3's own vector envs do, so
env i replays ``gymnasium.make("ContactForce-v0").reset(seed=s + i)``.  Infos carry only those
keys (SB3 needs no more, and N dicts a step are the adapter's main cost); wrap it in
``VecMonitor`` for episode returns and lengths.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from . import arguments
from .config import CONFIG_GROUPS, make_config
from .faces import build_core, single_spaces, step_seconds
from .spaces import check_num_envs, validate_actions


class ContactForceSB3VecEnv(VecEnv):
    """N ContactForce-v0 envs as one SB3 ``VecEnv``.

    Args:
        num_envs: N.
        nthread: threads of MuJoCo's batch executor (default: every core; 1 for N = 1).
        env_options: one dict per env of per-episode parameters that env always uses (its task,
            torque limit, ...: several training conditions on one core).
        **env_kwargs: the arguments of :class:`rcforce_gym.env.ContactForceEnv`, the same for every env.
    """

    def __init__(
        self, num_envs: int = 1, nthread: int | None = None, env_options: list[dict] | None = None, **env_kwargs
    ):
        num_envs = check_num_envs(num_envs)  # refused before the configuration, as the Gymnasium faces do
        self.config = make_config(**env_kwargs)
        self.env_kwargs = dict(env_kwargs)
        self.core = build_core(self.config, num_envs, nthread, env_options)
        self.render_mode = None
        self.action_mode = self.config.action_mode
        self.observation_names = self.core.observation_names
        self.dt = step_seconds(self.config)
        super().__init__(num_envs, *single_spaces(self.config))
        self._actions: np.ndarray | None = None

    # --- VecEnv API ---------------------------------------------------------------------------------
    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options and all(o == self._options[0] for o in self._options) else {}
        if any(self._options) and not options:
            raise ValueError("ContactForceSB3VecEnv takes one options dict for every env (per-env values as sequences)")
        self.core.reset(seeds=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.core.observation()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = validate_actions(
            actions, (self.num_envs, *self.action_space.shape), self.action_mode, env_axis=True
        )

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        result = self.core.step(self._actions)
        self._actions = None
        obs = result.observation
        dones = result.terminated | result.truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        done_ids = np.flatnonzero(dones)
        if done_ids.size:
            for i in done_ids:
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(result.truncated[i])
                infos[i]["sim_unstable"] = bool(result.sim_unstable[i])
                infos[i]["unsafe_force"] = bool(result.unsafe_force[i])
                infos[i]["unsafe_speed"] = bool(result.unsafe_speed[i])
                infos[i]["touched"] = bool(self.core.ep["touched"][i])  # the episode met the wall: one impact
            self.core.reset(done_ids)  # each env's generator continues
            obs[done_ids] = self.core.observation()[done_ids]
        return obs, result.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        pass

    def seed(self, seed: int | None = None):
        """Env i gets seed s + i at the next ``reset()`` (a random s for None)."""
        if seed is None:
            seed = int(np.random.randint(0, 2**31 - 1))
        self._seeds = [seed + i for i in range(self.num_envs)]
        return self._seeds

    # --- attribute access, as for a list of identical envs -------------------------------------------
    def _targets(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self, attr_name)
        return [value for _ in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"ContactForceSB3VecEnv's envs share their configuration; cannot set {attr_name!r} per env"
        )

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        method = getattr(self, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._targets(indices)]

    def get_images(self):
        raise NotImplementedError(
            "ContactForceSB3VecEnv does not render; render a gymnasium.make('ContactForce-v0') env"
        )


class MixtureVecEnv(VecEnv):
    """Several SB3 VecEnvs with the same spaces as one: env i of the mixture is env i − offset of its part.

    Training on every condition at once: each part is a :class:`ContactForceSB3VecEnv` of one
    setting (task, torque limit, control rate, sensor), and an algorithm sees one batch.

    Args:
        parts: the VecEnvs, in order.
    """

    def __init__(self, parts: list[VecEnv]):
        if not parts:
            raise ValueError("MixtureVecEnv needs at least one VecEnv")
        first = parts[0]
        for p in parts[1:]:
            if p.observation_space != first.observation_space or p.action_space != first.action_space:
                raise ValueError("every part of a MixtureVecEnv must have the same observation and action spaces")
        self.parts = list(parts)
        self.render_mode = None
        self._offsets = np.cumsum([0] + [p.num_envs for p in parts])
        super().__init__(int(self._offsets[-1]), first.observation_space, first.action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        for part, lo in zip(self.parts, self._offsets):
            seeds = self._seeds[lo : lo + part.num_envs]
            if any(s is not None for s in seeds):
                part._seeds = list(seeds)
        self._reset_seeds()
        return np.concatenate([p.reset() for p in self.parts])

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for part, lo, hi in zip(self.parts, self._offsets[:-1], self._offsets[1:]):
            part.step_async(actions[lo:hi])

    def step_wait(self):
        results = [p.step_wait() for p in self.parts]
        obs, rewards, dones, infos = zip(*results)
        return np.concatenate(obs), np.concatenate(rewards), np.concatenate(dones), [i for part in infos for i in part]

    def close(self) -> None:
        for p in self.parts:
            p.close()

    seed = ContactForceSB3VecEnv.seed  # env i of the mixture gets s + i; reset() hands each part its share

    def _split(self, indices: VecEnvIndices):
        for i in self._get_indices(indices):
            k = int(np.searchsorted(self._offsets, i, side="right") - 1)
            yield self.parts[k], int(i - self._offsets[k])

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [part.get_attr(attr_name, [j])[0] for part, j in self._split(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for part, j in self._split(indices):
            part.set_attr(attr_name, value, [j])

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return [
            part.env_method(method_name, *method_args, indices=[j], **method_kwargs)[0]
            for part, j in self._split(indices)
        ]

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [part.env_is_wrapped(wrapper_class, [j])[0] for part, j in self._split(indices)]

    def get_images(self):
        raise NotImplementedError("MixtureVecEnv does not render")


_P = inspect.Parameter
ContactForceSB3VecEnv.__init__.__signature__ = arguments.signature(
    _P("num_envs", _P.POSITIONAL_OR_KEYWORD, default=1),
    _P("nthread", _P.POSITIONAL_OR_KEYWORD, default=None),
    _P("env_options", _P.POSITIONAL_OR_KEYWORD, default=None),
    groups=CONFIG_GROUPS,
)
