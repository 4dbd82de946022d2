"""Environment steps per second of ContactForce-v0 in each action mode, beside Gymnasium's Reacher-v5.

Both run in this process on the same machine, so the ratio is the figure to compare:

    python benchmarks/env_speed.py [--steps 5000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import rcforce_gym  # noqa: F401


def steps_per_second(env: gym.Env, steps: int, seed: int = 0) -> float:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() * 0.1 for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per measurement (default: 5000)")
    args = ap.parse_args(argv)
    reacher = steps_per_second(gym.make("Reacher-v5"), args.steps)
    print(f"Reacher-v5 (frame_skip 2, 0.01 s per step): {reacher:8.0f} steps/s")
    for mode in ("residual", "gains", "torque"):
        for frame_skip in (1, 10):
            sps = steps_per_second(gym.make("ContactForce-v0", action_mode=mode, frame_skip=frame_skip), args.steps)
            print(f"ContactForce-v0 {mode:8s} frame_skip {frame_skip:2d}: {sps:8.0f} steps/s "
                  f"= {sps / reacher:5.3f} x Reacher-v5 ({sps * frame_skip:7.0f} control steps/s)")


if __name__ == "__main__":
    main()
