"""Compile the environment's kernels once, ahead of the first step: ``python -m rcforce_gym.compile``.

numba compiles the kernels at their first call and caches them beside the sources
(:mod:`rcforce_gym._jit`); on a fresh install that first call takes several seconds.  This command
steps every registered preset once, as a single env and as a vector env, so that every later first
step loads them from the cache instead.  The README's setup commands run it; where nobody did, the first use
compiles and says so once on stderr (:data:`rcforce_gym._jit.NOTICE`).
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

from .presets import PRESETS
from .vector import ContactForceVectorEnv


def compile_all() -> float:
    """Step every preset once (single and vector env); the seconds it took."""
    began = time.perf_counter()
    for preset in PRESETS.values():
        env = gym.make(preset.id)
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        env.close()
        venv = ContactForceVectorEnv(2, **preset.kwargs)
        venv.reset(seed=0)
        venv.step(np.zeros(venv.action_space.shape))
        venv.close()
    return time.perf_counter() - began


if __name__ == "__main__":
    print(f"compiled the kernels of {len(PRESETS)} presets in {compile_all():.1f} s (cached for every later run)")
