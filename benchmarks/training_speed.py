"""Training's samples per second beside the raw vector env's, on one preset's training env mix, in one process.

Both on the same env: the run's ``make_training_env(spec)`` (its batched cores, the mixture, the monitor and the
normalization) of the preset's resolved run (:func:`rcforce_gym.training.config.resolve`: its YAML's envs and
hyperparameters, its conditions):

- the raw rate: the VecEnv stepped with zero actions, no model (samples/s: env steps of every env);
- training's: the algorithm's ``learn`` for ``--steps`` samples as :func:`rcforce_gym.training.run.train` runs
  it (its threads, its model), validation off, and where its time goes: the env's steps, the rollout's policy
  forward passes, the rest of the rollout (SB3's buffer, the callbacks, the tensors), the update (``train()``)
  and what is left (SB3's logging, setup);
- beside them Reacher-v5's steps/s (random actions) and MuJoCo's batch stepping, with :mod:`env_speed`'s
  helpers, as benchmarks/evaluation_speed.py prints them.

    python benchmarks/training_speed.py [--env ContactForceTorquePoles-v1] [--slices 6] [--rollouts 4]
        [--hyperparams n_envs=64 n_steps=64 ...] [--torch-threads 1] [--progress-bar] [--check]

Prints both rates, their ratio (target ≥ 0.6: :data:`TARGET_RATIO`; ``--check`` exits 1 below it) and the
breakdown.  Time it on an idle machine (``uptime``): the ratio, measured in one process, is the figure to
compare.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_speed import physics_ceiling, single_env

from rcforce_gym.training.config import TrainConfig, resolve
from rcforce_gym.training.run import TRAINING_THREADS, Validation, _new_model, make_training_env, training_torch

#: training's least share of the raw vector env's samples/s
TARGET_RATIO = 0.6


def _stepper(spec, noise: float):
    """The run's training VecEnv (reset) and a function stepping it ``n`` times with no model: zero actions, or
    Gaussian ones of std ``noise`` clipped to [−1, 1] (PPO's initial exploration is σ = e^log_std_init)."""
    venv = make_training_env(spec, training=True)
    venv.reset()
    shape = (venv.num_envs, *venv.action_space.shape)
    rng = np.random.default_rng(0)
    actions = [np.clip(noise * rng.standard_normal(shape), -1.0, 1.0).astype(np.float32) for _ in range(20)]

    def step(n: int) -> None:
        for i in range(n):
            venv.step(actions[i % len(actions)])

    step(20)  # the kernels' first calls
    return venv, step


class _Clock:
    """Seconds spent in the wrapped callables, by name."""

    def __init__(self):
        self.seconds: dict[str, float] = {}

    def wrap(self, name: str, fn):
        self.seconds.setdefault(name, 0.0)

        def timed(*args, **kwargs):
            began = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name] += time.perf_counter() - began

        return timed


def _model(spec, work: Path, clock: _Clock):
    """The run's model on its training env, its parts timed by ``clock``, after one warm-up rollout and update
    (the kernels' and torch's first calls), and the run's per-step callback with its validations off."""
    venv = make_training_env(spec, training=True)
    model = _new_model(spec, venv, work)
    model.learn(total_timesteps=model.n_steps * model.n_envs)
    env = model.get_env()
    env.step = clock.wrap("env step", env.step)
    model.policy.forward = clock.wrap("policy forward", model.policy.forward)
    model.collect_rollouts = clock.wrap("rollout", model.collect_rollouts)
    model.train = clock.wrap("update (train())", model.train)
    callback = Validation(spec, work, start=time.time())
    callback.last, callback.last_end = math.inf, math.inf  # never due: validation off
    return model, callback


def measure(spec, slices: int, rollouts: int, progress_bar: bool) -> dict:
    """The raw rates (zero and Gaussian actions) and training's, in ``slices`` interleaved slices (each of
    ``rollouts`` rollouts and updates of training, and as many samples of each raw stepping); each rate the
    fastest slice's (a shared machine only ever slows a slice down), the parts' seconds summed over the slices."""
    sigma = float(np.exp(spec.algo_kwargs.get("policy_kwargs", {}).get("log_std_init", 0.0)))
    clock = _Clock()
    rates: dict[str, list[float]] = {"raw": [], "raw_noisy": [], "training": [], "training_env": []}
    with tempfile.TemporaryDirectory() as tmp:
        model, callback = _model(spec, Path(tmp), clock)
        raw, step = _stepper(spec, 0.0)
        noisy, step_noisy = _stepper(spec, sigma)
        n = model.n_steps * rollouts
        wall = 0.0
        for _ in range(slices):
            for key, fn in (("raw", step), ("raw_noisy", step_noisy)):
                began = time.perf_counter()
                fn(n)
                rates[key].append(n * model.n_envs / (time.perf_counter() - began))
            before, began, env_before = model.num_timesteps, time.perf_counter(), clock.seconds["env step"]
            model.learn(n * model.n_envs, callback=callback, reset_num_timesteps=False, progress_bar=progress_bar)
            elapsed = time.perf_counter() - began
            wall += elapsed
            rates["training"].append((model.num_timesteps - before) / elapsed)
            rates["training_env"].append((model.num_timesteps - before) / (clock.seconds["env step"] - env_before))
        for venv in (raw, noisy, model.get_env()):
            venv.close()
    s = clock.seconds
    parts = {"env step": s["env step"], "policy forward": s["policy forward"],
             "rollout, other": s["rollout"] - s["env step"] - s["policy forward"],
             "update (train())": s["update (train())"], "other": wall - s["rollout"] - s["update (train())"]}  # fmt: skip
    return {"sigma": sigma, "rates": rates, "best": {k: max(v) for k, v in rates.items()}, "wall_s": wall,
            "parts_s": parts}  # fmt: skip


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--env", default="ContactForceTorquePoles-v1", help="the preset (default: %(default)s)")
    ap.add_argument("--slices", type=int, default=6, help="interleaved slices (default: %(default)s)")
    ap.add_argument("--rollouts", type=int, default=4, help="PPO rollouts per slice (default: %(default)s)")
    ap.add_argument("--hyperparams", nargs="*", default=[], metavar="KEY=VALUE", help="over the YAML's")
    ap.add_argument("--torch-threads", type=int, default=TRAINING_THREADS, help="torch's threads (default: train's)")
    ap.add_argument("--progress-bar", action="store_true", help="train with SB3's progress bar (train.py's default)")
    ap.add_argument("--as-before", action="store_true",
                    help="torch.distributions' argument checks on, as training ran before train.py turned them off")  # fmt: skip
    ap.add_argument("--check", action="store_true", help=f"exit 1 where the ratio is below {TARGET_RATIO}")
    args = ap.parse_args(argv)
    overrides = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in args.hyperparams)}
    with tempfile.TemporaryDirectory() as tmp:
        spec = resolve(TrainConfig(env_id=args.env, overrides=overrides, out=tmp, progress_bar=False))
    import gymnasium as gym

    res: dict = {"reacher_v5": single_env(gym.make("Reacher-v5"), 2.0, scale=1.0),
                 "mujoco_batch": physics_ceiling(256, 2, 2.0)}  # fmt: skip
    with training_torch(args.torch_threads, validate_distributions=args.as_before):
        res.update(measure(spec, args.slices, args.rollouts, args.progress_bar))
    best = res["best"]
    res["ratio"] = best["training"] / best["raw"]
    kw = spec.algo_kwargs
    print(f"{args.env} (ppo, {spec.n_envs} envs, n_steps {kw['n_steps']}, batch {kw['batch_size']}, "
          f"{kw['n_epochs']} epochs, torch threads {args.torch_threads}, progress bar {args.progress_bar}, "
          f"distribution checks {'on (as before)' if args.as_before else 'off'}; "
          f"the fastest of {args.slices} interleaved slices)")  # fmt: skip
    print(f"Reacher-v5 (random actions): {res['reacher_v5']:10,.0f} steps/s")
    print(f"MuJoCo batch stepping (N = 256, 2 threads): {res['mujoco_batch']:10,.0f} sim steps/s")
    print(f"raw vector env (zero actions): {best['raw']:10,.0f} samples/s = {best['raw'] / res['reacher_v5']:.2f} x "
          f"Reacher-v5")  # fmt: skip
    print(f"raw vector env (Gaussian actions, σ {res['sigma']:.2f}): {best['raw_noisy']:10,.0f} samples/s")
    print(f"training (validation off): {best['training']:10,.0f} samples/s = {res['ratio']:.2f} x the raw env "
          f"(target ≥ {TARGET_RATIO}), {best['training'] / best['raw_noisy']:.2f} x with Gaussian actions")  # fmt: skip
    print(f"  its env steps alone: {best['training_env']:10,.0f} samples/s")
    print("where training's time goes (every slice):")
    for name, sec in res["parts_s"].items():
        print(f"  {name:18s} {sec:7.2f} s  {100 * sec / res['wall_s']:5.1f} %")
    if args.check and res["ratio"] < TARGET_RATIO:
        raise SystemExit(1)
    return res


if __name__ == "__main__":
    main()
