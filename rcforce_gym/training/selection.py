"""Checkpoint selection of a training run: which episodes validate a checkpoint and which checkpoint ships.

A run on the rated benchmark's conditions validates each checkpoint on the development split itself
(:func:`development_validation`): every development scenario of the rated benchmark
(:func:`rcforce_gym.protocol.scenarios.development_scenarios`: both tasks, every tilted wall, the sensor loop,
the randomized, out-of-range and hardware distributions, tracking and the sensor loop on randomized walls),
each fixed scenario on its one episode, the randomized ones sharing the rest of at least
:data:`DEVELOPMENT_VALIDATION_EPISODES`.  The checkpoint a run ships is the lowest mean headline among the
validations with no terminated episode (:func:`best_checkpoint`): a terminated episode adds its target to
the score only for the steps it did not run, so that a lower score may hide a termination; as the baselines'
tuning (:mod:`rcforce_gym.tuning.tune`), a point with one is never picked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from rcforce_gym.protocol.scenarios import Scenario, development_scenarios

#: how a run validates its checkpoints: "development" (the rated benchmark's development split,
#: :func:`development_validation`) or "conditions" (each training condition on its own validation seeds)
VALIDATIONS = ("development", "conditions")
#: the episodes of a development validation by default (at least: the randomized scenarios share the rest of the
#: fixed scenarios' equally, rounded up)
DEVELOPMENT_VALIDATION_EPISODES = 100


def _fixed(scenario: Scenario) -> bool:
    """A fixed scenario: no per-episode draw of the wall (its one seed draws the sensor's noise and drift only)."""
    return "randomize" not in scenario.env_kwargs


def development_validation(episodes: int = DEVELOPMENT_VALIDATION_EPISODES) -> tuple[Scenario, ...]:
    """Every development scenario of the rated benchmark as a run's validation, in at least ``episodes``
    episodes: each fixed scenario on its one seed, each randomized one on the first
    ⌈(episodes − fixed) / randomized⌉ seeds of its development block (:data:`DEVELOPMENT_VALIDATION_EPISODES`:
    12 fixed and 6 × 15 randomized, 102 episodes).

    Raises:
        ValueError: ``episodes`` below one per scenario (18).
    """
    one = development_scenarios(1)
    fixed = sum(_fixed(s) for s in one)
    randomized = len(one) - fixed
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < len(one):
        raise ValueError(f"validation_episodes of a development validation must be an integer >= {len(one)} "
                         f"(one per development scenario), got {episodes!r}")  # fmt: skip
    return tuple(development_scenarios(math.ceil((episodes - fixed) / randomized)))


def best_checkpoint(rows: Sequence[dict[str, Any]]) -> int | None:
    """The index of the validation whose checkpoint ships: the lowest ``score`` among the rows whose
    ``terminations`` (terminated episodes) are zero, the earliest of equal scores; None where every row has a
    terminated episode (the run has no feasible checkpoint)."""
    feasible = [i for i, r in enumerate(rows) if r["terminations"] == 0]
    return min(feasible, key=lambda i: rows[i]["score"]) if feasible else None
