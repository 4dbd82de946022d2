"""Training of SB3 agents on ContactForce-v0's presets: the execution of a resolved run (``train.py``'s core).

:func:`train` executes a :class:`~rcforce_gym.training.config.RunSpec`
(:func:`rcforce_gym.training.config.resolve`, where every value of the run is derived and checked) and
derives none of it again.  The agent trains on every condition the evaluation uses at once: the
training env is a :class:`~rcforce_gym.sb3.MixtureVecEnv` of batched cores, one per condition of
:data:`rcforce_gym.training.config.CONDITIONS` (both tasks on randomized walls, a 100 N m torque limit,
a realistic 500 Hz sensor loop), each with its share of the ``n_envs`` envs.  Every ``eval_seconds`` of
training (or ``eval_freq`` env steps) the agent is scored with the benchmark's own metrics on the run's
validation scenarios (:func:`rcforce_gym.running.runner.run_benchmark`, :class:`Validation`; with the rated
conditions every development scenario of the rated benchmark, :mod:`rcforce_gym.training.selection`); the
curve goes to ``curve.csv`` and the checkpoint with the lowest mean headline among the validations without a
terminated episode is the one a run folder ships (none such: the final weights, agent.json's
``no_feasible_checkpoint``).

A run folder holds: ``config.yml`` (the resolved configuration, :meth:`RunSpec.record`),
``agent.json`` (the agent in the data format of :mod:`rcforce_gym.agents.learned` with its provenance:
command, git commit, seed, samples, training time, the env id and arguments the agent acts in,
package versions), ``policy.safetensors`` and ``normalization.json`` (the best validation score's
actor and observation statistics), ``final_policy.safetensors`` and ``final_normalization.json`` (the
last weights), ``model.zip`` and ``final_model.zip`` (the same two as SB3 zips, for SB3 users),
``curve.csv`` (the training curve), ``tb/`` (TensorBoard) and ``evaluation.json`` (the agent beside
the analytic baselines, paired with RC and ``stable_poles``).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import json
import math
import os
import shlex
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnvWrapper, VecFrameStack, VecMonitor, VecNormalize

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.agents.agent_data import FINAL_SB3_FILE, INCOMPLETE_FILE, SB3_FILE, LearnedPolicy, base_law, save_agent
from rcforce_gym.agents.sb3_models import algorithm_class, policy_of
from rcforce_gym.folders import publish
from rcforce_gym.measurement.statistics import TERMINATED_RMS, validation_score
from rcforce_gym.outputs.console import print_report
from rcforce_gym.outputs.report import summary
from rcforce_gym.policies.specs import PolicySpec, baseline_specs, learned_spec
from rcforce_gym.protocol.scenarios import Scenario
from rcforce_gym.protocol.splits import split_seeds
from rcforce_gym.provenance import git_commit, package_versions
from rcforce_gym.running.runner import run_benchmark
from rcforce_gym.sb3 import ContactForceSB3VecEnv, MixtureVecEnv

from .config import RunSpec, check_free
from .hyperparams import check_initial_action
from .privileged import PrivilegedVecEnv
from .selection import best_checkpoint

#: torch's threads in training (the cores are MuJoCo's batch's)
TRAINING_THREADS = 1


@contextlib.contextmanager
def training_torch(threads: int = TRAINING_THREADS, validate_distributions: bool = False):
    """torch as training runs it, restored after: ``threads`` threads, and the argument checks of
    ``torch.distributions`` off (each of SB3's Gaussian policy heads checks its mean and std at every forward pass
    and log-probability: 8 % of PPO's update and 17 % of a rollout's forward pass on the 64 × 64 recipes).  The
    numbers are the same bit for bit: the checks compute nothing, they raise on a NaN mean or std, and a
    diverged network's NaN action is still refused by the env's own check (:func:`rcforce_gym.spaces.validate_actions`)."""
    threads_before, validate_before = torch.get_num_threads(), torch.distributions.Distribution._validate_args
    torch.set_num_threads(threads)
    torch.distributions.Distribution.set_default_validate_args(validate_distributions)
    try:
        yield
    finally:
        torch.set_num_threads(threads_before)
        torch.distributions.Distribution.set_default_validate_args(validate_before)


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
    where its episode begins (:data:`rcforce_gym.agents.agent_data.BASE_POLICIES`; the loaded agent computes the same)."""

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


def make_training_env(spec: RunSpec, training: bool = True):
    """The run's conditions as one SB3 VecEnv (env i seeded with the run's seed + i), with ``VecMonitor``,
    optionally ``VecNormalize`` and, with a frame stack k > 1, ``VecFrameStack`` over the normalized
    observations (rl_zoo3's order): one batched core per core of the spec (:attr:`RunSpec.cores`)."""
    parts = [ContactForceSB3VecEnv(len(options), env_options=list(options), **kwargs) for kwargs, options in spec.cores]
    venv = parts[0] if len(parts) == 1 else MixtureVecEnv(parts)
    venv.seed(spec.seed)
    if spec.base is not None:  # the law reads the raw observation: inside the monitor and the normalization
        venv = CorrectedLawVecEnv(venv, base_law(spec.base[0], spec.env_kwargs), spec.base[1])
    if spec.privileged_critic:  # the critic's columns: after the law (which reads the env's own), inside the monitor
        venv = PrivilegedVecEnv(venv)
    venv = VecMonitor(venv)
    if spec.normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=training, training=training, gamma=spec.gamma)
    if spec.frame_stack > 1:
        venv = VecFrameStack(venv, spec.frame_stack)
    return venv


class _PlainDumper(yaml.SafeDumper):
    """config.yml without YAML anchors: every condition spells out its ranges."""

    def ignore_aliases(self, data) -> bool:
        return True


#: the analytic laws drawn on the training curves, scored on the same validation episodes
REFERENCE_BASELINES = ("reaction_compensation", "parallel")


def baseline_validation(scenarios, names=REFERENCE_BASELINES) -> dict[str, float]:
    """The validation score of analytic baselines on a run's validation scenarios
    (:attr:`RunSpec.validation_scenarios`, what its curve.csv scores the agent on), by name: the
    reference lines of the training curves."""
    specs = [s for s in baseline_specs() if s.name in names]
    rows = run_benchmark(specs, list(scenarios), progress=False)
    return {s.name: validation_score([r for r in rows if r["policy"] == s.name])["score"] for s in specs}


def snapshot(model, spec: RunSpec) -> LearnedPolicy:
    """The model's actor and its live observation statistics as data (numpy inference, as the evaluation
    runs it), in the run's interface."""
    return policy_of(model, model.get_vec_normalize_env(), spec.interface, spec.name, spec.frame_stack, spec.env_id,
                     spec.base)  # fmt: skip


def candidate_spec(policy: LearnedPolicy) -> PolicySpec:
    """A live snapshot as the benchmark runs a saved agent (:func:`rcforce_gym.policies.specs.learned_spec`'s
    params: its mode, name, id and its own env arguments, its interface, which the runner joins to each
    scenario's as it joins a shipped agent's)."""
    params = {"policy": policy, "mode": policy.action_mode, "name": policy.name, "env_id": policy.env_id,
              "env_kwargs": policy.env_kwargs()}  # fmt: skip
    return PolicySpec("candidate", "object", params)


class Validation(BaseCallback):
    """Every ``eval_freq`` env steps (or, with ``eval_freq`` None, every ``eval_seconds`` of training, the
    validations' own time left out): the benchmark's metrics on the run's validation scenarios, the row appended
    to ``curve.csv``; the checkpoint :func:`~rcforce_gym.training.selection.best_checkpoint` picks among the
    rows (the lowest score among those without a terminated episode) kept (``best``) and its SB3 zip saved.

    With a time budget it also ends training early enough that the final validation ends within the
    budget (train_seconds counts everything from ``start``, before the first env step): it reserves
    1.2 × the longest validation's duration plus the longest gap between two env steps (an algorithm's
    update), and skips a checkpoint validation that would eat into the reserve.

    Args:
        spec: the run.
        work: the folder the run is written into.
        start: the run's clock start (``time.time()``, s).
    """

    def __init__(self, spec: RunSpec, work: Path, start: float):
        super().__init__()
        self.spec, self.work, self.start = spec, work, start
        self.rows: list[dict[str, Any]] = []
        self.first: dict[str, Any] = {}  # the first validation's row: the initial network's
        self.best: dict[str, Any] = {"score": math.inf, "policy": None}  # policy None: no feasible checkpoint yet
        self.last = -math.inf
        self.last_end = -math.inf  # time.time() at the end of the latest validation
        self.seconds = 0.0  # the latest validation's duration
        self.longest = 0.0  # the longest validation's (a busy machine's can double the latest's)
        self.total_seconds = 0.0  # every validation's, s
        self.longest_gap = 0.0  # the longest time between two env steps, validations excluded
        self.previous = None
        self.episodes = self.impacts = 0  # training episodes ended, and those that met the wall

    def _count(self) -> None:
        """The training episodes that ended at this step, and their impacts (those that touched the wall)."""
        for done, info in zip(self.locals.get("dones", ()), self.locals.get("infos", ())):
            if done:
                self.episodes += 1
                self.impacts += int(bool(info.get("touched", False)))

    def _reserve(self) -> float:
        return 1.2 * self.longest + self.longest_gap

    def _on_step(self) -> bool:
        self._count()
        now, budget = time.time(), self.spec.time_budget_s
        if self.previous is not None:
            self.longest_gap = max(self.longest_gap, now - self.previous)
        self.previous = now
        if budget is not None and now - self.start + self._reserve() >= budget:
            return False
        if self.spec.eval_freq is not None:
            due = self.num_timesteps - self.last >= self.spec.eval_freq
        else:
            due = now - self.last_end >= self.spec.eval_seconds
        if due and (budget is None or now - self.start + self.seconds + self._reserve() < budget):
            self.validate()
            self.previous = time.time()
        return True

    def validate(self) -> LearnedPolicy:
        """Score the current weights, record the row, keep them if best; return their policy."""
        self.last = self.num_timesteps
        began = time.time()
        policy = snapshot(self.model, self.spec)
        episodes = run_benchmark([candidate_spec(policy)], list(self.spec.validation_scenarios), progress=False)
        score = validation_score(episodes)
        self.last_end = time.time()
        self.seconds = self.last_end - began
        self.total_seconds += self.seconds
        self.longest = max(self.longest, self.seconds)
        row = {"timesteps": self.num_timesteps, "seconds": round(self.last_end - self.start, 1), **score,
               "terminations": int(sum(bool(r["terminated"]) for r in episodes)), "episodes": len(episodes),
               "validation_seconds": round(self.seconds, 2)}  # fmt: skip
        self.rows.append(row)
        self.first = self.rows[0]  # the initial network's (the first validation runs before any update)
        with open(self.work / "curve.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(row))
            writer.writeheader()
            writer.writerows(self.rows)
        if best_checkpoint(self.rows) == len(self.rows) - 1:  # this one is the pick so far
            self.best.update(row, policy=policy)
            self.model.save(self.work / SB3_FILE)  # the same weights as an SB3 zip, for SB3 users
        return policy


def _start_folder(spec: RunSpec) -> Path:
    """The hidden sibling of the run folder that the run is written into, holding an ``INCOMPLETE``
    marker and ``config.yml``."""
    check_free(spec.run, spec.force)  # again at the first write: another run may have taken the name since
    work = spec.run.parent / f".{spec.run.name}.partial-{os.getpid()}"
    work.mkdir(parents=True)
    (work / INCOMPLETE_FILE).write_text("train.py has not finished this run\n")
    (work / "config.yml").write_text(yaml.dump(spec.record(), Dumper=_PlainDumper, sort_keys=False))
    return work


def _new_model(spec: RunSpec, venv, work: Path):
    """The untrained SB3 model of the run on ``venv`` (TensorBoard logs in ``work``/tb), at its initial action."""
    kwargs = copy.deepcopy(spec.algo_kwargs)  # SB3 keeps (and may fill in) its policy_kwargs: not the spec's
    if spec.action_noise_std is not None:
        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), spec.action_noise_std * np.ones(n))
    model = algorithm_class(spec.algo)(spec.policy, venv, seed=spec.seed, device="cpu", verbose=0,
                                       tensorboard_log=str(work / "tb"), **kwargs)  # fmt: skip
    if spec.initial_action is not None:
        set_initial_action(model, spec.initial_action)
    return model


#: agent.json's ``failed`` of a run whose best validation is its initial network: never shipped as a trained agent
FAILED_SEED = "its best validation score is its initial network's: a failed seed, not a trained agent"
#: agent.json's ``no_feasible_checkpoint`` of a run every validation of which had a terminated episode
NO_FEASIBLE = "every validation had a terminated episode: no feasible checkpoint; policy is the final weights"
#: the validation row's fields agent.json records
_ROW = ("timesteps", "score", "terminated", "terminations", "episodes", "episode_return")


def _validation_fields(validation: Validation, wall: float) -> dict[str, Any]:
    """agent.json's account of the checkpoint: the shipped one's validation (the final one's where no validation
    was feasible, flagged), the initial network's (``failed`` where it is the pick), the validations' time."""
    best, first, last = validation.best, validation.first, validation.rows[-1]
    feasible = best["policy"] is not None
    shipped = best if feasible else last
    return {
        "validation": {k: shipped.get(k) for k in _ROW},
        # the initial network's validation: a run whose best is it learned nothing (a failed seed)
        "initial_validation": {k: first.get(k) for k in ("timesteps", "score", "terminated", "terminations")},
        "feasible_checkpoint": feasible,
        **({} if feasible else {"no_feasible_checkpoint": NO_FEASIBLE}),
        **({"failed": FAILED_SEED} if feasible and best.get("timesteps") == first.get("timesteps") else {}),
        "validations": len(validation.rows),
        "validation_seconds": round(validation.total_seconds, 1),
        "validation_share": round(validation.total_seconds / wall, 4) if wall > 0 else None,
    }


def _provenance(spec: RunSpec, model, validation: Validation, wall: float) -> dict[str, Any]:
    """agent.json's fields beside the agent: the command, commit, samples, time, the validation
    (:func:`_validation_fields`) and versions."""
    scenarios = spec.validation_scenarios
    return {
        "name": spec.name,
        "seed": spec.seed,
        "command": spec.command,
        "git_commit": git_commit(),
        "conditions": [c.name for c in spec.conditions],
        "samples": int(model.num_timesteps),
        # env steps × frame_skip: with decide_at_contact an upper bound (each episode's contact step is shorter)
        "control_steps": int(model.num_timesteps) * int(spec.env_kwargs.get("frame_skip", 1)),
        "train_seconds": round(wall, 1),
        # the training episodes that ended, and the impacts among them (each episode that touched the wall)
        "episodes": validation.episodes,
        "impacts": validation.impacts,
        "shipped_model": f"policy: the lowest validation score (the mean headline error, RMS after the contact "
        f"sample; an episode without it counted as {TERMINATED_RMS:g} N) among the validations without a "
        f"terminated episode, on {sum(len(s.seeds) for s in scenarios)} development episodes ({spec.validation}: "
        f"{len(scenarios)} scenarios), at {validation.best.get('timesteps')} samples (none: the final weights); "
        "final_policy: the last weights",
        **_validation_fields(validation, wall),
        # the analytic laws on the same validation episodes, with the same code: the reference lines
        # of the training-curve figure (computed after the clock stopped)
        "validation_baselines": baseline_validation(spec.validation_scenarios),
        "versions": package_versions(),
    }


def train(spec: RunSpec) -> Path:
    """Execute the run ``spec`` (:func:`rcforce_gym.training.config.resolve`); return its run folder.

    The run is written into a hidden sibling folder that holds an ``INCOMPLETE`` marker until the
    agent is saved; only then does it take its name (replacing an older run only with ``force``).
    An interrupted run leaves the sibling, which :func:`rcforce_gym.agents.learned.load_agent` refuses."""
    if not isinstance(spec, RunSpec):
        raise TypeError(f"train() takes a RunSpec: train(resolve(TrainConfig(...))), got {type(spec).__name__}")
    work = _start_folder(spec)
    # one seeding block: python, numpy, torch and the envs all derive from the run's seed
    set_random_seed(spec.seed)
    venv = make_training_env(spec, training=True)
    validation = Validation(spec, work, start=time.time())
    with training_torch():
        model = _new_model(spec, venv, work)
        model.learn(total_timesteps=spec.timesteps, callback=validation, progress_bar=spec.progress_bar)
    final = validation.validate()  # a last validation of the final weights
    wall = time.time() - validation.start
    model.save(work / FINAL_SB3_FILE)
    provenance = _provenance(spec, model, validation, wall)
    if validation.best["policy"] is None:  # no feasible checkpoint: the final weights ship, flagged
        model.save(work / SB3_FILE)
        warnings.warn(f"{spec.name}: {NO_FEASIBLE}", stacklevel=2)
    shipped = final if validation.best["policy"] is None else validation.best["policy"]
    save_agent(work, shipped, provenance, final=final)
    if "failed" in provenance:
        warnings.warn(f"{spec.name}: {FAILED_SEED}", stacklevel=2)
    venv.close()
    (work / INCOMPLETE_FILE).unlink()
    if spec.final_eval_episodes > 0:
        compare_with_baselines(work, episodes=spec.final_eval_episodes, seed=spec.seed)
    publish(work, spec.run)  # with force, the finished run replaces the old one
    return spec.run


def compare_on_scenario(run: str | Path, env_kwargs: dict[str, Any], seeds) -> dict[str, Any]:
    """A trained agent beside the analytic baselines on one scenario (the end of ``train.py``), with
    its action's one-line summary and its paired comparisons with RC and ``stable_poles``."""
    specs = [*baseline_specs(), learned_spec(run)]
    scenario = Scenario("training_scenario", "training", dict(env_kwargs), tuple(int(s) for s in seeds),
                        split="development")  # fmt: skip
    rows = run_benchmark(specs, [scenario])
    # the specs without the model's path (no machine's absolute path in the run's evaluation.json)
    policies = [
        {"name": s.name, "kind": s.kind, "params": {k: v for k, v in s.params.items() if k != "path"}} for s in specs
    ]
    doc = summary(rows, {"scenario": env_kwargs, "seeds": list(scenario.seeds), "policies": policies})
    print_report(doc, interfaces=True)
    return doc


def compare_with_baselines(run: str | Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    """Evaluate the run's agent beside the analytic baselines on the rated arm's randomized regulation, on
    development seeds."""
    run = Path(run)
    # the development split's seeds (a run's own report informs choices; the test split is never used here)
    seeds = list(split_seeds("development", "randomized", episodes))  # the same episodes for every run
    summary = compare_on_scenario(run, {"task": "regulation", "randomize": True, **RATED_ARM}, seeds)
    (run / "evaluation.json").write_text(json.dumps(summary, indent=2, allow_nan=False))
    return summary


def command_line() -> str:
    """This process's command line, quoted so that a shell replays it."""
    # a console script's absolute path is recorded by its name alone (no machine's paths in a run folder)
    name = Path(sys.argv[0]).name
    head = (
        ["python", "-m", "rcforce_gym.training"]
        if name == "__main__.py"
        else ["python", name]
        if name.endswith(".py")
        else [name]
    )
    return " ".join(shlex.quote(a) for a in [*head, *sys.argv[1:]])
