"""The environment's configuration: every constructor argument, validated once.

:func:`make_config` turns the keyword arguments of ``ContactForce-v0`` into an :class:`EnvConfig`
(or raises ``ValueError`` naming the argument, its valid range and, for a combination, the fix).
The single env, the vector env and the SB3 adapter all build their core from one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import actions, control
from .parameters import (
    EPISODE_PARAMETERS,
    MAX_FORCE_TARGET,
    Spec,
    check_combination,
    check_start,
    parse_randomize,
    worst_case,
)
from .physics import INTEGRATORS
from .reward import RewardWeights
from .tasks import TASKS, Task

ACTION_MODES = ("residual", "torque", "gains")
#: gains mode's integral term: "paper" kfi ∫ef with the latest kfi; "bumpless" ∫ kfi ef dt
GAINS_INTEGRALS = ("paper", "bumpless")
#: Longest physics step (s): the physics runs in substeps when the control period is longer.
MAX_PHYSICS_TIMESTEP = 0.001
CONTROL_FREQUENCY = Spec("Hz", 10.0, 10000.0)
FRAME_SKIP = Spec("control steps", 1, 100, integer=True)


@dataclass(frozen=True)
class EnvConfig:
    """Validated arguments of one ``ContactForce-v0`` (see :class:`rcforce_gym.env.ContactForceEnv`).

    ``fixed`` holds the per-episode physical parameters used when they are not randomized;
    ``ranges`` the randomized ones (see :func:`rcforce_gym.parameters.parse_randomize`).
    """

    action_mode: str
    residual_base: str
    residual_scale: float
    residual_contact_scale: float
    gains_parametrization: str
    torque_base: str
    torque_scale: float
    task: Task
    fixed: dict[str, Any]
    ranges: dict[str, Any]
    frame_skip: int
    control_frequency: float
    physics_timestep: float
    integrator: str
    torque_limit: float | None
    force_limit: float
    contact_threshold: float
    observe_loop: bool = False
    gains_integral: str = "paper"
    #: gains mode, poles: ωf's upper end stable on the episode's loop and walls up to m K̂e (None: 500 rad/s)
    gains_stiffness_margin: float | None = None
    #: residual_base or torque_base "poles": the gains action (poles parametrization) of the base law
    poles_base_action: tuple[float, float, float] = actions.POLES_BASE_ACTION
    #: a step that first senses contact ends there, so the agent decides at the impact (frame_skip > 1)
    decide_at_contact: bool = False
    reward_weights: RewardWeights = field(default_factory=RewardWeights)
    position_gains: control.PositionGains = field(default_factory=control.PositionGains)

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
        return 3 if self.action_mode == "gains" else 2

    def action_summary(self) -> str:
        """One line on what an action a ∈ [−1, 1]ⁿ sets, with its scales and decision period: whether
        it tunes the force law, corrects a law or replaces it (the table of rcforce_gym.actions)."""
        s, sc, st = f"{self.residual_scale:g} N", f"{self.residual_contact_scale:g} N", f"{self.torque_scale:g} N·m"
        law = f"the fixed stable law of gains action {list(self.poles_base_action)}"
        m = self.gains_stiffness_margin
        margin = "" if m is None else f", ωf stable on walls up to {m:g} K̂e"
        mode, base = self.action_mode, self.residual_base if self.action_mode == "residual" else self.torque_base
        if mode == "gains":
            what = (
                "tunes the force law: RC's gains by pole placement (ωf, ζ, p)" + margin
                if self.gains_parametrization == "poles"
                else "tunes the force law: RC's gains kfp, kfv, kfi"
            )
        elif mode == "residual":
            what = {
                "position": f"replaces the force law from scratch: v = {s} · a on position control",
                "reaction_compensation": f"corrects RC's law: v = v_RC + a · ({s} free, {sc} loaded)",
                "poles": f"corrects {law}: v = v_law + a · ({s} free, {sc} loaded){margin}",
                "none": "replaces the force law from scratch: the paper's input v, |v| ≤ 3e4 N",
            }[base]
        else:
            limit = f"{self.torque_limit or 100.0:g} N·m"
            what = {
                "servo": f"replaces the force law from scratch: τ = τ_servo(v = 0) + {st} · a",
                "poles": f"corrects the servo torques of {law}: τ = τ_servo(v_law) + {st} · a{margin}",
                "none": f"raw joint torques: τ = {limit} · a",
            }[base]
        return f"{mode} mode, {what}; one action per {1000.0 * self.frame_skip * self.control_period:g} ms"


def _choice(name, value, options):
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {', '.join(repr(o) for o in options)}, got {value!r}")
    return value


def physics_step_for(period: float, requested: float | None) -> float:
    """The physics step (s): the requested one, which must divide the control period, or the
    largest step of at most 1 ms that does."""
    if requested is None:
        return period / math.ceil(period / MAX_PHYSICS_TIMESTEP - 1e-9)
    dt = Spec("s", 0.0, MAX_PHYSICS_TIMESTEP, low_open=True).check("physics_timestep", requested)
    ratio = period / dt
    if dt > period + 1e-15 or abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(
            f"physics_timestep ({dt:g} s) must divide the control period 1/control_frequency "
            f"({period:g} s) into a whole number of substeps"
        )
    return period / round(ratio)


def make_config(
    action_mode: str = "residual",
    residual_base: str = "position",
    residual_scale: float = 100.0,
    residual_contact_scale: float = 2000.0,
    gains_parametrization: str = "poles",
    torque_base: str = "servo",
    torque_scale: float = 50.0,
    task: str = "regulation",
    wall_position: float = 1.2,
    wall_stiffness: float = 150.0,
    wall_normal_angle: float = 0.0,
    stiffness_estimate: float | None = None,
    force_target: float = 20.0,
    frame_skip: int = 1,
    control_frequency: float = 1000.0,
    physics_timestep: float | None = None,
    integrator: str = "RK4",
    torque_limit: float | None = None,
    force_noise_std: float = 0.0,
    force_bias: tuple[float, float] = (0.0, 0.0),
    sensor_delay: int = 0,
    force_filter_hz: float | None = None,
    randomize: bool | dict = False,
    force_limit: float = 200.0,
    contact_threshold: float = 0.1,
    observe_loop: bool = False,
    reward_force_error: float = RewardWeights.force_error,
    reward_force_error_cap: float = 10.0,
    reward_force_error_before_contact: bool = False,
    gains_integral: str = "paper",
    gains_stiffness_margin: float | None = None,
    decide_at_contact: bool = False,
    poles_base_action: tuple[float, float, float] = actions.POLES_BASE_ACTION,
) -> EnvConfig:
    """Validate ContactForce-v0's arguments (documented in :class:`rcforce_gym.env.ContactForceEnv`)."""
    action_mode = _choice("action_mode", action_mode, ACTION_MODES)
    residual_base = _choice("residual_base", residual_base, actions.RESIDUAL_BASES)
    residual_scale = Spec("N", 0.0, 1.0e5, low_open=True).check("residual_scale", residual_scale)
    residual_contact_scale = Spec("N", 0.0, 1.0e5, low_open=True).check(
        "residual_contact_scale", residual_contact_scale
    )
    gains_parametrization = _choice("gains_parametrization", gains_parametrization, actions.GAINS_PARAMETRIZATIONS)
    torque_base = _choice("torque_base", torque_base, actions.TORQUE_BASES)
    reward_force_error = Spec("", 0.0, 100.0).check("reward_force_error", reward_force_error)
    reward_force_error_cap = Spec("N", 0.0, 1000.0, low_open=True).check(
        "reward_force_error_cap", reward_force_error_cap
    )
    gains_integral = _choice("gains_integral", gains_integral, GAINS_INTEGRALS)
    if gains_stiffness_margin is not None:
        gains_stiffness_margin = Spec("", 1.0, 100.0).check("gains_stiffness_margin", gains_stiffness_margin)
        if gains_parametrization != "poles":
            raise ValueError(
                "gains_stiffness_margin bounds the poles box: it needs gains_parametrization='poles', "
                f"got {gains_parametrization!r}"
            )
    if not isinstance(observe_loop, (bool, np.bool_)):
        raise ValueError(f"observe_loop must be True or False, got {observe_loop!r}")
    try:
        base_action = tuple(float(a) for a in poles_base_action)
    except (TypeError, ValueError):
        base_action = ()
    if len(base_action) != 3 or not all(-1.0 <= a <= 1.0 for a in base_action):
        raise ValueError(f"poles_base_action must be 3 numbers in [-1, 1] (a gains action), got {poles_base_action!r}")
    for name, base in (("residual_base", residual_base), ("torque_base", torque_base)):
        if base == "poles" and gains_parametrization != "poles":
            raise ValueError(
                f"{name}='poles' takes its law from the poles box: it needs gains_parametrization='poles', "
                f"got {gains_parametrization!r}"
            )
    if not isinstance(decide_at_contact, (bool, np.bool_)):
        raise ValueError(f"decide_at_contact must be True or False, got {decide_at_contact!r}")
    if not isinstance(reward_force_error_before_contact, (bool, np.bool_)):
        raise ValueError(
            f"reward_force_error_before_contact must be True or False, got {reward_force_error_before_contact!r}"
        )
    torque_scale = Spec("N m", 0.0, 1.0e5, low_open=True).check("torque_scale", torque_scale)
    task = EPISODE_PARAMETERS["task"].check("task", task)
    force_limit = Spec("N", 0.0, math.inf, low_open=True).check("force_limit", force_limit)
    spec = EPISODE_PARAMETERS
    fixed = {
        "task": task,
        "wall_position": spec["wall_position"].check("wall_position", wall_position),
        "wall_stiffness": spec["wall_stiffness"].check("wall_stiffness", wall_stiffness),
        "wall_normal_angle": spec["wall_normal_angle"].check("wall_normal_angle", wall_normal_angle),
        "force_target": spec["force_target"].check("force_target", force_target),
        "force_noise_std": spec["force_noise_std"].check("force_noise_std", force_noise_std),
        "force_bias": spec["force_bias"].check("force_bias", force_bias),
        "sensor_delay": spec["sensor_delay"].check("sensor_delay", sensor_delay),
        "force_filter_hz": spec["force_filter_hz"].check("force_filter_hz", force_filter_hz),
    }
    fixed["stiffness_estimate"] = (
        fixed["wall_stiffness"]
        if stiffness_estimate is None
        else spec["stiffness_estimate"].check("stiffness_estimate", stiffness_estimate)
    )
    contact_threshold = Spec("N", 0.0, MAX_FORCE_TARGET, low_open=True, high_open=True).check(
        "contact_threshold", contact_threshold
    )
    check_combination(fixed, force_limit, contact_threshold)
    ranges = parse_randomize(randomize)
    if ranges:
        check_combination(worst_case(fixed, ranges), force_limit, contact_threshold, where="randomize")
        if "force_target" in ranges:
            low = dict(fixed, force_target=ranges["force_target"][0])
            check_combination(low, force_limit, contact_threshold, where="randomize (lowest force_target)")
    wall_low = ranges["wall_position"][0] if "wall_position" in ranges else fixed["wall_position"]
    check_start(wall_low, ranges.get("start_offset", 0.0), where="randomize" if ranges else "")

    frame_skip = FRAME_SKIP.check("frame_skip", frame_skip)
    control_frequency = CONTROL_FREQUENCY.check("control_frequency", control_frequency)
    period = 1.0 / control_frequency
    dt = physics_step_for(period, physics_timestep)
    integrator = _choice("integrator", integrator, tuple(INTEGRATORS))
    torque_limit = EPISODE_PARAMETERS["torque_limit"].check("torque_limit", torque_limit)
    fixed["torque_limit"] = torque_limit
    return EnvConfig(
        action_mode=action_mode,
        residual_base=residual_base,
        residual_scale=residual_scale,
        residual_contact_scale=residual_contact_scale,
        gains_parametrization=gains_parametrization,
        torque_base=torque_base,
        torque_scale=torque_scale,
        task=TASKS[task],
        fixed=fixed,
        ranges=ranges,
        frame_skip=frame_skip,
        control_frequency=control_frequency,
        physics_timestep=dt,
        integrator=integrator,
        torque_limit=torque_limit,
        force_limit=force_limit,
        contact_threshold=contact_threshold,
        observe_loop=bool(observe_loop),
        gains_integral=gains_integral,
        gains_stiffness_margin=gains_stiffness_margin,
        decide_at_contact=bool(decide_at_contact),
        poles_base_action=base_action,
        reward_weights=RewardWeights(
            force_error=reward_force_error,
            force_error_cap=(reward_force_error_cap / RewardWeights.force_scale) ** 2,
            force_error_before_contact=bool(reward_force_error_before_contact),
        ),
    )
