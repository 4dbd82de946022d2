"""What a uniformly random policy does on each preset: how many of its episodes survive to the nominal end.

A learner's first policy is random: on a preset made for learners, ``action_space.sample()`` at every
step should explore without ending the episode.  :func:`random_survival` runs it on a preset (``n``
episodes, env i seeded ``seed + i``, the actions drawn from the action space seeded ``seed``), on the ideal
arm or on the rated one (:data:`rcforce_gym.actuator.RATED_ARM`); :data:`MEASURED` holds the table
``docs/reference.md`` prints (:func:`random_policy_table`), and ``python -m rcforce_gym.random_policy``
measures it again.
"""

from __future__ import annotations

import math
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


#: :func:`measure` of every preset (n = 20, seed 0; on the ideal arm, the rated one for the rated ids, and on the
#: rated arm): survived, and the median time (s) at which the others ended (None: none did), rounded to 1 ms
MEASURED: dict[str, tuple[int, float | None, int, float | None]] = {
    "ContactForce-v0": (20, None, 0, 0.482),
    "ContactForcePaper-v0": (0, 0.054, 0, 0.14),
    "ContactForceStableGains-v0": (20, None, 0, 0.188),
    "ContactForceGains-v0": (20, None, 0, 0.187),
    "ContactForceResidualPoles-v0": (20, None, 0, 0.188),
    "ContactForceTorquePoles-v0": (20, None, 0, 0.166),
    "ContactForceResidual-v0": (20, None, 0, 0.087),
    "ContactForceMemory-v0": (20, None, 0, 0.166),
    "ContactForceAnchored-v0": (0, 0.148, 0, 0.192),
    "ContactForceAdaptive-v0": (0, 0.145, 0, 0.194),
    "ContactForceOracle-v0": (20, None, 0, 0.187),
    "ContactForceRated-v0": (0, 0.482, 0, 0.482),
    "ContactForceTorque-v0": (20, None, 0, 0.159),
    "ContactForceRated-v1": (20, None, 20, None),
    "ContactForceStableGains-v1": (20, None, 20, None),
    "ContactForceGains-v1": (20, None, 20, None),
    "ContactForceResidualPoles-v1": (20, None, 20, None),
    "ContactForceTorquePoles-v1": (20, None, 20, None),
    "ContactForceResidual-v1": (20, None, 20, None),
    "ContactForceMemory-v1": (20, None, 20, None),
    "ContactForceOracle-v1": (20, None, 20, None),
    "ContactForceTorque-v1": (20, None, 20, None),
    "ContactForceAdaptive-v1": (0, 0.145, 0, 0.199),
    "ContactForceTorqueHybrid-v0": (20, None, 20, None),
    "ContactForceTorqueImpedance-v0": (20, None, 20, None),
}


def random_policy_table(code: str = "`") -> str:
    """The Markdown table of :data:`MEASURED`: per preset, the random policy's survivors of 20 and the median time
    of the others' end, as registered and on the rated arm."""
    rows = ["| id | survived /20 as registered | median end (s) | survived /20 on the rated arm | median end (s) |",
            "|---|---|---|---|---|"]  # fmt: skip
    for env_id, (own, own_end, rated, rated_end) in MEASURED.items():
        ends = ["–" if t is None else f"{t:.3f}" for t in (own_end, rated_end)]
        rows.append(f"| {code}{env_id}{code} | {own} | {ends[0]} | {rated} | {ends[1]} |")
    return "\n".join(rows)


def measure(env_ids=None, n: int = 20, seed: int = 0) -> dict[str, tuple[int, float, int, float]]:
    """:func:`random_survival` of every preset (or of ``env_ids``) as registered and on the rated arm:
    ``{id: (survived, median end s, survived on the rated arm, median end s)}``, NaN where none ended."""
    from .presets import PRESETS

    out = {}
    for env_id in env_ids or PRESETS:
        out[env_id] = (*random_survival(env_id, False, n, seed), *random_survival(env_id, True, n, seed))
    return out


def rounded(row: tuple[int, float, int, float]) -> tuple[int, float | None, int, float | None]:
    """A :func:`measure` row as :data:`MEASURED` keeps it: each median time to 1 ms, None for NaN."""
    own, own_end, rated, rated_end = row
    return own, _ms(own_end), rated, _ms(rated_end)


def _ms(t: float) -> float | None:
    return None if math.isnan(t) else round(t, 3)  # NaN: none ended


if __name__ == "__main__":  # the rows of MEASURED, measured again
    for env_id, row in measure().items():
        print(f"    {env_id!r}: {rounded(row)!r},")
