"""The core's reset options: which keys a ``reset(options=...)`` or an env's ``env_options`` may carry, each checked
as the constructor's argument, one value for every env or one per env, and an env's episode parameters from the
config's fixed values, its draw and the overrides (checked together: the wall in front of the start, the rated
arm's plant parameters only with an actuator)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .actuator import ACTUATORS
from .arguments import canonical_key
from .config import EnvConfig, check_friction_step
from .episode import (
    EPISODE_PARAMETERS,
    PAIRED_PARAMETERS,
    PLANT_PARAMETERS,
    Randomization,
    check_combination,
    episode_draw,
    parse_randomize,
)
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


def check_env_options(env_options, num_envs: int) -> list[dict[str, Any]]:
    """Per-env options (one dict per env, applied at every reset of that env), checked now: a list of ``num_envs``
    dicts (``env_options`` None: empty ones)."""
    if env_options is None:
        return [{} for _ in range(num_envs)]
    env_options = [dict(o or {}) for o in env_options]
    if len(env_options) != num_envs:
        raise ValueError(f"env_options must hold one dict per env ({num_envs}), got {len(env_options)}")
    for i, opts in enumerate(env_options):
        refuse_unknown(opts, f"env_options[{i}]")
        for key, value in opts.items():
            check_option(f"env_options[{i}][{key!r}]", key, value)
    return env_options


def episode_values(config: EnvConfig, rng: np.random.Generator, env_options: dict[str, Any], options: dict[str, Any],
                   i: int, n: int) -> tuple[dict[str, Any], np.ndarray]:  # fmt: skip
    """Env i's (of n) parameters for a new episode and its start (m): fixed, drawn from ``rng`` (the config's
    ``randomize``, or the env's own ``randomize`` option), overridden (its ``env_options``, then this reset's
    ``options``)."""
    c = config
    merged = {**env_options, **{k: for_env(k, v, i, n) for k, v in options.items()}}
    randomize = merged.pop("randomize", None)
    ranges = c.ranges if randomize is None else ranges_of(check_option("options['randomize']", "randomize", randomize))
    values, start = episode_draw(rng, ranges, c.fixed)
    for key, v in merged.items():
        checked = check_option(f"options[{key!r}]", key, v)
        if key == "start_position":
            start = np.asarray(checked, dtype=float)
        else:
            values[key] = checked
    where = "reset options" if merged else ""
    check_combination(values, c.force_limit, c.contact_threshold, where=where)
    if c.actuator is not None and {"friction_scale", "viscous_friction", "link_mass_scale"} & set(merged):
        check_friction_step(c.actuator, c.control_frequency, c.tool_mass, values["friction_scale"],
                            values["viscous_friction"], values["link_mass_scale"], where=where)  # fmt: skip
    if c.actuator is None:
        off = [k for k, nominal in PLANT_PARAMETERS.items() if values[k] != nominal]
        if off:
            raise ValueError(f"{where or 'reset'}: {off} model the rated arm's plant and need actuator= one of "
                             f"{list(ACTUATORS)}")  # fmt: skip
    normal = wall_axes(values["wall_normal_angle"])[0]
    if normal @ (start - (values["wall_position"], WALL_PIVOT_HEIGHT)) >= 0.0:
        raise ValueError(f"{where or 'reset'}: the start {tuple(np.round(start, 4))} m must lie in front of the wall")
    return values, start
