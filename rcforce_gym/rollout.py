"""The rollout harness: run any policy on seeded episodes and return records and metrics.

A policy is anything with the SB3 ``predict`` interface (see ``agents.base.Policy``), or a
callable ``env -> policy`` for policies that are built from the environment they act in (the
analytic ones).  Episodes are seeded, so every policy meets the same walls.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from .metrics import episode_metrics, record_from_infos


@dataclass
class EpisodeResult:
    """One episode: its seed, env arguments, per-step record, metrics and return."""

    seed: int
    env_kwargs: dict[str, Any]
    record: dict[str, np.ndarray]
    metrics: dict[str, float | None]
    episode_return: float
    extra: dict[str, Any] = field(default_factory=dict)


def run_episode(env: gym.Env, policy, seed: int) -> EpisodeResult:
    """Run one episode of ``policy`` in ``env`` from ``env.reset(seed=seed)``."""
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    infos = [info]
    total, done, state, start = 0.0, False, None, np.ones(1, dtype=bool)
    while not done:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        infos.append(info)
        done = terminated or truncated
    record = record_from_infos(infos)
    return EpisodeResult(seed, {}, record, episode_metrics(record), float(total))


def evaluate(
    policy: Any | Callable[[gym.Env], Any],
    env_kwargs: dict[str, Any],
    seeds: Iterable[int],
    progress: Callable[[], None] | None = None,
) -> list[EpisodeResult]:
    """Run ``policy`` on one episode per seed in ``ContactForce-v0`` made with ``env_kwargs``.

    Args:
        policy: a policy with ``predict``, or a callable that builds one from the env.
        env_kwargs: arguments of ``gymnasium.make("ContactForce-v0", **env_kwargs)``, including
            the action mode the policy acts in (a policy's ``env_kwargs()`` says which).
        seeds: one episode per seed.
        progress: called after every episode (a progress bar's update).
    """
    import rcforce_gym  # noqa: F401  (registers the id)

    env = gym.make("ContactForce-v0", **env_kwargs)
    try:
        builds = isinstance(policy, type) or (callable(policy) and not hasattr(policy, "predict"))
        pol = policy(env) if builds else policy
        results = []
        for seed in seeds:
            res = run_episode(env, pol, int(seed))
            res.env_kwargs = dict(env_kwargs)
            results.append(res)
            if progress is not None:
                progress()
        return results
    finally:
        env.close()
