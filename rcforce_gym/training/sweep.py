"""Hyperparameter search with Optuna over train.py's runs, spread over as many workers as share one storage.

    python -m rcforce_gym.training.sweep --storage sweep.log --study-name torque_poles --n-trials 10 \\
        --env ContactForceTorquePoles-v0

Every worker is this same command, started on any machine that reaches the storage; Optuna's storage is
the only coordination (each worker asks it for the next trial number and the sampler reads every worker's
finished trials from it).  ``--storage`` is an Optuna RDB URL (``sqlite:///sweep.db`` on one machine,
``postgresql://...`` or ``mysql+pymysql://...`` for a cluster) or, as rl_zoo3 reads it, a path ending in
``.log``: Optuna's journal file, for workers that share a filesystem.

A trial is one train.py run (:func:`rcforce_gym.training.config.resolve`,
:func:`rcforce_gym.training.run.train`) with the preset's YAML, the fixed ``--hyperparams`` and the
hyperparameters the sampler suggests (:data:`SEARCH_SPACES`), written to ``OUT/STUDY/trial_NNNN``; its
value is the run's best validation score (N, lower is better: the benchmark's headline error on
validation episodes of the training conditions, on the development split's seeds; the test split is
never touched).  ``--best`` prints the best trial's hyperparameters as the YAML lines they take in
``agents/hyperparams/ALGO_NAME.yml``.

rl_zoo3's own ``--optimize --storage`` is not used: it trains on the preset's env alone (it ignores the
YAML's ``train_py`` block, so not on the rated conditions), samples its own network sizes, and scores a
trial by the episode reward of evaluation envs seeded as the training envs are (training seeds, not the
development split's, and not the benchmark's metric).

Needs the ``zoo`` extra (optuna); nothing in the core imports this module.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import socket
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rcforce_gym.presets import PRESETS

try:  # the zoo extra's optuna and the train extra's packages: a core install gets one line saying how to add them
    import optuna
    import yaml

    from rcforce_gym.training.cli import _pairs
    from rcforce_gym.training.config import TrainConfig, resolve
    from rcforce_gym.training.run import train
except ImportError as err:
    MISSING: ImportError | None = err
else:
    MISSING = None


def _ppo_space(trial) -> dict[str, Callable[[], Any]]:
    """PPO's searched hyperparameters, each a thunk that asks ``trial`` for it (only those not fixed are asked)."""
    return {
        "learning_rate": lambda: trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "n_epochs": lambda: trial.suggest_int("n_epochs", 3, 20),
        "gamma": lambda: trial.suggest_float("gamma", 0.95, 0.999),
        "gae_lambda": lambda: trial.suggest_float("gae_lambda", 0.8, 0.99),
        "clip_range": lambda: trial.suggest_float("clip_range", 0.1, 0.4),
        "ent_coef": lambda: trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
    }


#: the searched hyperparameters by algorithm (rl-baselines3-zoo's keys, each inside check_hyperparams' valid range);
#: the batch size and n_steps stay the YAML's (or --hyperparams'), which keeps every rollout a whole number of batches
SEARCH_SPACES = {"ppo": _ppo_space}

#: the study's user attribute holding the trials' common configuration (a joining worker must match it)
CONFIG_ATTR = "rcforce_sweep_config"


def open_storage(url: str):
    """Optuna's storage for ``url``: a journal file for a path ending in ``.log`` (rl_zoo3's convention; its folder
    made), else the RDB URL itself (``sqlite:///FILE``, ``postgresql://...``, ``mysql+pymysql://...``)."""
    if not isinstance(url, str) or not url:
        raise ValueError(f"storage must be an Optuna RDB URL or a journal file path ending in .log, got {url!r}")
    if url.endswith(".log"):
        Path(url).parent.mkdir(parents=True, exist_ok=True)
        return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(url))
    return url


def suggest(trial, algo: str, fixed: dict[str, Any]) -> dict[str, Any]:
    """The hyperparameters ``trial`` suggests for ``algo``, those in ``fixed`` (the --hyperparams) not searched."""
    if algo not in SEARCH_SPACES:
        raise ValueError(f"algo must be one of {sorted(SEARCH_SPACES)} (the searched algorithms), got {algo!r}")
    return {key: ask() for key, ask in SEARCH_SPACES[algo](trial).items() if key not in fixed}


def worker_id() -> str:
    """This worker's name in its trials' ``worker`` attribute: ``HOST:PID``."""
    return f"{socket.gethostname()}:{os.getpid()}"


def _flag_value(value: Any) -> str:
    """A hyperparameter's value as train.py's --hyperparams parses it back (YAML, one line)."""
    if isinstance(value, bool) or not isinstance(value, float):
        text = yaml.safe_dump(value, default_flow_style=True, width=10**6).removesuffix("\n...\n").strip()
    else:  # repr's shortest round trip; YAML 1.1 reads 1e-05 as a string, 1.0e-05 as the float
        mantissa, e, exponent = repr(value).partition("e")
        text = mantissa + ("" if "." in mantissa or not e else ".0") + e + exponent
    if yaml.safe_load(text) != value:
        raise ValueError(f"hyperparameter value {value!r} does not survive a command line as YAML ({text!r})")
    return text


def train_command(cfg: TrainConfig) -> str:
    """The train.py command that reruns the trial ``cfg`` (agent.json's ``command``)."""
    args = ["python", "train.py", "--algo", cfg.algo, "--env", cfg.env_id, "--seed", str(cfg.seed),
            "--time-budget", repr(cfg.time_budget or 0), "--out", cfg.out, "--name", str(cfg.name),
            "--eval-freq", str(cfg.eval_freq), "--validation-episodes", str(cfg.validation_episodes),
            "--final-eval-episodes", "0", "--no-progress"]  # fmt: skip
    for flag, value in (("--conditions", cfg.conditions), ("--timesteps", cfg.timesteps), ("--n-envs", cfg.n_envs)):
        if value is not None:
            args += [flag, str(value)]
    if cfg.overrides:
        args += ["--hyperparams", *(f"{k}={_flag_value(v)}" for k, v in cfg.overrides.items())]
    return " ".join(shlex.quote(a) for a in args)


def shared_config(base: TrainConfig) -> dict[str, Any]:
    """What every trial of a study shares (the study's :data:`CONFIG_ATTR`): the run's request less its name."""
    record = dataclasses.asdict(base)
    for key in ("name", "out", "command", "force", "progress_bar"):
        record.pop(key)
    return json.loads(json.dumps(record))  # plain JSON types, as the storage returns them


def join_study(storage, study_name: str, base: TrainConfig):
    """The study ``study_name`` on ``storage`` (created if missing, ``load_if_exists``), minimizing the score;
    ValueError if it was started with another configuration (another preset, budget or fixed hyperparameter)."""
    # constant_liar: the other workers' running trials count as the worst so far, so a worker suggests away from them
    sampler = optuna.samplers.TPESampler(constant_liar=True)
    study = optuna.create_study(storage=storage, study_name=study_name, direction="minimize", load_if_exists=True,
                                sampler=sampler)  # fmt: skip
    if study.direction != optuna.study.StudyDirection.MINIMIZE:
        raise ValueError(f"study {study_name!r} maximizes; a sweep's score (N) is minimized: choose another name")
    mine = shared_config(base)
    theirs = study.user_attrs.get(CONFIG_ATTR)
    if theirs is None:  # the first worker; two first workers write the same value
        study.set_user_attr(CONFIG_ATTR, mine)
    elif theirs != mine:
        diff = sorted(k for k in set(mine) | set(theirs) if mine.get(k) != theirs.get(k))
        raise ValueError(f"study {study_name!r} was started with another configuration ({', '.join(diff)} differ: "
                         f"{ {k: theirs.get(k) for k in diff} }); run the same command, or choose another name")  # fmt: skip
    return study


def objective(trial, base: TrainConfig, out: Path) -> float:
    """Train the trial's run (``base`` with the suggested hyperparameters) into ``out``/trial_NNNN; its best
    validation score (N: the mean headline error on development seeds)."""
    overrides = {**base.overrides, **suggest(trial, base.algo, base.overrides)}
    cfg = dataclasses.replace(base, overrides=overrides, out=str(out), name=f"trial_{trial.number:04d}")
    cfg = dataclasses.replace(cfg, command=train_command(cfg))
    trial.set_user_attr("worker", worker_id())
    run = train(resolve(cfg))
    agent = json.loads((run / "agent.json").read_text())
    score = float(agent["validation"]["score"])
    if not math.isfinite(score):  # never stored: validation_score counts a terminated episode as a finite error
        raise RuntimeError(f"trial {trial.number}: validation score {score!r} is not finite ({run})")
    trial.set_user_attr("run", str(run))
    trial.set_user_attr("samples", int(agent["samples"]))
    trial.set_user_attr("failed_seed", "failed" in agent)  # its best is the initial network (train.py's warning)
    return score


def best_yaml(study) -> str:
    """The best trial's hyperparameters as the YAML lines they take in the preset's block of
    ``agents/hyperparams/ALGO_NAME.yml``, with its score and run folder as a comment."""
    best = study.best_trial
    head = f"# {study.study_name}: trial {best.number}, validation score {best.value:.4g} N, {best.user_attrs['run']}"
    return head + "\n" + yaml.safe_dump(dict(best.params), sort_keys=True)


def _parser() -> argparse.ArgumentParser:
    """The sweep's command line: the storage and study, and train.py's options that every trial shares."""
    ap = argparse.ArgumentParser(description="A worker of an Optuna hyperparameter search over train.py's runs.")
    ap.add_argument("--storage", required=True, help="Optuna RDB URL (sqlite:///sweep.db, postgresql://...) or a "
                    "journal file path ending in .log; every worker of a study names the same")  # fmt: skip
    ap.add_argument("--study-name", required=True, help="the study's name in the storage (created if missing)")
    ap.add_argument("--n-trials", type=int, help="trials this worker runs (default: 10; the study's total is the "
                    "sum over its workers)")  # fmt: skip
    ap.add_argument("--best", action="store_true", help="print the best trial's hyperparameters as YAML and exit")
    ap.add_argument("--algo", choices=sorted(SEARCH_SPACES), default="ppo", help="SB3 algorithm (default: ppo)")
    presets = [p.id for p in PRESETS.values() if p.name not in ("default", "paper", "stable_gains")]  # train.py's
    ap.add_argument("--env", choices=presets, default="ContactForceGains-v0", help="the preset to train in "
                    "(default: ContactForceGains-v0)")  # fmt: skip
    ap.add_argument("--conditions", default=None, help="train.py's --conditions (default: the YAML's)")
    ap.add_argument("--timesteps", type=int, default=None, help="env steps per trial at most (default: the YAML's)")
    ap.add_argument("--time-budget", type=float, default=600.0, help="seconds per trial at most, 0 for none "
                    "(default: 600, the shipped recipes')")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0, help="every trial's training seed (default: 0: paired trials)")
    ap.add_argument("--n-envs", type=int, default=None, help="parallel envs per trial (default: the YAML's)")
    ap.add_argument("--hyperparams", nargs="*", metavar="KEY=VALUE", help="fixed hyperparameters over the YAML's "
                    "(not searched)")  # fmt: skip
    ap.add_argument("--eval-freq", type=int, default=50_000, help="env steps between validations (default: 50000)")
    ap.add_argument("--validation-episodes", type=int, default=4, help="validation episodes per condition (default: 4)")
    ap.add_argument("--out", default="sweeps", help="trial runs go to OUT/STUDY/trial_NNNN (default: sweeps)")
    return ap


def _config(ap: argparse.ArgumentParser, args) -> TrainConfig:
    """Every trial's common request, checked as train.py checks a run (exit 2 with one line if refused)."""
    for flag, value, low in (("--n-trials", args.n_trials, 1), ("--timesteps", args.timesteps, 1),
                             ("--n-envs", args.n_envs, 1), ("--eval-freq", args.eval_freq, 1),
                             ("--validation-episodes", args.validation_episodes, 1)):  # fmt: skip
        if value is not None and value < low:
            ap.error(f"{flag} must be >= {low}, got {value}")
    if not (math.isfinite(args.time_budget) and args.time_budget >= 0):
        ap.error(f"--time-budget must be a finite number of seconds >= 0 (0: none), got {args.time_budget}")
    base = TrainConfig(algo=args.algo, env_id=args.env, conditions=args.conditions, timesteps=args.timesteps,
                       time_budget=args.time_budget or None, seed=args.seed, n_envs=args.n_envs,
                       overrides=_pairs(ap, "--hyperparams", args.hyperparams), eval_freq=args.eval_freq,
                       validation_episodes=args.validation_episodes, final_eval_episodes=0, progress_bar=False,
                       out=str(Path(args.out) / args.study_name))  # fmt: skip
    try:  # the fixed part of every trial, and a name no trial takes
        resolve(dataclasses.replace(base, name="sweep_check"))
    except (ValueError, FileNotFoundError) as err:
        ap.error(str(err))
    return base


def main(argv=None) -> int:
    """Run ``--n-trials`` trials of the study as one worker (or print its best with ``--best``); the exit status."""
    if MISSING is not None:
        print(f"error: the sweep needs the zoo extra ({MISSING.name} is not installed): "
              'pip install torch==2.13.0 && pip install "rcforce_gym[zoo]"', file=sys.stderr)  # fmt: skip
        return 2
    ap = _parser()
    args = ap.parse_args(argv)
    try:
        storage = open_storage(args.storage)
    except (ValueError, OSError) as err:
        ap.error(f"--storage: {err}")
    if args.best:
        try:
            print(best_yaml(optuna.load_study(storage=storage, study_name=args.study_name)), end="")
        except (KeyError, ValueError) as err:  # no such study; a study without a complete trial
            ap.error(f"--best: study {args.study_name!r} on {args.storage}: {err}")
        return 0
    base = _config(ap, args)
    try:
        study = join_study(storage, args.study_name, base)
    except ValueError as err:
        ap.error(str(err))
    Path(base.out).mkdir(parents=True, exist_ok=True)
    n_trials = 10 if args.n_trials is None else args.n_trials
    study.optimize(lambda trial: objective(trial, base, Path(base.out)), n_trials=n_trials)
    print(f"{worker_id()}: {n_trials} trials of {args.study_name!r} done; best so far:\n{best_yaml(study)}", end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
