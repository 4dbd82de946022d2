"""Train an SB3 agent on ContactForce-v0 that tunes (gains) or replaces (residual, torque) the force law.

    python train.py --algo sac --action-mode gains --randomize --timesteps 100000 --seed 0 --out runs

Hyperparameters come from agents/hyperparams/{algo}_{action_mode}.yml (rl-baselines3-zoo layout)
and can be overridden with --hyperparams key=value ... and --env-kwargs key=value ...; values are
parsed as YAML.  The run folder (--out/NAME) keeps the resolved config, seed, package versions,
the final and best models with their VecNormalize statistics, checkpoints, TensorBoard logs,
and the agent evaluated beside the analytic baselines.
"""

from __future__ import annotations

import argparse

import yaml

from agents.training import TrainConfig, compare_with_baselines, train


def _pairs(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"expected key=value, got {item!r}")
        key, value = item.split("=", 1)
        out[key] = yaml.safe_load(value)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description="Train an SB3 agent on ContactForce-v0.")
    ap.add_argument("--algo", choices=("sac", "td3", "ppo"), default="sac", help="SB3 algorithm (default: sac)")
    ap.add_argument("--action-mode", choices=("gains", "residual", "torque"), default="gains",
                    help="gains: tune the force law; residual: replace it (v, N); torque: joint torques (default: gains)")
    ap.add_argument("--task", choices=("regulation", "tracking"), default="regulation", help="scenario (default: regulation)")
    ap.add_argument("--randomize", action="store_true", help="train on the randomized benchmark")
    ap.add_argument("--timesteps", type=int, default=None, help="env steps (default: the YAML's n_timesteps)")
    ap.add_argument("--seed", type=int, default=0, help="the one seed of the run (default: 0)")
    ap.add_argument("--n-envs", type=int, default=None, help="parallel envs (default: the YAML's n_envs)")
    ap.add_argument("--out", default="runs", help="parent folder of the run folder (default: runs)")
    ap.add_argument("--name", default=None, help="run folder name (default: algo_mode_task[_rand]_sSEED)")
    ap.add_argument("--hyperparams", nargs="*", metavar="KEY=VALUE", help="override YAML hyperparameters")
    ap.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE", help="override environment arguments")
    ap.add_argument("--eval-freq", type=int, default=5000, help="env steps between evaluations (default: 5000)")
    ap.add_argument("--eval-episodes", type=int, default=5, help="episodes per evaluation (default: 5)")
    ap.add_argument("--final-eval-episodes", type=int, default=10,
                    help="episodes of the final comparison with the baselines, 0 to skip (default: 10)")
    ap.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = ap.parse_args(argv)
    cfg = TrainConfig(
        algo=args.algo, action_mode=args.action_mode, task=args.task, randomize=args.randomize,
        timesteps=args.timesteps, seed=args.seed, n_envs=args.n_envs, out=args.out, name=args.name,
        overrides=_pairs(args.hyperparams), env_overrides=_pairs(args.env_kwargs), eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes, final_eval_episodes=args.final_eval_episodes,
        progress_bar=not args.no_progress,
    )  # fmt: skip
    run = train(cfg)
    print(f"run folder: {run}")
    if args.final_eval_episodes > 0:
        compare_with_baselines(run, episodes=args.final_eval_episodes, seed=args.seed)


if __name__ == "__main__":
    main()
