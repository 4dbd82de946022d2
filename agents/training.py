"""Training of SB3 agents on ContactForce-v0 (the importable core of ``train.py``).

The agent trains on every condition the evaluation uses at once: the training env is a
:class:`~rcforce_gym.sb3.MixtureVecEnv` of batched cores, one per condition of :data:`CONDITIONS`
(both tasks on randomized walls, a 100 N m torque limit, a realistic 500 Hz sensor loop), each
with its share of the ``n_envs`` envs.  Every ``eval_freq`` env steps the agent is scored with
the benchmark's own metrics on validation seeds of the same conditions
(:func:`agents.evaluation.run_benchmark`); the curve goes to ``curve.csv`` and the best
checkpoint (lowest mean RMS force error, a terminated episode counted as ``TERMINATED_RMS``) is
the one a run folder ships.

A run folder holds: ``config.yml`` (the resolved configuration), ``agent.json`` (command, git
commit, seed, samples, training time, the env arguments the agent acts in, package versions),
``model.zip`` and ``vecnormalize.pkl`` (final), ``best_model.zip`` and ``best_vecnormalize.pkl``
(the best validation score), ``curve.csv`` (the training curve), ``tb/`` (TensorBoard) and
``evaluation.json`` (the agent beside the analytic baselines, paired with RC and ``stable_poles``).
"""

from __future__ import annotations

import copy
import csv
import json
import math
import platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from importlib import metadata, resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rcforce_gym.arguments import INTERFACE_ARGUMENTS

from .learned import (
    AGENT_FILE,
    BEST_MODEL_FILE,
    BEST_STATS_FILE,
    MODEL_FILE,
    STATS_FILE,
    algorithm_class,
    check_frame_stack,
)

ENV_ID = "ContactForce-v0"
#: keys of a hyperparameter block that are not arguments of the SB3 algorithm
NON_ALGO_KEYS = (
    "n_timesteps",
    "policy",
    "normalize",
    "n_envs",
    "env_kwargs",
    "noise_type",
    "noise_std",
    "initial_action",
    "frame_stack",
)
#: the YAML block of train.py's own options, which rl_zoo3 (it reads the env id's block) ignores
TRAIN_PY_BLOCK = "train_py"
#: env arguments that define how an agent acts (kept for evaluation): the interface group
INTERFACE_KWARGS = INTERFACE_ARGUMENTS
PACKAGES = ("rcforce_gym", "gymnasium", "mujoco", "numba", "numpy", "stable_baselines3", "torch")
#: the walls, targets, starts and noise of training (the evaluation holds out its own seeds)
TRAIN_RANDOMIZATION = {
    "wall_position": (1.1, 1.25),
    "wall_stiffness": (50.0, 600.0),
    "force_target": (10.0, 20.0),
    "force_noise_std": (0.0, 0.05),
    "start_offset": 0.05,
}
#: the realistic sensor loop, randomized around the evaluation's (agents.evaluation.REALISTIC_SENSOR)
SENSOR_RANDOMIZATION = {
    **TRAIN_RANDOMIZATION,
    "sensor_delay": (0, 2),
    "force_filter_hz": (100.0, 1000.0),
    "force_noise_std": (0.0, 0.1),
    "force_bias": (-0.02, 0.02),
}
#: training conditions: (name, share of the envs, env arguments)
CONDITIONS: dict[str, list[tuple[str, float, dict[str, Any]]]] = {
    "all": [
        ("regulation", 0.3, {"task": "regulation", "randomize": TRAIN_RANDOMIZATION}),
        ("tracking", 0.3, {"task": "tracking", "randomize": TRAIN_RANDOMIZATION}),
        (
            "torque_limited_regulation",
            0.1,
            {"task": "regulation", "randomize": TRAIN_RANDOMIZATION, "torque_limit": 100.0},
        ),
        ("torque_limited_tracking", 0.1, {"task": "tracking", "randomize": TRAIN_RANDOMIZATION, "torque_limit": 100.0}),
        (
            "sensor_regulation",
            0.1,
            {"task": "regulation", "randomize": SENSOR_RANDOMIZATION, "control_frequency": 500.0},
        ),
        ("sensor_tracking", 0.1, {"task": "tracking", "randomize": SENSOR_RANDOMIZATION, "control_frequency": 500.0}),
    ],
}
#: validation seeds (training seeds env i with seed + i, each generator running on across episodes; the
#: benchmark holds out 1 000 000 on)
VALIDATION_SEED = 500_000
#: RMS force error (N) a terminated validation episode counts as
TERMINATED_RMS = 100.0


@dataclass
class TrainConfig:
    """What to train.

    Attributes:
        algo: "ppo" (default), "sac" or "td3".
        action_mode: "gains" (tune the force law), "residual" (replace it: v) or "torque".
        conditions: "all" (every evaluation condition, :data:`CONDITIONS`) or "task" (only
            ``task`` with ``randomize``).
        task: "regulation" or "tracking" (with ``conditions="task"``).
        randomize: randomize the walls (with ``conditions="task"``).
        timesteps: env steps at most; None takes the YAML's n_timesteps.
        time_budget: seconds of training at most (the run stops there), None for none.
        seed: one seed for the envs, the networks and the validation.
        n_envs: parallel environments; None takes the YAML's.
        out: parent folder of the run folder.
        name: run folder name; default "{algo}_{action_mode}_{conditions or task}_s{seed}".
        overrides: hyperparameters that replace the YAML's (e.g. {"learning_rate": 1e-3}).
        env_overrides: environment arguments that replace the YAML's env_kwargs.
        condition_overrides: environment arguments per training condition, by condition name,
            over that condition's own, the env_overrides and the YAML's ``train_py:
            condition_env_kwargs`` (e.g. ``{"sensor_regulation": {"reward_force_error": 0.0}}``:
            a reward term on the other conditions only).
        eval_freq: env steps between validations (all envs together).
        validation_episodes: validation episodes per condition.
        final_eval_episodes: episodes of the final comparison with the baselines.
        progress_bar: show SB3's progress bar.
        command: the command line, recorded in agent.json.
    """

    algo: str = "ppo"
    action_mode: str = "gains"
    conditions: str = "all"
    task: str = "regulation"
    randomize: bool = True
    timesteps: int | None = None
    time_budget: float | None = 600.0
    seed: int = 0
    n_envs: int | None = None
    out: str = "runs"
    name: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)
    env_overrides: dict[str, Any] = field(default_factory=dict)
    condition_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    eval_freq: int = 50_000
    validation_episodes: int = 4
    final_eval_episodes: int = 10
    progress_bar: bool = True
    command: str | None = None


def hyperparams_file(algo: str, action_mode: str) -> Path:
    return Path(str(resources.files("agents") / "hyperparams" / f"{algo}_{action_mode}.yml"))


def load_hyperparams(algo: str, action_mode: str) -> dict[str, Any]:
    """The YAML's ``default`` block updated by its ``ContactForce-v0`` block, then by its
    ``train_py`` block (train.py's own options: ``initial_action``, ``condition_env_kwargs``)."""
    path = hyperparams_file(algo, action_mode)
    if not path.exists():
        raise FileNotFoundError(f"no hyperparameter file {path} for algo={algo!r}, action_mode={action_mode!r}")
    data = yaml.safe_load(path.read_text())
    merged = copy.deepcopy(data.get("default", {}))
    merged.update(copy.deepcopy(data.get(ENV_ID, {})))
    merged.update(copy.deepcopy(data.get(TRAIN_PY_BLOCK, {})))
    return merged


def check_initial_action(action, n_actions: int) -> np.ndarray:
    """``action`` as an (n_actions,) array of finite values in [−1, 1], or ValueError saying what was given."""
    try:
        a = np.asarray(action, dtype=float) if isinstance(action, (list, tuple, np.ndarray)) else np.array(np.nan)
    except (TypeError, ValueError):
        a = np.array(np.nan)
    if a.shape != (n_actions,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1):
        raise ValueError(f"initial_action must be {n_actions} numbers in [-1, 1], got {action!r}")
    return a


def set_initial_action(model, action) -> None:
    """Start a Gaussian actor-critic (PPO, A2C) at the deterministic action ``action`` (in [−1, 1]ⁿ)
    everywhere: the action head's bias.  SB3 initializes that head's weights orthogonally with
    gain 0.01, so the initial mean action is ``action`` up to about 1e-2 of the observation's
    normalized size; exploration keeps ``log_std_init`` around it."""
    head = getattr(model.policy, "action_net", None)
    n = model.action_space.shape[0]
    if head is None or not hasattr(head, "bias") or head.bias is None or head.bias.shape != (n,):
        raise ValueError(
            f"initial_action needs a Gaussian actor-critic (PPO, A2C) with a {n}-action head, "
            f"not {type(model).__name__}"
        )
    a = check_initial_action(action, n)
    import torch

    with torch.no_grad():
        head.bias.copy_(torch.as_tensor(a, dtype=head.bias.dtype))


def resolve(cfg: TrainConfig) -> dict[str, Any]:
    """The full configuration of a run: hyperparameters, env arguments, conditions, budget, seed."""
    algorithm_class(cfg.algo)  # validates the name
    if cfg.conditions not in (*CONDITIONS, "task"):
        raise ValueError(f"conditions must be one of {[*CONDITIONS, 'task']}, got {cfg.conditions!r}")
    hp = load_hyperparams(cfg.algo, cfg.action_mode)
    hp.update(cfg.overrides)
    check_frame_stack(hp.get("frame_stack", 1))
    interface = dict(hp.pop("env_kwargs", {}) or {})
    interface["action_mode"] = cfg.action_mode
    interface.update(cfg.env_overrides)
    # the YAML's per-condition arguments apply to those of its conditions a run has (none of the
    # sensor ones with --conditions task); the command line's must name one of the run's own
    per_condition = copy.deepcopy(hp.pop("condition_env_kwargs", {}) or {})
    known = {c for parts in CONDITIONS.values() for c, _, _ in parts}  # the task names among them
    if set(per_condition) - known:
        raise ValueError(
            f"the YAML's condition_env_kwargs name no training condition: {sorted(set(per_condition) - known)} "
            f"(valid: {sorted(known)})"
        )
    for c, kw in cfg.condition_overrides.items():
        per_condition.setdefault(c, {}).update(kw)
    # the budget and the env count live at the top of the resolved config only (no stale copies)
    yaml_steps, yaml_envs = hp.pop("n_timesteps", 10_000_000), hp.pop("n_envs", 1)
    timesteps = int(cfg.timesteps if cfg.timesteps is not None else yaml_steps)
    n_envs = int(cfg.n_envs if cfg.n_envs is not None else yaml_envs)
    if timesteps <= 0 or n_envs <= 0:
        raise ValueError(f"timesteps and n_envs must be positive, got {timesteps} and {n_envs}")
    if cfg.conditions == "task":
        parts = [(cfg.task, 1.0, {"task": cfg.task, "randomize": TRAIN_RANDOMIZATION if cfg.randomize else False})]
    else:
        parts = CONDITIONS[cfg.conditions]
    unknown = sorted(set(cfg.condition_overrides) - {c for c, _, _ in parts})
    if unknown:
        raise ValueError(
            f"condition overrides name no training condition: {unknown} (valid: {[c for c, _, _ in parts]})"
        )
    parts = [(c, share, {**kw, **per_condition.get(c, {})}) for c, share, kw in parts]
    scope = cfg.conditions if cfg.conditions != "task" else cfg.task + ("_rand" if cfg.randomize else "")
    name = cfg.name or f"{cfg.algo}_{cfg.action_mode}_{scope}_s{cfg.seed}"
    return {
        "name": name,
        "algo": cfg.algo,
        "seed": int(cfg.seed),
        "timesteps": timesteps,
        "time_budget_s": cfg.time_budget,
        "n_envs": n_envs,
        "env_id": ENV_ID,
        "env_kwargs": interface,
        "conditions": [{"name": c, "share": share, "env_kwargs": kw} for c, share, kw in parts],
        "hyperparams": hp,
        "eval_freq": cfg.eval_freq,
        "validation_episodes": cfg.validation_episodes,
        "final_eval_episodes": cfg.final_eval_episodes,
    }


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def git_commit() -> str | None:
    """The repository's commit (with "+dirty" if the tree has changes), or None outside a checkout."""
    root = Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def part_kwargs(interface: dict[str, Any], condition: dict[str, Any]) -> dict[str, Any]:
    """A condition's env arguments with the agent's interface; the frame skip keeps the agent's
    decision period at the condition's control rate."""
    kwargs = {**interface, **condition}
    rate = float(condition.get("control_frequency", 1000.0))
    if "frame_skip" in interface:
        kwargs["frame_skip"] = max(
            1, round(interface["frame_skip"] * rate / float(interface.get("control_frequency", 1000.0)))
        )
    return kwargs


def make_training_env(conf: dict[str, Any], n_envs: int, seed: int, normalize: bool, training: bool):
    """The conditions as one SB3 VecEnv (env i seeded with ``seed`` + i), with ``VecMonitor``,
    optionally ``VecNormalize`` and, with the hyperparameter ``frame_stack`` k > 1,
    ``VecFrameStack`` over the normalized observations (rl_zoo3's order).  Conditions that differ
    only in per-env arguments (task, torque limit: ``agents.evaluation.PER_ENV_OPTIONS``) share one
    batched core; the others (another control rate or randomization) get their own."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecMonitor, VecNormalize

    from rcforce_gym.sb3 import ContactForceSB3VecEnv, MixtureVecEnv

    from .evaluation import PER_ENV_OPTIONS

    conditions = conf["conditions"]
    shares = np.array([c["share"] for c in conditions], dtype=float)
    counts = np.maximum(1, np.floor(shares / shares.sum() * n_envs)).astype(int)
    counts[np.argmax(shares)] += max(0, n_envs - counts.sum())
    cores: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]] = {}
    for count, c in zip(counts, conditions):
        kwargs = part_kwargs(conf["env_kwargs"], c["env_kwargs"])
        per_env = {k: kwargs.pop(k) for k in PER_ENV_OPTIONS if k in kwargs}
        key = json.dumps(kwargs, sort_keys=True, default=str)
        cores.setdefault(key, (kwargs, []))[1].extend([per_env] * int(count))
    parts = [ContactForceSB3VecEnv(len(options), env_options=options, **kwargs) for kwargs, options in cores.values()]
    venv = parts[0] if len(parts) == 1 else MixtureVecEnv(parts)
    venv.seed(seed)
    venv = VecMonitor(venv)
    if normalize:
        venv = VecNormalize(
            venv,
            norm_obs=True,
            norm_reward=training,
            training=training,
            gamma=float(conf["hyperparams"].get("gamma", 0.99)),
        )
    frame_stack = check_frame_stack(conf["hyperparams"].get("frame_stack", 1))
    if frame_stack > 1:
        venv = VecFrameStack(venv, frame_stack)
    return venv


def validation_scenarios(conf: dict[str, Any], episodes: int):
    """The conditions as benchmark scenarios on validation seeds."""
    from .evaluation import Scenario

    out = []
    for k, c in enumerate(conf["conditions"]):
        seeds = tuple(range(VALIDATION_SEED + 1000 * k, VALIDATION_SEED + 1000 * k + episodes))
        out.append(Scenario(c["name"], "validation", dict(c["env_kwargs"]), seeds))
    return out


class _PlainDumper(yaml.SafeDumper):
    """config.yml without YAML anchors: every condition spells out its ranges."""

    def ignore_aliases(self, data) -> bool:
        return True


#: the analytic laws drawn on the training curves, scored on the same validation episodes
REFERENCE_BASELINES = ("reaction_compensation", "parallel")


def baseline_validation(run: str | Path, names=REFERENCE_BASELINES) -> dict[str, float]:
    """The validation score of analytic baselines on a run's own validation conditions and seeds
    (what its curve.csv scores the agent on), by name: the reference lines of the training curves."""
    from .evaluation import baseline_specs, run_benchmark

    conf = yaml.safe_load((Path(run) / "config.yml").read_text())
    specs = [s for s in baseline_specs() if s.name in names]
    rows = run_benchmark(specs, validation_scenarios(conf, conf["validation_episodes"]), progress=False)
    return {s.name: validation_score([r for r in rows if r["policy"] == s.name])["score"] for s in specs}


def validation_score(rows: list[dict[str, Any]]) -> dict[str, float]:
    """score: the mean RMS force error (N; a terminated episode, or one without contact, counts as
    TERMINATED_RMS); the termination rate; the mean return."""
    rms = [
        TERMINATED_RMS if r["terminated"] or r["rms_force_error_N"] is None else r["rms_force_error_N"] for r in rows
    ]
    return {
        "score": float(np.mean(rms)),
        "terminated": float(np.mean([r["terminated"] for r in rows])),
        "episode_return": float(np.mean([r["episode_return"] for r in rows])),
    }


def _algo_kwargs(hp: dict[str, Any], n_actions: int) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in NON_ALGO_KEYS}
    if hp.get("noise_type"):
        from stable_baselines3.common.noise import NormalActionNoise

        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type {hp['noise_type']!r} is not supported; use 'normal'")
        std = float(hp.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), std * np.ones(n_actions))
    return kwargs


def train(cfg: TrainConfig) -> Path:
    """Train one agent; return its run folder."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed

    from .evaluation import PolicySpec, run_benchmark
    from .learned import LearnedPolicy

    conf = resolve(cfg)
    run = Path(cfg.out) / conf["name"]
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.yml").write_text(yaml.dump(conf, Dumper=_PlainDumper, sort_keys=False))
    # one seeding block: python, numpy, torch and the envs all derive from conf["seed"]
    torch.set_num_threads(1)
    set_random_seed(conf["seed"])
    hp = conf["hyperparams"]
    normalize = bool(hp.get("normalize", True))
    frame_stack = int(hp.get("frame_stack", 1))
    venv = make_training_env(conf, conf["n_envs"], conf["seed"], normalize, training=True)
    scenarios = validation_scenarios(conf, conf["validation_episodes"])
    curve_rows: list[dict[str, Any]] = []
    best = {"score": math.inf}
    start = time.time()

    budget = conf["time_budget_s"]

    class Validate(BaseCallback):
        """Every eval_freq env steps: the benchmark's metrics on validation seeds; keep the best.

        With a time budget it also ends training early enough that the final validation ends
        within the budget (train_seconds counts everything from the first env step): it reserves
        1.2 × the latest validation's duration plus the longest gap between two env steps (an
        algorithm's update), and skips a checkpoint validation that would eat into the reserve."""

        def __init__(self):
            super().__init__()
            self.last = -math.inf
            self.seconds = 0.0  # the latest validation's duration
            self.longest_gap = 0.0  # the longest time between two env steps, validations excluded
            self.previous = None

        def _reserve(self) -> float:
            return 1.2 * self.seconds + self.longest_gap

        def _on_step(self) -> bool:
            now = time.time()
            if self.previous is not None:
                self.longest_gap = max(self.longest_gap, now - self.previous)
            self.previous = now
            if budget is not None and now - start + self._reserve() >= budget:
                return False
            due = self.num_timesteps - self.last >= conf["eval_freq"]
            if due and (budget is None or now - start + self.seconds + self._reserve() < budget):
                self.validate()
                self.previous = time.time()
            return True

        def validate(self) -> None:
            self.last = self.num_timesteps
            began = time.time()
            # the live statistics: they do not move while the validation runs
            policy = LearnedPolicy(
                self.model,
                self.model.get_vec_normalize_env(),
                conf["env_kwargs"],
                name="candidate",
                frame_stack=frame_stack,
            )
            spec = PolicySpec(
                "candidate", "object", {"policy": policy, "env_kwargs": conf["env_kwargs"], "mode": cfg.action_mode}
            )
            score = validation_score(run_benchmark([spec], scenarios, progress=False))
            self.seconds = time.time() - began
            row = {"timesteps": self.num_timesteps, "seconds": round(time.time() - start, 1), **score}
            curve_rows.append(row)
            with open(run / "curve.csv", "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(row))
                writer.writeheader()
                writer.writerows(curve_rows)
            if score["score"] < best["score"]:
                best.update(row)
                self.model.save(run / BEST_MODEL_FILE)
                if normalize:
                    self.model.get_vec_normalize_env().save(str(run / BEST_STATS_FILE))

    validate = Validate()
    algo_cls = algorithm_class(conf["algo"])
    model = algo_cls(
        hp.get("policy", "MlpPolicy"),
        venv,
        seed=conf["seed"],
        device="cpu",
        verbose=0,
        tensorboard_log=str(run / "tb"),
        **_algo_kwargs(hp, venv.action_space.shape[0]),
    )
    if hp.get("initial_action") is not None:
        set_initial_action(model, hp["initial_action"])
    model.learn(total_timesteps=conf["timesteps"], callback=validate, progress_bar=cfg.progress_bar)
    validate.validate()  # a last validation of the final weights
    wall = time.time() - start
    model.save(run / MODEL_FILE)
    if normalize:
        venv.save(str(run / STATS_FILE))
    agent = {
        "name": conf["name"],
        "algo": conf["algo"],
        "seed": conf["seed"],
        "command": cfg.command,
        "git_commit": git_commit(),
        "env_kwargs": {k: v for k, v in conf["env_kwargs"].items() if k in INTERFACE_KWARGS},
        "frame_stack": frame_stack,
        "conditions": [c["name"] for c in conf["conditions"]],
        "samples": int(model.num_timesteps),
        # env steps × frame_skip: with decide_at_contact an upper bound (each episode's contact step is shorter)
        "control_steps": int(model.num_timesteps) * int(conf["env_kwargs"].get("frame_skip", 1)),
        "train_seconds": round(wall, 1),
        "shipped_model": f"{BEST_MODEL_FILE}: the lowest validation score (mean RMS force error, a terminated episode "
        f"counted as {TERMINATED_RMS:g} N) on seeds {VALIDATION_SEED} on, at {best.get('timesteps')} samples",
        "validation": {k: best.get(k) for k in ("timesteps", "score", "terminated", "episode_return")},
        # the analytic laws on the same validation episodes, with the same code: the reference lines
        # of the training-curve figure (computed after the clock stopped)
        "validation_baselines": baseline_validation(run),
        "versions": package_versions(),
    }
    (run / AGENT_FILE).write_text(json.dumps(agent, indent=2))
    venv.close()
    return run


def compare_with_baselines(run: str | Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    """Evaluate the run's agent beside the analytic baselines on the randomized regulation scenario."""
    from .evaluation import compare_on_scenario

    run = Path(run)
    seeds = list(range(seed + 100_000, seed + 100_000 + episodes))  # held out from training's seeds
    summary = compare_on_scenario(run, {"task": "regulation", "randomize": True}, seeds)
    (run / "evaluation.json").write_text(json.dumps(summary, indent=2, allow_nan=False))
    return summary


def command_line() -> str:
    """This process's command line, quoted so that a shell replays it."""
    import shlex

    return " ".join(shlex.quote(a) for a in ["python", *sys.argv])
