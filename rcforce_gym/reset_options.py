"""The core's reset options: which keys a ``reset(options=...)`` or an env's ``env_options`` may carry, each checked
as the constructor's argument, one value for every env or one per env, and an env's episode parameters from the
config's fixed values, its draw and the overrides, checked together on the worst case of what they can draw before
anything is drawn (:class:`EpisodePlan`): the wall in front of every start, the rated arm's plant parameters only
with an actuator, friction that cannot reverse a joint)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .arguments import canonical_key
from .config import EnvConfig, check_draws
from .episode import (
    EPISODE_PARAMETERS,
    PAIRED_PARAMETERS,
    Randomization,
    check_combination,
    episode_draw,
    parse_randomize,
)
from .kinematics import inverse_kinematics
from .physics import WALL_PIVOT_HEIGHT
from .tasks import wall_axes
from .validators import Spec

#: A start position given in ``reset(options=...)``: within the arm's reach, in front of the wall.
START_SPEC = Spec("m", -2.0, 2.0, size=2)

#: Per-episode parameters, as (N,) or (N, 2) arrays (see rcforce_gym.episode).
EPISODE_KEYS = tuple(EPISODE_PARAMETERS)
#: reset options beside the per-episode parameters: where the tip starts, and what is drawn
RESET_ONLY_OPTIONS = {"start_position": START_SPEC, "randomize": Randomization()}
RESET_OPTIONS = (*EPISODE_KEYS, *RESET_ONLY_OPTIONS)


def refuse_unknown(options: dict[str, Any], where: str) -> None:
    """ValueError naming the keys of ``options`` that are not reset options."""
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"{where} has unknown keys {unknown}; valid keys: {list(RESET_OPTIONS)}")


def check_option(where: str, key: str, value: Any) -> Any:
    """A reset option's value, checked like the constructor's argument (``where`` names it)."""
    return (RESET_ONLY_OPTIONS.get(key) or EPISODE_PARAMETERS[key]).check(where, value)


def ranges_of(randomize: Any) -> dict[str, Any]:
    """The parsed ranges of a ``randomize`` option (cached by value: a batch's envs share a few)."""
    key = canonical_key(randomize)
    if key not in _RANGES:
        _RANGES[key] = parse_randomize(randomize)
    return _RANGES[key]


_RANGES: dict[str, dict[str, Any]] = {}


def for_env(key: str, value: Any, i: int, n: int) -> Any:
    """Env i's value of a reset option: one value for all envs, or a sequence with one per env."""
    per_env_ndim = 2 if key in (*PAIRED_PARAMETERS, "start_position") else 1
    if value is None or isinstance(value, (str, bytes)) or np.ndim(value) < per_env_ndim:
        return value
    if len(value) != n:
        raise ValueError(f"options[{key!r}] must be one value or one per env ({n}), got {len(value)}")
    return value[i]


@dataclass(frozen=True)
class EpisodePlan:
    """What an env's resets draw and override, checked: ``ranges`` the draw's (parsed ``randomize``, the overridden
    keys still drawn, so that the generator advances as without them), ``overrides`` the checked per-episode values
    that replace the drawn ones, ``start`` a start position (m) that replaces the drawn one, or None; ``where``
    names their source in a message."""

    ranges: dict[str, Any]
    overrides: dict[str, Any]
    start: np.ndarray | None = None
    where: str = ""


def episode_plan(config: EnvConfig, env_options: dict[str, Any], options: dict[str, Any], i: int, n: int,
                 where: str) -> EpisodePlan:  # fmt: skip
    """Env i's (of n) plan for its next reset from its ``env_options`` and the reset's ``options``: every value
    checked as the constructor's argument, and every check of several parameters together
    (:func:`rcforce_gym.config.check_draws`) run on the worst case of what it can draw, before anything is drawn:
    a plan that passes never makes a reset that raises.  Without options: the configuration's (checked at make)."""
    merged = {**env_options, **{k: for_env(k, v, i, n) for k, v in options.items()}}
    if not merged:
        return EpisodePlan(config.ranges, {})
    randomize = merged.pop("randomize", None)
    ranges = config.ranges if randomize is None else ranges_of(randomize)  # parsed (and checked) once per value
    overrides = {key: check_option(f"{where}[{key!r}]", key, v) for key, v in merged.items()}
    start = overrides.pop("start_position", None)
    if start is not None:
        start = np.asarray(start, dtype=float)
        try:
            inverse_kinematics(start)
        except ValueError as error:
            raise ValueError(f"{where}['start_position']: {error}") from None
    # what the episode can take: the overrides fixed, the rest of the ranges drawn
    drawn = {k: v for k, v in ranges.items() if k not in overrides and not (k == "start_offset" and start is not None)}
    check_draws(config.arguments, {**config.fixed, **overrides}, drawn, where=where, start=start)
    return EpisodePlan(ranges, overrides, start, where)


def env_plans(config: EnvConfig, env_options, num_envs: int) -> tuple[list[dict[str, Any]], list[EpisodePlan]]:
    """Per-env options (one dict per env, applied at every reset of that env), checked now as a reset's (every
    draw they allow included): a list of ``num_envs`` dicts (``env_options`` None: empty ones), and each env's
    plan for a reset without options."""
    if env_options is None:
        env_options = [{} for _ in range(num_envs)]
    env_options = [dict(o or {}) for o in env_options]
    if len(env_options) != num_envs:
        raise ValueError(f"env_options must hold one dict per env ({num_envs}), got {len(env_options)}")
    for i, opts in enumerate(env_options):
        refuse_unknown(opts, f"env_options[{i}]")
    plans = [episode_plan(config, opts, {}, i, num_envs, f"env_options[{i}]") for i, opts in enumerate(env_options)]
    return env_options, plans


def episode_values(config: EnvConfig, rng: np.random.Generator, plan: EpisodePlan) -> tuple[dict[str, Any], np.ndarray]:
    """An env's parameters for a new episode and its start (m): fixed, drawn from ``rng`` (the plan's ranges),
    overridden (the plan's values).  The plan was checked on the worst case of its draws; the checks of the drawn
    values here restate that (and name the plan's source)."""
    c = config
    values, start = episode_draw(rng, plan.ranges, c.fixed)
    values.update(plan.overrides)
    if plan.start is not None:
        start = plan.start
    check_combination(values, c.force_limit, c.contact_threshold, where=plan.where)
    normal = wall_axes(values["wall_normal_angle"])[0]
    if normal @ (start - (values["wall_position"], WALL_PIVOT_HEIGHT)) >= 0.0:
        raise ValueError(f"{plan.where or 'reset'}: the start ({float(start[0]):.4g}, {float(start[1]):.4g}) m must "
                         "lie in front of the wall")  # fmt: skip
    return values, start
