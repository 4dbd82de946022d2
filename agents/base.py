"""The one policy interface of the project (stable-baselines3's ``predict``)."""

from __future__ import annotations

from typing import Any

import numpy as np


class Policy:
    """Base of every policy, analytic or learned.

    ``predict`` accepts one observation of shape (n_obs,) or a batch (n_envs, n_obs) and returns
    actions of shape (n_act,) or (n_envs, n_act), as SB3's ``BasePolicy.predict`` does.
    """

    #: short name used in tables, files and plots
    name: str = "policy"
    #: the action mode the policy acts in ("residual", "torque" or "gains")
    action_mode: str = "residual"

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
        """Environment arguments this policy needs (its action mode, and for some its K̂e)."""
        return {"action_mode": self.action_mode}
