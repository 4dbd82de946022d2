"""The environment's configuration: every constructor argument, validated once.

:func:`make_config` turns the keyword arguments of ``ContactForce-v0`` into an :class:`EnvConfig`:
each argument through its definition (:data:`rcforce_gym.arguments.ARGUMENTS`), then the checks
that need several of them, naming the combination and the fix.  The single env, the vector env
and the SB3 adapter all build their core from one.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from . import actions, control
from .actuator import ACTUATORS, MAX_FRICTION_STEP_GAIN, friction_step_gain
from .arguments import ARGUMENTS, canonical_key, check_names, names_in, resolve
from .episode import (
    EPISODE_PARAMETERS,
    PLANT_PARAMETERS,
    check_combination,
    check_start,
    check_start_in_front,
    parse_randomize,
    worst_case,
)
from .reward import RewardWeights
from .tasks import START_POSITION, TASKS, Task

#: Longest physics step (s): the physics runs in substeps when the control period is longer.
MAX_PHYSICS_TIMESTEP = 0.001
#: The argument groups a configuration holds (rendering belongs to a face)
CONFIG_GROUPS = ("interface", "scenario", "loop", "reward")
#: The arguments a configuration holds, in the table's order
CONFIG_ARGUMENTS = names_in(*CONFIG_GROUPS)


@dataclass(frozen=True)
class EnvConfig:
    """Validated arguments of one ``ContactForce-v0`` (see :mod:`rcforce_gym.arguments`).

    ``arguments`` holds every argument's value (defaults filled in), and each of them is also an
    attribute of that name (``config.frame_skip``), set from it when the configuration is made: the
    definitions are the only list of them.  The fields below are derived, and where one has an
    argument's name it replaces that attribute with what the core reads: ``task`` is the
    :class:`~rcforce_gym.tasks.Task` (``arguments["task"]`` its name) and ``physics_timestep`` the
    resolved step.  ``fixed`` holds the per-episode physical parameters used when they are not
    randomized (``stiffness_estimate`` resolved); ``ranges`` the randomized ones (see
    :func:`rcforce_gym.episode.parse_randomize`).
    """

    arguments: dict[str, Any]
    task: Task
    physics_timestep: float
    fixed: dict[str, Any]
    ranges: dict[str, Any]
    reward_weights: RewardWeights
    position_gains: control.PositionGains = field(default_factory=control.PositionGains)

    def __post_init__(self):
        # plain attributes, not a __getattr__: the core reads some of them on every step
        for name in _PLAIN_ARGUMENTS:
            object.__setattr__(self, name, self.arguments[name])

    @property
    def control_period(self) -> float:
        """T, s: the policy, the force law, the sensor and the servo run once per control step."""
        return 1.0 / self.control_frequency

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_period / self.physics_timestep)

    @property
    def episode_steps(self) -> int:
        """Control steps of one episode."""
        return round(self.task.duration * self.control_frequency)

    @property
    def n_actions(self) -> int:
        return actions.ACTION_DIMS[self.action_mode]

    @property
    def mode_option(self) -> str:
        """The value of the argument that picks this mode's mapping (``actions.MODE_OPTION``)."""
        return self.arguments[actions.MODE_OPTION[self.action_mode]]

    @property
    def torque_action_max(self) -> float:
        """τ_max, N m: the raw joint torque of a torque action of 1 (``torque_base="none"``): ``torque_limit``, or
        100 N m without one (v0's); with ``rated_authority`` on a rated actuator, its torque rating (the smaller
        joint's), or ``torque_limit`` where that is lower, so that no part of the range always clips."""
        if self.rated_authority and self.actuator is not None:
            rating = min(ACTUATORS[self.actuator].torque_limit)
            return rating if self.torque_limit is None else min(rating, self.torque_limit)
        return self.torque_limit if self.torque_limit is not None else actions.TORQUE_ACTION_MAX

    @property
    def law_base_gains(self) -> tuple[float, float, float] | None:
        """The gains of a hybrid or impedance torque base (``base_law_gains``, or the tuned ones:
        :data:`rcforce_gym.actions.BASE_LAW_GAINS`), or None for another interface."""
        if self.action_mode != "torque" or self.torque_base not in actions.BASE_LAW_GAINS:
            return None
        given = self.base_law_gains
        return tuple(float(g) for g in (given if given is not None else actions.BASE_LAW_GAINS[self.torque_base]))

    @property
    def end_after_contact_steps(self) -> int:
        """Control steps from the touch to the end of a training episode (``end_after_contact``), −1: none."""
        if self.end_after_contact is None:
            return -1
        return max(1, round(self.end_after_contact * self.control_frequency))

    @property
    def gain_ranges(self) -> tuple:
        """The raw gains' ranges of the gains mode's "paper" and "rated" parametrizations: ``RATED_GAIN_RANGES`` for
        "rated" on a rated actuator, else ``GAIN_RANGES`` (``rcforce_gym.actions``)."""
        rated = self.gains_parametrization == "rated" and self.actuator is not None
        return actions.RATED_GAIN_RANGES if rated else actions.GAIN_RANGES

    @property
    def uses_margin(self) -> bool:
        """Whether a poles law of this configuration is bounded by ``gains_stiffness_margin``."""
        poles = self.mode_option == "poles"
        return self.gains_stiffness_margin is not None and poles

    def action_summary(self) -> str:
        """One line on what an action a ∈ [−1, 1]ⁿ sets (its :data:`rcforce_gym.actions.ACTION_MAPPINGS`
        entry with this configuration's values) and how often it is taken."""
        m = actions.mapping(self.action_mode, self.mode_option)
        text = self._fill(m.meaning)
        if self.uses_margin:
            text += "; " + self._fill(actions.MARGIN_MEANING)
        raw = self.action_mode == "torque" and self.torque_base == "none"
        if self.rated_authority and self.actuator is not None and not raw:
            text += "; " + actions.AUTHORITY_MEANING.split(": g is")[0]
        period = 1000.0 * self.frame_skip * self.control_period
        return f"{self.action_mode} mode, {m.role}: {text}; one action per {period:g} ms"

    def _fill(self, template: str) -> str:
        """``template`` with each ``{name}`` replaced by this configuration's value and unit."""

        def value(match: re.Match) -> str:
            name = match[1]
            if name == "torque_max":
                return f"{self.torque_action_max:g} N·m"
            if name == "base_law_gains":
                return str([float(f"{g:.4g}") for g in self.law_base_gains])
            v = self.arguments[name]
            if isinstance(v, tuple):
                return str(list(v))
            unit = ARGUMENTS[name].unit.replace("N m", "N·m")
            return f"{v:g} {unit}".rstrip()

        return re.sub(r"\{(\w+)\}", value, template)


#: the arguments an EnvConfig holds as they were given (the other names are derived fields)
_PLAIN_ARGUMENTS = tuple(name for name in CONFIG_ARGUMENTS if name not in {f.name for f in fields(EnvConfig)})


def physics_step_for(period: float, requested: float | None) -> float:
    """The physics step (s): the requested one, which must divide the control period, or the
    largest step of at most 1 ms that does."""
    if requested is None:
        return period / math.ceil(period / MAX_PHYSICS_TIMESTEP - 1e-9)
    ratio = period / requested
    if requested > period + 1e-15 or abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(
            f"physics_timestep ({requested:g} s) must divide the control period 1/control_frequency "
            f"({period:g} s) into a whole number of substeps"
        )
    return period / round(ratio)


def rescaled_frame_skip(frame_skip: int, trained_frequency: float, control_frequency: float) -> int:
    """The frame skip that keeps an agent's decision period (``frame_skip`` control periods at
    ``trained_frequency``, Hz) at another ``control_frequency`` (Hz): the nearest whole number of
    control periods, at least 1."""
    return max(1, round(frame_skip * float(control_frequency) / float(trained_frequency)))


@functools.lru_cache(maxsize=256)
def _smallest_inertia(link_mass_scale: float, tool_mass: float) -> float:
    """The smallest eigenvalue (kg m²) of the arm's joint-space inertia over the elbow's range, links scaled by
    ``link_mass_scale`` and a tool of ``tool_mass`` kg at the tip (the closed-form model): a reset's check reads it."""
    from .arm_model import arm_dynamics, lumped_links

    q = np.column_stack([np.zeros(73), np.linspace(-np.pi, np.pi, 73)])
    mass, _ = arm_dynamics(q, np.zeros_like(q), lumped_links(link_mass_scale, tool_mass))
    return float(np.min(np.linalg.eigvalsh(mass)))


def check_friction_step(actuator: str, control_frequency: float, tool_mass: float, friction_scale: float,
                        viscous_friction: float, link_mass_scale: float, where: str = "") -> None:  # fmt: skip
    """ValueError, naming the arguments, where the rated actuator's friction held over a control period could
    reverse a joint (:func:`rcforce_gym.actuator.friction_step_gain` above its bound) on the lightest arm
    ``link_mass_scale`` gives (the closed-form model over the elbow's range)."""
    smallest = _smallest_inertia(float(link_mass_scale), float(tool_mass))
    gain = friction_step_gain(ACTUATORS[actuator], 1.0 / control_frequency, friction_scale, viscous_friction, smallest)
    if gain > MAX_FRICTION_STEP_GAIN:
        pre = f"{where}: " if where else ""
        raise ValueError(
            f"{pre}the rated actuator's friction (friction_scale {friction_scale:g}, viscous_friction "
            f"{viscous_friction:g} N m s/rad), held over a control period of {1000.0 / control_frequency:g} ms, would "
            f"take {gain:.2f} of a joint's speed per period on links of link_mass_scale {link_mass_scale:g} (at most "
            f"{MAX_FRICTION_STEP_GAIN:g}: it would reverse the joint): raise control_frequency, lower friction_scale "
            "or viscous_friction, or raise link_mass_scale"
        )


def check_draws(a: dict[str, Any], fixed: dict[str, Any], ranges: dict[str, Any], where: str = "",
                start=None) -> None:  # fmt: skip
    """The checks that only hold for several per-episode parameters together, on the worst case of ``ranges`` about
    ``fixed`` (:func:`rcforce_gym.episode.parse_randomize`'s; ``a``: the configuration's arguments), so that every
    reset they draw passes: the constructor's, a reset's own options and a vector env's ``env_options`` (``where``
    names them) run the same.  ``start``: a start position (m) that replaces the drawn one, or None."""
    force_limit, contact_threshold = a["force_limit"], a["contact_threshold"]
    check_combination(worst_case(fixed, ranges), force_limit, contact_threshold, where=where)
    if "force_target" in ranges:
        low = dict(fixed, force_target=ranges["force_target"][0])
        check_combination(low, force_limit, contact_threshold, where=f"{where} (lowest force_target)".lstrip())
    if a["actuator"] is None:  # the plant's draws and a tool need the rated arm, whose servo keeps the nominal
        off = [k for k, nominal in PLANT_PARAMETERS.items() if fixed[k] != nominal or k in ranges]
        off = (["tool_mass"] if a["tool_mass"] > 0.0 else []) + off
        if off:
            raise ValueError(
                f"{where + ': ' if where else ''}{off} model the rated arm's plant: they need a rated actuator "
                f"(actuator= one of {list(ACTUATORS)}); the ideal actuator's servo reads the plant itself"
            )
    else:  # the worst corner of the friction and the links, fixed or drawn
        top = {k: ranges[k][1] if k in ranges else fixed[k] for k in ("friction_scale", "viscous_friction")}
        lightest = ranges["link_mass_scale"][0] if "link_mass_scale" in ranges else fixed["link_mass_scale"]
        check_friction_step(a["actuator"], a["control_frequency"], a["tool_mass"], top["friction_scale"],
                            top["viscous_friction"], lightest, where=where)  # fmt: skip
    wall_low = ranges["wall_position"][0] if "wall_position" in ranges else fixed["wall_position"]
    angle = fixed["wall_normal_angle"]
    angles = ranges.get("wall_normal_angle", (angle, angle))
    if start is None:  # the drawn start: the square about the tip's start position
        check_start(wall_low, ranges.get("start_offset", 0.0), where=where)
        check_start_in_front(START_POSITION, ranges.get("start_offset", 0.0), wall_low, angles, where=where)
    else:
        check_start_in_front(start, 0.0, wall_low, angles, where=where)


def make_config(**kwargs: Any) -> EnvConfig:
    """Validate ContactForce-v0's arguments (:data:`rcforce_gym.arguments.ARGUMENTS`, without rendering).

    Raises:
        TypeError: an unknown argument (with the closest valid name).
        ValueError: an invalid value or combination, naming the argument, its valid values and the fix.
    """
    check_names(kwargs, "ContactForce-v0's configuration", CONFIG_GROUPS)
    a = resolve(kwargs, CONFIG_GROUPS)
    for name in ("residual_base", "torque_base"):
        if a[name] == "poles" and a["gains_parametrization"] != "poles":
            raise ValueError(
                f"{name}='poles' takes its law from the poles box: it needs gains_parametrization='poles', "
                f"got {a['gains_parametrization']!r}"
            )
    if a["base_law_gains"] is not None and not (
        a["action_mode"] == "torque" and a["torque_base"] in actions.BASE_LAW_GAINS
    ):
        raise ValueError(
            f"base_law_gains sets the gains of torque_base 'hybrid' or 'impedance' (action_mode='torque'), got "
            f"action_mode={a['action_mode']!r}, torque_base={a['torque_base']!r}"
        )
    if a["base_law_gains"] is not None and a["torque_base"] == "impedance" and min(a["base_law_gains"]) <= 0.0:
        raise ValueError(f"base_law_gains of the impedance law (Md kg, Bd N s/m, Kd N/m) must be > 0, got "
                         f"{list(a['base_law_gains'])}")  # fmt: skip
    if a["rated_authority"] and a["action_mode"] == "torque" and a["torque_base"] in actions.BASE_LAW_GAINS:
        raise ValueError(f"rated_authority scales the force law's v with the correction: torque_base="
                         f"{a['torque_base']!r} runs its baseline's law as it is (a zero action is that baseline); "
                         "bound the correction with torque_scale instead")  # fmt: skip
    if a["gains_stiffness_margin"] is not None and a["gains_parametrization"] != "poles":
        raise ValueError(
            "gains_stiffness_margin bounds the poles box: it needs gains_parametrization='poles', "
            f"got {a['gains_parametrization']!r}"
        )
    fixed = {key: a[key] for key in EPISODE_PARAMETERS}
    if fixed["stiffness_estimate"] is None:
        fixed["stiffness_estimate"] = fixed["wall_stiffness"]
    check_combination(fixed, a["force_limit"], a["contact_threshold"])
    ranges = parse_randomize(a["randomize"])
    check_draws(a, fixed, ranges, where="randomize" if ranges else "")
    period = 1.0 / a["control_frequency"]
    weights = RewardWeights(
        force_error=a["reward_force_error"],
        force_error_cap=(a["reward_force_error_cap"] / RewardWeights.force_scale) ** 2,
        force_error_before_contact=a["reward_force_error_before_contact"],
        headline=a["reward_mode"] == "headline",
        headline_cap=a["reward_headline_cap"],
        headline_approach=a["reward_headline_approach"],
    )
    return EnvConfig(
        arguments=a,
        task=TASKS[a["task"]],
        physics_timestep=physics_step_for(period, a["physics_timestep"]),
        fixed=fixed,
        ranges=ranges,
        reward_weights=weights,
    )


_CONFIGS: dict[Any, EnvConfig] = {}


def config_of(env_kwargs: dict[str, Any]) -> EnvConfig:
    """:func:`make_config` of ``env_kwargs``, made once per distinct arguments (by their
    :func:`~rcforce_gym.arguments.canonical_key`; made from the arguments as they are): what the evaluation
    reads of an env it does not build (the episode draw an oracle is told, an option's default)."""
    key = canonical_key(env_kwargs)
    if key not in _CONFIGS:
        _CONFIGS[key] = make_config(**env_kwargs)
    return _CONFIGS[key]
