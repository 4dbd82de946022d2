"""The one policy interface of the project (stable-baselines3's ``predict``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from rcforce_gym.presets import preset


class Policy:
    """Base of every policy, analytic or learned.

    ``predict`` accepts one observation of shape (n_obs,) or a batch (n_envs, n_obs) and returns
    actions of shape (n_act,) or (n_envs, n_act), as SB3's ``BasePolicy.predict`` does.
    """

    #: short name used in tables, files and plots
    name: str = "policy"
    #: the action mode the policy acts in ("residual", "torque" or "gains")
    action_mode: str = "residual"
    #: the registered id of the interface it acts through (``gymnasium.make(env_id)`` needs nothing else)
    env_id: str = "ContactForce-v0"
    #: every action one and the same whatever it observes, with no state: two such policies sending the same action
    #: in the same episode run it alike (the evaluation then runs it once)
    sends_one_action: bool = False
    #: where its law takes the wall's estimate K̂e: "policy" (a constructor argument, ``stiffness_estimate``), "env"
    #: (the env applies the law: K̂e goes in the episode's reset options), or None (no estimate)
    stiffness_estimate_in: str | None = None

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        raise NotImplementedError

    def reset(self) -> None:
        """Forget any internal state at the start of an episode (analytic policies have none)."""

    def env_kwargs(self) -> dict[str, Any]:
        """The interface arguments of its ``env_id`` (what ``gymnasium.make(env_id)`` sets)."""
        return preset(self.env_id).interface()


class ZeroAction(Policy):
    """A zero action in any interface: in a correction's interface (a residual or torque action added to a law the
    env runs), the base law alone; the row a learned correction is measured against.

    Args:
        env: the environment (any face); its action space sets the action's shape.
    """

    name = "zero_action"
    sends_one_action = True

    def __init__(self, env):
        space = getattr(env, "single_action_space", None) or env.action_space
        self._zero = np.zeros(space.shape, dtype=space.dtype)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation)
        return (np.tile(self._zero, (o.shape[0], 1)) if o.ndim == 2 else self._zero.copy()), state
