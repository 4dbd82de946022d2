"""Training of SB3 agents on ContactForce-v0's presets (the importable core of ``train.py``).

The agent trains on every condition the evaluation uses at once: the training env is a
:class:`~rcforce_gym.sb3.MixtureVecEnv` of batched cores, one per condition of
:data:`training.config.CONDITIONS` (both tasks on randomized walls, a 100 N m torque limit, a
realistic 500 Hz sensor loop), each with its share of the ``n_envs`` envs.  Every ``eval_freq``
env steps the agent is scored with the benchmark's own metrics on validation seeds of the same
conditions (:func:`evaluation.runner.run_benchmark`); the curve goes to ``curve.csv`` and the best
checkpoint (lowest mean RMS force error, a terminated episode counted as ``TERMINATED_RMS``) is
the one a run folder ships.

A run folder holds: ``config.yml`` (the resolved configuration), ``agent.json`` (command, git
commit, seed, samples, training time, the env id and arguments the agent acts in, package
versions), ``model.zip`` and ``vecnormalize.pkl`` (final), ``best_model.zip`` and
``best_vecnormalize.pkl`` (the best validation score), ``curve.csv`` (the training curve),
``tb/`` (TensorBoard) and ``evaluation.json`` (the agent beside the analytic baselines, paired
with RC and ``stable_poles``).
"""

from __future__ import annotations

import csv
import json
import math
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnvWrapper, VecFrameStack, VecMonitor, VecNormalize

from rcforce_gym.agents.learned import (
    FINAL_SB3_FILE,
    INCOMPLETE_FILE,
    SB3_FILE,
    LearnedPolicy,
    base_law,
    check_base,
    check_frame_stack,
    save_agent,
)
from rcforce_gym.agents.sb3_models import algorithm_class, policy_of
from rcforce_gym.evaluation.policies import PolicySpec, baseline_specs, learned_spec
from rcforce_gym.evaluation.provenance import git_commit, package_versions
from rcforce_gym.evaluation.report import print_report, publish, summary
from rcforce_gym.evaluation.runner import run_benchmark
from rcforce_gym.evaluation.scenarios import PER_ENV_OPTIONS, Scenario
from rcforce_gym.evaluation.statistics import TERMINATED_RMS, validation_score
from rcforce_gym.sb3 import ContactForceSB3VecEnv, MixtureVecEnv

from .config import (
    INTERFACE_KWARGS,
    NON_ALGO_KEYS,
    VALIDATION_SEED,
    TrainConfig,
    check_initial_action,
    part_kwargs,
    resolve,
)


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
    with torch.no_grad():
        head.bias.copy_(torch.as_tensor(a, dtype=head.bias.dtype))


class CorrectedLawVecEnv(VecEnvWrapper):
    """The agent's action as a correction of an analytic law (residual policy learning): the env receives
    clip(a_law + scale · a, −1, 1), a_law the law's action on the raw observation, each env's law reset
    where its episode begins (:data:`agents.learned.BASE_POLICIES`; the loaded agent computes the same)."""

    def __init__(self, venv, law, scale: float):
        super().__init__(venv)
        self.law, self.scale = law, float(scale)
        self._obs = None
        self._starts = np.ones(venv.num_envs, dtype=bool)

    def reset(self):
        self._obs = self.venv.reset()
        self._starts = np.ones(self.num_envs, dtype=bool)
        self.law.reset()
        return self._obs

    def step_async(self, actions) -> None:
        law, _ = self.law.predict(self._obs, episode_start=self._starts)
        self.venv.step_async(np.clip(law + self.scale * np.clip(actions, -1.0, 1.0), -1.0, 1.0))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs, self._starts = obs, np.asarray(dones, dtype=bool).copy()  # a done env's obs begins its next episode
        return obs, rewards, dones, infos


def run_base(conf: dict[str, Any]) -> tuple[str, float] | None:
    """The analytic law a run's agent corrects ((name, scale) from the YAML's ``base_policy``/``base_scale``)."""
    hp = conf["hyperparams"]
    return check_base((hp["base_policy"], hp.get("base_scale", 1.0))) if hp.get("base_policy") else None


def make_training_env(conf: dict[str, Any], n_envs: int, seed: int, normalize: bool, training: bool):
    """The conditions as one SB3 VecEnv (env i seeded with ``seed`` + i), with ``VecMonitor``,
    optionally ``VecNormalize`` and, with the hyperparameter ``frame_stack`` k > 1,
    ``VecFrameStack`` over the normalized observations (rl_zoo3's order).  Conditions that differ
    only in per-env arguments (task, torque limit: ``agents.evaluation.PER_ENV_OPTIONS``) share one
    batched core; the others (another control rate or randomization) get their own."""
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
    base = run_base(conf)
    if base is not None:  # the law reads the raw observation: inside the monitor and the normalization
        venv = CorrectedLawVecEnv(venv, base_law(base[0], conf["env_kwargs"]), base[1])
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
    conf = yaml.safe_load((Path(run) / "config.yml").read_text())
    specs = [s for s in baseline_specs() if s.name in names]
    rows = run_benchmark(specs, validation_scenarios(conf, conf["validation_episodes"]), progress=False)
    return {s.name: validation_score([r for r in rows if r["policy"] == s.name])["score"] for s in specs}


def _algo_kwargs(hp: dict[str, Any], n_actions: int) -> dict[str, Any]:
    kwargs = {k: v for k, v in hp.items() if k not in NON_ALGO_KEYS}
    if hp.get("noise_type"):
        if hp["noise_type"] != "normal":
            raise ValueError(f"noise_type {hp['noise_type']!r} is not supported; use 'normal'")
        std = float(hp.get("noise_std", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), std * np.ones(n_actions))
    return kwargs


def run_folder(cfg: TrainConfig, name: str) -> Path:
    """Where the run goes, or ValueError: ``name`` one plain folder name, and no finished run there unless
    ``cfg.force``."""
    if not name or Path(name).name != name or name in (".", "..") or name.startswith("."):
        raise ValueError(f"--name must be one plain folder name (no '/', not hidden), got {name!r}")
    run = Path(cfg.out) / name
    if run.exists() and not cfg.force:
        raise ValueError(f"{run} exists: a run is never overwritten; choose another --name or pass --force")
    return run


def train(cfg: TrainConfig) -> Path:
    """Train one agent; return its run folder.

    The run is written into a hidden sibling folder that holds an ``INCOMPLETE`` marker until the
    agent is saved; only then does it take its name (replacing an older run only with ``force``).
    An interrupted run leaves the sibling, which :func:`agents.learned.load_agent` refuses."""
    conf = resolve(cfg)
    run = run_folder(cfg, conf["name"])
    work = run.parent / f".{run.name}.partial-{os.getpid()}"
    work.mkdir(parents=True)
    (work / INCOMPLETE_FILE).write_text("train.py has not finished this run\n")
    (work / "config.yml").write_text(yaml.dump(conf, Dumper=_PlainDumper, sort_keys=False))
    # one seeding block: python, numpy, torch and the envs all derive from conf["seed"]
    torch.set_num_threads(1)
    set_random_seed(conf["seed"])
    hp = conf["hyperparams"]
    normalize = bool(hp.get("normalize", True))
    frame_stack = int(hp.get("frame_stack", 1))
    venv = make_training_env(conf, conf["n_envs"], conf["seed"], normalize, training=True)
    scenarios = validation_scenarios(conf, conf["validation_episodes"])
    interface = {k: v for k, v in conf["env_kwargs"].items() if k in INTERFACE_KWARGS}
    curve_rows: list[dict[str, Any]] = []
    best: dict[str, Any] = {"score": math.inf, "policy": None}
    start = time.time()

    budget = conf["time_budget_s"]

    def snapshot(model, name: str) -> LearnedPolicy:
        """The model's actor and the live statistics as data (numpy inference, as the evaluation runs it)."""
        return policy_of(model, model.get_vec_normalize_env(), interface, name, frame_stack, conf["env_id"],
                         run_base(conf))  # fmt: skip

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

        def validate(self) -> LearnedPolicy:
            self.last = self.num_timesteps
            began = time.time()
            policy = snapshot(self.model, conf["name"])
            spec = PolicySpec("candidate", "object", {"policy": policy, "env_id": conf["env_id"],
                                                      "env_kwargs": conf["env_kwargs"], "mode": policy.action_mode})  # fmt: skip
            score = validation_score(run_benchmark([spec], scenarios, progress=False))
            self.seconds = time.time() - began
            row = {"timesteps": self.num_timesteps, "seconds": round(time.time() - start, 1), **score}
            curve_rows.append(row)
            with open(work / "curve.csv", "w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=list(row))
                writer.writeheader()
                writer.writerows(curve_rows)
            if score["score"] < best["score"]:
                best.update(row, policy=policy)
                self.model.save(work / SB3_FILE)  # the same weights as an SB3 zip, for SB3 users
            return policy

    validate = Validate()
    algo_cls = algorithm_class(conf["algo"])
    model = algo_cls(
        hp.get("policy", "MlpPolicy"),
        venv,
        seed=conf["seed"],
        device="cpu",
        verbose=0,
        tensorboard_log=str(work / "tb"),
        **_algo_kwargs(hp, venv.action_space.shape[0]),
    )
    if hp.get("initial_action") is not None:
        set_initial_action(model, hp["initial_action"])
    model.learn(total_timesteps=conf["timesteps"], callback=validate, progress_bar=cfg.progress_bar)
    final = validate.validate()  # a last validation of the final weights
    wall = time.time() - start
    model.save(work / FINAL_SB3_FILE)
    meta = {
        "name": conf["name"],
        "seed": conf["seed"],
        "command": cfg.command,
        "git_commit": git_commit(),
        "conditions": [c["name"] for c in conf["conditions"]],
        "samples": int(model.num_timesteps),
        # env steps × frame_skip: with decide_at_contact an upper bound (each episode's contact step is shorter)
        "control_steps": int(model.num_timesteps) * int(conf["env_kwargs"].get("frame_skip", 1)),
        "train_seconds": round(wall, 1),
        "shipped_model": f"policy: the lowest validation score (mean RMS force error, a terminated episode counted "
        f"as {TERMINATED_RMS:g} N) on seeds {VALIDATION_SEED} on, at {best.get('timesteps')} samples; final_policy: "
        "the last weights",
        "validation": {k: best.get(k) for k in ("timesteps", "score", "terminated", "episode_return")},
        # the analytic laws on the same validation episodes, with the same code: the reference lines
        # of the training-curve figure (computed after the clock stopped)
        "validation_baselines": baseline_validation(work),
        "versions": package_versions(),
    }
    save_agent(work, best["policy"], meta, final=final)
    venv.close()
    (work / INCOMPLETE_FILE).unlink()
    if cfg.final_eval_episodes > 0:
        compare_with_baselines(work, episodes=cfg.final_eval_episodes, seed=cfg.seed)
    publish(work, run)  # with cfg.force, the finished run replaces the old one
    return run


def compare_on_scenario(run: str | Path, env_kwargs: dict[str, Any], seeds) -> dict[str, Any]:
    """A trained agent beside the analytic baselines on one scenario (the end of ``train.py``), with
    its action's one-line summary and its paired comparisons with RC and ``stable_poles``."""
    specs = [*baseline_specs(), learned_spec(run)]
    scenario = Scenario("training_scenario", "training", dict(env_kwargs), tuple(int(s) for s in seeds))
    rows = run_benchmark(specs, [scenario])
    # the specs without the model's path (no machine's absolute path in the run's evaluation.json)
    policies = [
        {"name": s.name, "kind": s.kind, "params": {k: v for k, v in s.params.items() if k != "path"}} for s in specs
    ]
    doc = summary(rows, {"scenario": env_kwargs, "seeds": list(scenario.seeds), "policies": policies})
    print_report(doc)
    return doc


def compare_with_baselines(run: str | Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    """Evaluate the run's agent beside the analytic baselines on the randomized regulation scenario."""
    run = Path(run)
    seeds = list(range(seed + 100_000, seed + 100_000 + episodes))  # held out from training's seeds
    summary = compare_on_scenario(run, {"task": "regulation", "randomize": True}, seeds)
    (run / "evaluation.json").write_text(json.dumps(summary, indent=2, allow_nan=False))
    return summary


def command_line() -> str:
    """This process's command line, quoted so that a shell replays it."""
    # a console script's absolute path is recorded by its name alone (no machine's paths in a run folder)
    argv0 = Path(sys.argv[0])
    head = [argv0.name] if argv0.suffix != ".py" else ["python", sys.argv[0]]
    return " ".join(shlex.quote(a) for a in [*head, *sys.argv[1:]])
