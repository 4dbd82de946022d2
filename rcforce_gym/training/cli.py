"""Train an SB3 agent on a ContactForce-v0 preset that tunes, corrects or replaces the force law.

    rcforce-train --env ContactForceGains-v0 --algo ppo --seed 0 --out runs     # the rated conditions, 600 s

(``python -m rcforce_gym.training``, or ``python train.py`` in a checkout: the same ``main``; it needs
the ``train`` extra.)

The shipped recipes train on the rated benchmark's conditions (``--conditions rated``: the rated arm, both tasks
on randomized walls, the realistic 500 Hz sensor loop, the randomized hardware; ``--conditions task`` for one task
only) on ``--n-envs`` batched envs, for at most ``--time-budget`` seconds.  Hyperparameters come from
agents/hyperparams/{algo}_{preset name}.yml (rl-baselines3-zoo layout, keyed by the id) and can be overridden
with --hyperparams key=value ..., --env-kwargs key=value ... and, for one training condition,
--condition-env-kwargs condition:key=value ...; values are parsed as YAML.
Every argument is checked before anything is written; an invalid one exits with status 2 and a
one-line message.  The run folder (--out/NAME, never overwritten without --force, written under a
hidden name and renamed when complete) keeps the resolved config, the command, the git commit,
seed, package versions, the training curve, the agent in the data format (rcforce_gym.agents.learned: the
best and the final weights, the observation statistics) with SB3 zips beside it, and the agent
evaluated beside the analytic baselines.
"""

from __future__ import annotations

import argparse
import math
import sys

from rcforce_gym.presets import PRESETS

try:  # the train extra's packages: a core install gets one line that says how to add them
    import yaml

    from rcforce_gym.training.config import CONDITIONS, RunSpec, TrainConfig, resolve
    from rcforce_gym.training.run import command_line, train
except ImportError as err:
    MISSING: ImportError | None = err
else:
    MISSING = None


def _pairs(ap: argparse.ArgumentParser, flag: str, items) -> dict:
    out = {}
    for item in items or []:
        if "=" not in item:
            ap.error(f"{flag} expects key=value, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError as err:
            ap.error(f"{flag} {key}: cannot parse {value!r} as YAML ({err.problem})")
    return out


def _condition_pairs(ap: argparse.ArgumentParser, items) -> dict:
    """CONDITION:KEY=VALUE items as {condition: {key: value}}."""
    out: dict = {}
    for item in items or []:
        name, sep, pair = item.partition(":")
        if not sep or not name:
            ap.error(f"--condition-env-kwargs expects CONDITION:KEY=VALUE, got {item!r}")
        out.setdefault(name, {}).update(_pairs(ap, f"--condition-env-kwargs {name}", [pair]))
    return out


def _check(ap: argparse.ArgumentParser, cfg: TrainConfig) -> RunSpec:
    """The run's spec (:func:`rcforce_gym.training.config.resolve`), or what it refuses as an argparse error
    (exit 2, one line), before a file is written."""
    try:
        return resolve(cfg)
    except (ValueError, FileNotFoundError) as err:
        ap.error(str(err))


def _parser() -> argparse.ArgumentParser:
    """train.py's command line."""
    ap = argparse.ArgumentParser(description="Train an SB3 agent on a ContactForce-v0 preset.")
    ap.add_argument("--algo", choices=("ppo", "sac", "td3"), default="ppo", help="SB3 algorithm (default: ppo)")
    ap.add_argument(
        "--env",
        choices=[p.id for p in PRESETS.values() if p.name not in ("default", "paper", "stable_gains")],
        default="ContactForceGains-v0",
        help="the registered preset to train in; its hyperparameters are agents/hyperparams/ALGO_NAME.yml "
        "(default: ContactForceGains-v0, the gains recipe)",
    )
    ap.add_argument(
        "--conditions",
        choices=(*CONDITIONS, "task"),
        default=None,
        help="rated: the rated benchmark's conditions (the shipped recipes'); all: the ideal arm's evaluation "
        "conditions; hardware: those and the ideal arm's randomized hardware; task: --task only (default: the "
        "hyperparameter file's train_py conditions, else all)",
    )
    ap.add_argument("--task", choices=("regulation", "tracking"), default="regulation", help="with --conditions task")
    ap.add_argument("--no-randomize", action="store_true", help="with --conditions task: the nominal wall only")
    ap.add_argument("--timesteps", type=int, default=None, help="env steps at most (default: the YAML's n_timesteps)")
    ap.add_argument(
        "--time-budget", type=float, default=600.0, help="seconds of training at most, 0 for none (default: 600)"
    )
    ap.add_argument("--seed", type=int, default=0, help="the one seed of the run (default: 0)")
    ap.add_argument(
        "--n-envs", type=int, default=None, help="parallel envs on the batched core (default: the YAML's n_envs)"
    )
    ap.add_argument("--out", default="runs", help="parent folder of the run folder (default: runs)")
    ap.add_argument("--name", default=None, help="run folder name (default: ALGO_NAME_CONDITIONS_sSEED)")
    ap.add_argument("--hyperparams", nargs="*", metavar="KEY=VALUE", help="override YAML hyperparameters")
    ap.add_argument("--env-kwargs", nargs="*", metavar="KEY=VALUE", help="override environment arguments")
    ap.add_argument(
        "--condition-env-kwargs",
        nargs="*",
        metavar="CONDITION:KEY=VALUE",
        help="override environment arguments of one training condition (e.g. sensor_tracking:reward_force_error=0)",
    )
    ap.add_argument(
        "--eval-seconds",
        type=float,
        default=60.0,
        help="seconds of training between validations, the validations' own left out (default: 60)",
    )
    ap.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help="env steps between validations instead of --eval-seconds (the checkpoints a rerun replays)",
    )
    ap.add_argument(
        "--validation",
        choices=("development", "conditions"),
        default=None,
        help="development: every development scenario of the rated benchmark; conditions: each training condition "
        "on validation seeds (default: development with --conditions rated, else conditions)",
    )
    ap.add_argument(
        "--validation-episodes",
        type=int,
        default=None,
        help="validation episodes: in all with development (default 100, at least 18), per condition with "
        "conditions (default 4)",
    )
    ap.add_argument(
        "--final-eval-episodes",
        type=int,
        default=10,
        help="episodes of the final comparison with the baselines, 0 to skip (default: 10)",
    )
    ap.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    ap.add_argument("--force", action="store_true", help="replace a finished run of the same --name")
    return ap


def main(argv=None):
    if MISSING is not None:
        print(f"error: training needs the train extra ({MISSING.name} is not installed): "
              'pip install torch==2.13.0 && pip install "rcforce_gym[train]"', file=sys.stderr)  # fmt: skip
        return 2
    ap = _parser()
    args = ap.parse_args(argv)
    for flag, value, low in (
        ("--timesteps", args.timesteps, 1),
        ("--n-envs", args.n_envs, 1),
        ("--eval-freq", args.eval_freq, 1),
        ("--validation-episodes", args.validation_episodes, 1),
        ("--final-eval-episodes", args.final_eval_episodes, 0),
    ):
        if value is not None and value < low:
            ap.error(f"{flag} must be >= {low}, got {value}")
    if not (math.isfinite(args.time_budget) and args.time_budget >= 0):
        ap.error(f"--time-budget must be a finite number of seconds >= 0 (0: none), got {args.time_budget}")
    cfg = TrainConfig(
        algo=args.algo,
        env_id=args.env,
        conditions=args.conditions,
        task=args.task,
        randomize=not args.no_randomize,
        timesteps=args.timesteps,
        time_budget=args.time_budget or None,
        seed=args.seed,
        n_envs=args.n_envs,
        out=args.out,
        name=args.name,
        overrides=_pairs(ap, "--hyperparams", args.hyperparams),
        env_overrides=_pairs(ap, "--env-kwargs", args.env_kwargs),
        condition_overrides=_condition_pairs(ap, args.condition_env_kwargs),
        eval_freq=args.eval_freq,
        eval_seconds=args.eval_seconds,
        validation=args.validation,
        validation_episodes=args.validation_episodes,
        final_eval_episodes=args.final_eval_episodes,
        progress_bar=not args.no_progress,
        command=command_line() if argv is None else " ".join(["python", "train.py", *argv]),
        force=args.force,
    )
    run = train(_check(ap, cfg))
    print(f"run folder: {run}")
    return 0
