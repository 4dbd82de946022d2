"""What a training run is: the preset, the hyperparameters, the conditions, resolved once into a :class:`RunSpec`.

:func:`resolve` turns what the user asks for (a :class:`TrainConfig`) into the complete, validated
spec of a run, every check done before its first write: the preset's arguments
(:mod:`rcforce_gym.presets`) under the YAML's and the command line's, the training conditions
(:data:`CONDITIONS`) with their shares and env arguments, the hyperparameters and what they set
(the frame stack, the normalization, the base law, the initial action), the validation scenarios,
the budget and the run folder.  :func:`rcforce_gym.training.run.train` only executes a spec;
``config.yml`` records :meth:`RunSpec.record`.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rcforce_gym.agents.agent_data import ALGORITHMS, check_base, check_frame_stack
from rcforce_gym.arguments import ARGUMENTS, INTERFACE_ARGUMENTS, per_env_split
from rcforce_gym.config import make_config, rescaled_frame_skip
from rcforce_gym.episode import DEFAULT_RANDOMIZATION
from rcforce_gym.folders import writable
from rcforce_gym.presets import Preset, preset
from rcforce_gym.protocol.scenarios import Scenario
from rcforce_gym.protocol.splits import DEVELOPMENT_SEED

from .conditions import CONDITIONS
from .hyperparams import NON_ALGO_KEYS, check_hyperparams, initial_action, load_hyperparams
from .selection import DEVELOPMENT_VALIDATION_EPISODES, VALIDATIONS, development_validation

#: validation seeds: the development split's (training seeds env i with seed + i, each generator running on
#: across episodes, below it; the benchmark's test split is from 1 000 000 on)
VALIDATION_SEED = DEVELOPMENT_SEED


@dataclass
class TrainConfig:
    """What to train: the user's request, resolved into a :class:`RunSpec` by :func:`resolve`.

    Attributes:
        algo: "ppo" (default), "sac" or "td3".
        env_id: the registered preset to train in (:mod:`rcforce_gym.presets`): its arguments, and its
            hyperparameters ``agents/hyperparams/{algo}_{preset name}.yml``.
        conditions: "rated" (the rated benchmark's conditions, :data:`CONDITIONS`), "all" (the ideal arm's
            evaluation conditions), "hardware" (those and the ideal arm's randomized hardware) or "task" (only
            ``task`` with ``randomize``); None: the YAML's ``train_py: conditions``, else "all".
        task: "regulation" or "tracking" (with ``conditions="task"``).
        randomize: randomize the walls (with ``conditions="task"``).
        timesteps: env steps at most; None takes the YAML's n_timesteps.
        time_budget: seconds of training at most (the run stops there), None for none.
        seed: one seed for the envs, the networks and the validation.
        n_envs: parallel environments; None takes the YAML's.
        out: parent folder of the run folder.
        name: run folder name; default "{algo}_{preset name}_{conditions or task}_s{seed}".
        overrides: hyperparameters that replace the YAML's (e.g. {"learning_rate": 1e-3}).
        env_overrides: environment arguments over the preset's and the YAML's env_kwargs.
        condition_overrides: environment arguments per training condition, by condition name,
            over that condition's own, the env_overrides and the YAML's ``train_py:
            condition_env_kwargs`` (e.g. ``{"sensor_regulation": {"reward_force_error": 0.0}}``:
            a reward term on the other conditions only).
        eval_freq: env steps between validations (all envs together); None: every ``eval_seconds``.
        eval_seconds: seconds of training between validations (validations excluded), with ``eval_freq`` None.
        validation: "development" (every development scenario of the rated benchmark,
            :func:`rcforce_gym.training.selection.development_validation`) or "conditions" (each training
            condition on validation seeds); None: "development" with the rated conditions, else "conditions".
        validation_episodes: validation episodes: in all (development, default 100) or per condition
            (conditions, default 4); None: the default.
        final_eval_episodes: episodes of the final comparison with the baselines.
        progress_bar: show SB3's progress bar.
        command: the command line, recorded in agent.json.
        force: replace a finished run of the same name (never done without it).
    """

    algo: str = "ppo"
    env_id: str = "ContactForceGains-v0"
    conditions: str | None = None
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
    eval_freq: int | None = None
    eval_seconds: float = 60.0
    validation: str | None = None
    validation_episodes: int | None = None
    final_eval_episodes: int = 10
    progress_bar: bool = True
    command: str | None = None
    force: bool = False


@dataclass(frozen=True)
class Condition:
    """One training condition of a run.

    Attributes:
        name: its name (:data:`CONDITIONS`, or the task's with ``conditions="task"``).
        share: its share of the envs.
        env_kwargs: its own env arguments, the YAML's and the command line's per-condition ones over
            them (config.yml's; its validation scenario's, which the agent's interface joins there).
        make_kwargs: every argument its training envs are made with: the run's env arguments and its
            own, the frame skip scaled to its control rate (:func:`part_kwargs`).
    """

    name: str
    share: float
    env_kwargs: dict[str, Any]
    make_kwargs: dict[str, Any]


@dataclass(frozen=True)
class RunSpec:
    """A complete, validated training run (:func:`resolve`): what :func:`rcforce_gym.training.run.train`
    executes, nothing of it derived again there.

    Attributes:
        name: the run folder's name.
        algo: "ppo", "sac" or "td3".
        preset: the preset trained in.
        seed: the one seed of the envs, the networks and the validation.
        timesteps: env steps at most.
        time_budget_s: seconds of training at most, or None.
        n_envs: parallel environments, shared out by the conditions.
        env_kwargs: the run's env arguments: the preset's, the YAML's ``env_kwargs``, the command line's.
        conditions: the training conditions.
        hyperparams: the resolved hyperparameters (config.yml's: the YAML's, the overrides, without the
            budget, the env count, the conditions and their env arguments).
        eval_freq: env steps between validations, or None: every ``eval_seconds``.
        eval_seconds: seconds of training between validations (with ``eval_freq`` None).
        validation: "development" or "conditions" (:data:`rcforce_gym.training.selection.VALIDATIONS`).
        validation_episodes: validation episodes, in all (development) or per condition (conditions).
        final_eval_episodes: episodes of the final comparison with the baselines (0: none).
        interface: the env arguments the agent acts in (the interface group of ``env_kwargs``; agent.json's).
        policy: SB3's policy class name, or the class (a privileged critic's,
            :class:`rcforce_gym.training.privileged.PrivilegedActorCriticPolicy`).
        algo_kwargs: the algorithm's own arguments among the hyperparameters.
        action_noise_std: the std of the Gaussian action noise (``noise_type: normal``), or None.
        normalize: train behind ``VecNormalize``.
        gamma: the discount (the algorithm's, and ``VecNormalize``'s for its return statistics).
        frame_stack: observations the actor sees at once (1: none).
        base: None, or (name, scale) of the analytic law the agent corrects.
        initial_action: PPO's initial deterministic action (in [−1, 1]ⁿ), or None.
        validation_scenarios: the scenarios each checkpoint is scored on, on development seeds.
        cores: the training env's batched cores: (their env arguments, one dict of reset options per env),
            the ``n_envs`` envs shared out by the conditions' shares (:func:`training_cores`).
        out: the parent folder of the run folder.
        run: the run folder.
        force: replace a finished run of the same name.
        progress_bar: show SB3's progress bar.
        command: the command line, recorded in agent.json.
        privileged_critic: the critic is told the episode's draws (the training env appends them,
            :class:`rcforce_gym.training.privileged.PrivilegedVecEnv`); the actor is not.
    """

    name: str
    algo: str
    preset: Preset
    seed: int
    timesteps: int
    time_budget_s: float | None
    n_envs: int
    env_kwargs: dict[str, Any]
    conditions: tuple[Condition, ...]
    hyperparams: dict[str, Any]
    eval_freq: int | None
    eval_seconds: float
    validation: str
    validation_episodes: int
    final_eval_episodes: int
    interface: dict[str, Any]
    policy: str | type
    algo_kwargs: dict[str, Any]
    action_noise_std: float | None
    normalize: bool
    gamma: float
    frame_stack: int
    base: tuple[str, float] | None
    initial_action: tuple[float, ...] | None
    validation_scenarios: tuple[Scenario, ...]
    cores: tuple[tuple[dict[str, Any], tuple[dict[str, Any], ...]], ...]
    out: Path
    run: Path
    force: bool
    progress_bar: bool
    command: str | None
    privileged_critic: bool = False

    @property
    def env_id(self) -> str:
        """The registered id trained in."""
        return self.preset.id

    def record(self) -> dict[str, Any]:
        """What ``config.yml`` records of the run (a copy)."""
        return copy.deepcopy(
            {
                "name": self.name,
                "algo": self.algo,
                "seed": self.seed,
                "timesteps": self.timesteps,
                "time_budget_s": self.time_budget_s,
                "n_envs": self.n_envs,
                "env_id": self.env_id,
                "env_kwargs": self.env_kwargs,
                "conditions": [{"name": c.name, "share": c.share, "env_kwargs": c.env_kwargs} for c in self.conditions],
                "hyperparams": self.hyperparams,
                "eval_freq": self.eval_freq,
                "eval_seconds": None if self.eval_freq is not None else self.eval_seconds,
                "validation": self.validation,
                "validation_episodes": self.validation_episodes,
                "final_eval_episodes": self.final_eval_episodes,
            }
        )


def part_kwargs(interface: dict[str, Any], condition: dict[str, Any]) -> dict[str, Any]:
    """A condition's env arguments with the agent's interface; the frame skip keeps the agent's
    decision period at the condition's control rate (unless the condition sets its own)."""
    kwargs = {**interface, **condition}
    if "frame_skip" in interface and "frame_skip" not in condition:
        rate = ARGUMENTS["control_frequency"].default
        kwargs["frame_skip"] = rescaled_frame_skip(interface["frame_skip"], interface.get("control_frequency", rate),
                                                   condition.get("control_frequency", rate))  # fmt: skip
    return kwargs


#: env arguments that every training condition sets itself: an --env-kwargs of one would be replaced
CONDITION_ARGUMENTS = ("task", "randomize", "torque_limit", "control_frequency")


def resolve(cfg: TrainConfig) -> RunSpec:
    """The run ``cfg`` asks for as a complete spec, every check a run needs done before its first write.

    Raises:
        ValueError: naming the argument (or the YAML's key) that is not valid and what is.
        FileNotFoundError: no hyperparameter file for the algorithm and the preset.
    """
    _check_request(cfg)
    if cfg.algo not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {cfg.algo!r}")
    env = preset(cfg.env_id)
    hp = load_hyperparams(cfg.algo, env)
    hp.update(cfg.overrides)
    yaml_conditions = hp.pop("conditions", "all")
    scope = cfg.conditions if cfg.conditions is not None else yaml_conditions
    if scope not in (*CONDITIONS, "task"):
        raise ValueError(f"conditions must be one of {[*CONDITIONS, 'task']}, got {scope!r}")
    frame_stack = check_frame_stack(hp.get("frame_stack", 1))
    env_kwargs = {**env.kwargs, **(hp.pop("env_kwargs", {}) or {}), **cfg.env_overrides}
    per_condition = _per_condition_kwargs(cfg, hp.pop("condition_env_kwargs", {}) or {})
    # the budget and the env count live at the top of the spec only (no stale copies in the hyperparameters)
    yaml_steps, yaml_envs = hp.pop("n_timesteps", 10_000_000), hp.pop("n_envs", 1)
    timesteps = int(cfg.timesteps if cfg.timesteps is not None else yaml_steps)
    n_envs = int(cfg.n_envs if cfg.n_envs is not None else yaml_envs)
    if cfg.seed + n_envs > DEVELOPMENT_SEED:  # env i starts at seed + i: every one below the development split
        raise ValueError(f"seed must be in [0, {DEVELOPMENT_SEED - n_envs}] with {n_envs} envs (training's seeds "
                         f"lie below the development split's, {DEVELOPMENT_SEED}), got {cfg.seed}")  # fmt: skip
    if timesteps <= 0 or n_envs <= 0:
        raise ValueError(f"timesteps and n_envs must be positive, got {timesteps} and {n_envs}")
    conditions = _conditions(cfg, scope, env_kwargs, per_condition)
    check_hyperparams(cfg.algo, hp)
    for c in conditions:  # each condition's arguments, as its envs are made
        try:
            make_config(**c.make_kwargs)
        except (TypeError, ValueError) as err:
            raise ValueError(f"env arguments of condition {c.name!r}: {err}") from None
    initial = initial_action(cfg.algo, hp, make_config(**env_kwargs).n_actions)  # the agent's own interface's
    starts = hp.get("learning_starts")
    if starts is not None and timesteps <= starts:
        raise ValueError(f"timesteps {timesteps} <= learning_starts {starts}: {cfg.algo} would take no gradient "
                         "step; lower it with --hyperparams learning_starts=N")  # fmt: skip
    name, run = _run_folder(cfg, env, scope)
    policy, algo_kwargs = _policy(cfg.algo, hp, conditions)
    validation, episodes, scenarios = _validation(cfg, scope, conditions)
    return RunSpec(
        name=name,
        algo=cfg.algo,
        preset=env,
        seed=int(cfg.seed),
        timesteps=timesteps,
        time_budget_s=cfg.time_budget,
        n_envs=n_envs,
        env_kwargs=env_kwargs,
        conditions=conditions,
        hyperparams=hp,
        eval_freq=cfg.eval_freq,
        eval_seconds=float(cfg.eval_seconds),
        validation=validation,
        validation_episodes=episodes,
        final_eval_episodes=cfg.final_eval_episodes,
        interface={k: v for k, v in env_kwargs.items() if k in INTERFACE_ARGUMENTS},  # how the agent acts
        policy=policy,
        algo_kwargs=algo_kwargs,
        action_noise_std=float(hp.get("noise_std", 0.1)) if hp.get("noise_type") else None,
        normalize=bool(hp.get("normalize", True)),
        gamma=float(hp.get("gamma", 0.99)),
        frame_stack=frame_stack,
        base=check_base((hp["base_policy"], hp.get("base_scale", 1.0))) if hp.get("base_policy") else None,
        initial_action=initial,
        validation_scenarios=scenarios,
        cores=training_cores(conditions, n_envs),
        out=Path(cfg.out),
        run=run,
        force=cfg.force,
        progress_bar=cfg.progress_bar,
        command=cfg.command,
        privileged_critic=bool(hp.get("privileged_critic", False)),
    )


def _policy(algo: str, hp: dict[str, Any], conditions: tuple[Condition, ...]) -> tuple[Any, dict[str, Any]]:
    """SB3's policy (its name, or the privileged critic's class) and the algorithm's own arguments."""
    policy, algo_kwargs = hp.get("policy", "MlpPolicy"), {k: v for k, v in hp.items() if k not in NON_ALGO_KEYS}
    if hp.get("privileged_critic"):
        from .privileged import privileged_policy  # torch and SB3: only for such a run

        policy, algo_kwargs = privileged_policy(algo, algo_kwargs, make_config(**conditions[0].make_kwargs))
    return policy, algo_kwargs


def _run_folder(cfg: TrainConfig, env: Preset, scope: str) -> tuple[str, Path]:
    """The run folder's name and path, checked: a usable --out, one plain folder name, not taken (unless forced)."""
    problem = writable(Path(cfg.out))
    if problem:
        raise ValueError(f"--out {cfg.out}: {problem}")
    label = scope if scope != "task" else cfg.task + ("_rand" if cfg.randomize else "")
    name = cfg.name or f"{cfg.algo}_{env.name}_{label}_s{cfg.seed}"
    if not name or Path(name).name != name or name in (".", "..") or name.startswith("."):
        raise ValueError(f"--name must be one plain folder name (no '/', not hidden), got {name!r}")
    run = Path(cfg.out) / name
    check_free(run, cfg.force)
    return name, run


def training_cores(conditions: tuple[Condition, ...], n_envs: int) -> tuple:
    """The batched cores of the training env: ``n_envs`` envs shared out by the conditions' shares (at least one
    each, the rest to the largest share), conditions that differ only in per-env arguments
    (:data:`rcforce_gym.arguments.PER_ENV_OPTIONS`: task, torque limit, randomization) on one core; each core as
    (its env arguments, one dict of reset options per env), in the conditions' order."""
    shares = np.array([c.share for c in conditions], dtype=float)
    counts = np.maximum(1, np.floor(shares / shares.sum() * n_envs)).astype(int)
    counts[np.argmax(shares)] += max(0, n_envs - counts.sum())
    cores: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]] = {}
    for count, c in zip(counts, conditions):
        kwargs, per_env = per_env_split(c.make_kwargs)
        key = json.dumps(kwargs, sort_keys=True, default=str)
        cores.setdefault(key, (kwargs, []))[1].extend([per_env] * int(count))
    return tuple((kwargs, tuple(options)) for kwargs, options in cores.values())


def check_run(cfg: TrainConfig) -> dict[str, Any]:
    """What ``config.yml`` would record of the run ``cfg`` asks for (:func:`resolve`'s spec as data), or
    the error :func:`resolve` raises."""
    return resolve(cfg).record()


def check_free(run: Path, force: bool) -> None:
    """ValueError if a run folder ``run`` exists and ``force`` does not replace it."""
    if run.exists() and not force:
        raise ValueError(f"{run} exists: a run is never overwritten; choose another --name or pass --force")


def _check_request(cfg: TrainConfig) -> None:
    """The seed, the time budget and the --env-kwargs, which no later check covers."""
    if isinstance(cfg.seed, bool) or not isinstance(cfg.seed, int) or not 0 <= cfg.seed < 2**32:
        raise ValueError(f"seed must be an integer in [0, 2**32), got {cfg.seed!r}")
    if cfg.time_budget is not None and not (isinstance(cfg.time_budget, (int, float)) and math.isfinite(cfg.time_budget)
                                            and cfg.time_budget > 0):  # fmt: skip
        raise ValueError(f"time budget must be a finite number of seconds > 0 (or none), got {cfg.time_budget!r}")
    if cfg.eval_freq is not None and (isinstance(cfg.eval_freq, bool) or not isinstance(cfg.eval_freq, int)
                                      or cfg.eval_freq < 1):  # fmt: skip
        raise ValueError(f"eval_freq must be an integer >= 1 env steps (or none), got {cfg.eval_freq!r}")
    if not (isinstance(cfg.eval_seconds, (int, float)) and math.isfinite(cfg.eval_seconds) and cfg.eval_seconds > 0):
        raise ValueError(f"eval_seconds must be a finite number of seconds > 0, got {cfg.eval_seconds!r}")
    for key in cfg.env_overrides:
        if key in CONDITION_ARGUMENTS:
            raise ValueError(f"--env-kwargs {key}: every training condition sets its own {key}; use "
                             f"--condition-env-kwargs CONDITION:{key}=... or --conditions task")  # fmt: skip
        if key == "action_mode":
            raise ValueError("--env-kwargs action_mode: the preset sets the action mode; choose another --env")


def _per_condition_kwargs(cfg: TrainConfig, from_yaml: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The env arguments by condition name: the YAML's ``condition_env_kwargs``, the command line's over them.

    The YAML's apply to those of its conditions a run has (none of the sensor ones with ``--conditions
    task``) but must name a training condition; the command line's are checked against the run's own."""
    per_condition = copy.deepcopy(from_yaml)
    known = {c for parts in CONDITIONS.values() for c, _, _ in parts}  # the task names among them
    if set(per_condition) - known:
        raise ValueError(
            f"the YAML's condition_env_kwargs name no training condition: {sorted(set(per_condition) - known)} "
            f"(valid: {sorted(known)})"
        )
    for c, kw in cfg.condition_overrides.items():
        per_condition.setdefault(c, {}).update(kw)
    return per_condition


def _conditions(cfg: TrainConfig, scope: str, env_kwargs: dict[str, Any],
                per_condition: dict[str, dict[str, Any]]) -> tuple[Condition, ...]:  # fmt: skip
    """The training conditions of ``scope`` with their per-condition arguments."""
    if scope == "task":
        randomize = DEFAULT_RANDOMIZATION if cfg.randomize else False
        parts = [(cfg.task, 1.0, {"task": cfg.task, "randomize": randomize})]
    else:
        parts = CONDITIONS[scope]
    unknown = sorted(set(cfg.condition_overrides) - {c for c, _, _ in parts})
    if unknown:
        raise ValueError(
            f"condition overrides name no training condition: {unknown} (valid: {[c for c, _, _ in parts]})"
        )
    out = []
    for name, share, kw in parts:
        own = {**kw, **per_condition.get(name, {})}
        out.append(Condition(name, share, own, part_kwargs(env_kwargs, own)))
    return tuple(out)


def _validation(cfg: TrainConfig, scope: str, conditions: tuple[Condition, ...]) -> tuple[str, int, tuple]:
    """The run's validation: its kind (the rated conditions' default, with or without tilts, "development"), its episodes (in all, or per
    condition) and its scenarios."""
    kind = (
        cfg.validation if cfg.validation is not None else ("development" if scope.startswith("rated") else "conditions")
    )
    if kind not in VALIDATIONS:
        raise ValueError(f"validation must be one of {VALIDATIONS}, got {kind!r}")
    if kind == "development":
        episodes = DEVELOPMENT_VALIDATION_EPISODES if cfg.validation_episodes is None else cfg.validation_episodes
        scenarios = development_validation(episodes)
        return kind, sum(len(s.seeds) for s in scenarios), scenarios
    episodes = 4 if cfg.validation_episodes is None else cfg.validation_episodes
    if isinstance(episodes, bool) or not isinstance(episodes, int) or not 1 <= episodes <= 1000:
        raise ValueError(f"validation_episodes per condition must be an integer in [1, 1000], got {episodes!r}")
    return kind, episodes, _validation_scenarios(conditions, episodes)


def _validation_scenarios(conditions: tuple[Condition, ...], episodes: int) -> tuple[Scenario, ...]:
    """The conditions as benchmark scenarios on validation seeds (condition k from VALIDATION_SEED + 1000 k)."""
    out = []
    for k, c in enumerate(conditions):
        seeds = tuple(range(VALIDATION_SEED + 1000 * k, VALIDATION_SEED + 1000 * k + episodes))
        out.append(Scenario(c.name, "validation", dict(c.env_kwargs), seeds, split="development"))
    return tuple(out)
