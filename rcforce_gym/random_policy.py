"""What a uniformly random policy does on each preset: how many of its episodes survive to the nominal end.

A learner's first policy is random: on a preset made for learners, ``action_space.sample()`` at every
step should explore without ending the episode.  :func:`random_survival` runs it on a preset (``n``
episodes, env i seeded ``seed + i``, the actions drawn from the action space seeded ``seed``), on the ideal
arm or on the rated one (:data:`rcforce_gym.actuator.RATED_ARM`); :data:`MEASURED` holds the table
``docs/reference.md`` prints (:func:`random_policy_table`), and ``python -m rcforce_gym.random_policy``
measures it again.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .actuator import RATED_ARM


def random_survival(env_id: str, rated: bool, n: int = 20, seed: int = 0, **overrides: Any) -> tuple[int, float]:
    """(episodes of ``n`` that ran to the nominal end, the median time (s) at which the others ended, NaN if
    none did) under uniformly random actions on ``env_id`` (on the rated arm with ``rated``)."""
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"n must be an integer >= 1 (episodes), got {n!r}")
    kwargs = {**(RATED_ARM if rated else {}), **overrides}
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    try:
        envs.action_space.seed(seed)
        envs.reset(seed=seed)
        ended, terminated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        end_time = np.full(n, np.nan)
        while not ended.all():
            _, _, te, tr, info = envs.step(envs.action_space.sample())
            new = (te | tr) & ~ended
            end_time[new & te] = info["time"][new & te]
            terminated |= te & new
            ended |= new
    finally:
        envs.close()
    survived = int((~terminated).sum())
    return survived, float(np.median(end_time[terminated])) if terminated.any() else float("nan")
