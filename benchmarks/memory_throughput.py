"""Two ways to give PPO memory, measured on the memory recipe's interface before choosing one.

- PPO with the env's history in the observation (``observe_history=10``, kept in the batched core:
  the memory recipe, ``ContactForceMemory-v0``);
- sb3-contrib's RecurrentPPO (an LSTM policy) on the same interface without the history.

Both train on the same 32 batched envs (the recipe's hyperparameters, the hardware conditions'
walls), single-threaded torch, for ``--seconds`` each; the figure is env steps per second of
training (collection and updates), in one process, one after the other.

    python benchmarks/memory_throughput.py [--seconds 60] [--out benchmarks/results/memory_throughput]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from rcforce_gym.presets import PRESETS

# the ideal arm's hardware split, which the memory agents trained on
from rcforce_gym.protocol.distributions import IDEAL_ARM_HARDWARE_RANDOMIZATION
from rcforce_gym.sb3 import ContactForceSB3VecEnv

RECIPE = "ContactForceMemory-v0"
N_ENVS = 32
PPO_KWARGS = dict(n_steps=128, batch_size=1024, n_epochs=10, learning_rate=3e-4, gamma=0.99, gae_lambda=0.95)


class _Clock(BaseCallback):
    """Stops training after ``seconds`` of wall clock."""

    def __init__(self, seconds: float):
        super().__init__()
        self.seconds, self.start = seconds, None

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self.start < self.seconds


def _venv(history: int):
    kwargs = {**PRESETS[RECIPE].kwargs, "observe_history": history, "task": "regulation",
              "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION}  # fmt: skip
    venv = ContactForceSB3VecEnv(N_ENVS, **kwargs)
    venv.seed(0)
    return VecNormalize(VecMonitor(venv), gamma=PPO_KWARGS["gamma"])


def measure(name: str, seconds: float) -> dict:
    torch.set_num_threads(1)
    if name == "ppo_history":
        model = PPO("MlpPolicy", _venv(PRESETS[RECIPE].kwargs["observe_history"]), seed=0, device="cpu",
                    policy_kwargs=dict(net_arch=[128, 128], log_std_init=-2.0), **PPO_KWARGS)  # fmt: skip
    else:
        model = RecurrentPPO("MlpLstmPolicy", _venv(0), seed=0, device="cpu",
                             policy_kwargs=dict(net_arch=[128, 128], log_std_init=-2.0, lstm_hidden_size=64),
                             **PPO_KWARGS)  # fmt: skip
    clock = _Clock(seconds)
    began = time.perf_counter()
    model.learn(total_timesteps=10**9, callback=clock)
    wall = time.perf_counter() - began
    return {"policy": name, "env_steps": int(model.num_timesteps), "seconds": round(wall, 1),
            "env_steps_per_s": model.num_timesteps / wall}  # fmt: skip


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="training time per policy (default 60)")
    ap.add_argument("--out", default="benchmarks/results/memory_throughput", help="folder for memory_throughput.json")
    args = ap.parse_args(argv)
    rows = [measure(name, args.seconds) for name in ("ppo_history", "recurrent_ppo")]
    for r in rows:
        print(
            f"{r['policy']:14s} {r['env_steps']:>9,} env steps in {r['seconds']:5.1f} s = {r['env_steps_per_s']:8,.0f}/s"
        )
    print(f"PPO with the history trains {rows[0]['env_steps_per_s'] / rows[1]['env_steps_per_s']:.1f}x as many env "
          "steps per second as RecurrentPPO")  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "memory_throughput.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
