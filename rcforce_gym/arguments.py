"""Every constructor argument of ContactForce-v0, defined once.

Each :class:`Argument` gives a name, a group, a default, a unit, the valid values (a validator of
:mod:`rcforce_gym.validators`) and one line of meaning.  Everything else reads this table:
:func:`rcforce_gym.config.make_config` validates with it, the three faces take their keyword
arguments and their signatures from it, the env's docstring and ``docs/reference.md`` print it
(:func:`arguments_table`), and training and evaluation split an agent's interface from a
scenario by its groups (:func:`names_in`).
"""

from __future__ import annotations

import difflib
import inspect
import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any

from . import actions
from .actuator import ACTUATORS
from .episode import EPISODE_PARAMETERS, MAX_FORCE_TARGET, Randomization
from .observation import MAX_HISTORY
from .physics import INTEGRATORS
from .reward import REWARD_MODES
from .validators import Choice, Flag, Mapping, Spec, Text

#: The groups, in the order the docs list them, with what each holds.
GROUPS = {
    "interface": "the action interface: what an action means, how often it is taken, what the agent observes",
    "scenario": "the scenario: task, wall, actuator and sensor (per-episode values can be randomized)",
    "loop": "the control loop: its rate, MuJoCo's step and integrator, contact detection",
    "reward": "the reward's optional terms",
    "render": "rendering (Reacher-v5's arguments)",
}
#: Groups that a scenario sets (the rest of an agent's arguments are its interface)
SCENARIO_GROUPS = ("scenario", "loop")
RENDER_MODES = ("human", "rgb_array", "depth_array")


@dataclass(frozen=True)
class Argument:
    """One constructor argument.

    Attributes:
        name: the keyword.
        group: a key of :data:`GROUPS`.
        default: the value when the argument is not given.
        valid: its validator (``check(name, value)`` returns the value or raises ValueError naming it).
        meaning: one line for the docs.
        valid_text: how the docs state the valid values where they depend on other arguments
            (checked together in :func:`rcforce_gym.config.make_config`); empty: the validator's.
    """

    name: str
    group: str
    default: Any
    valid: Any
    meaning: str
    valid_text: str = ""

    @property
    def unit(self) -> str:
        return self.valid.unit

    def check(self, value: Any) -> Any:
        return self.valid.check(self.name, value)

    def describe(self) -> str:
        return self.valid_text or self.valid.describe()


def _episode(name: str, optional: bool = False):
    """The per-episode parameter's validator (:data:`rcforce_gym.episode.EPISODE_PARAMETERS`)."""
    spec = EPISODE_PARAMETERS[name]
    return replace(spec, optional=True) if optional else spec


_GAINS_LAW = "the gains action (poles parametrization) of the fixed law that the 'poles' bases correct"
ARGUMENTS: dict[str, Argument] = {
    a.name: a
    for a in (
        # --- the action interface ------------------------------------------------------------
        Argument("action_mode", "interface", "residual", Choice(actions.ACTION_MODES),
                 "what an action commands: v of eq. 7, the force law's gains, or joint torques (Action Space)"),
        Argument("residual_base", "interface", "position", Choice(actions.RESIDUAL_BASES),
                 "residual mode: the law the action adds to, or 'none' for the paper's full-range v"),
        Argument("residual_scale", "interface", 100.0, Spec("N", 0.0, 1.0e5, low_open=True),
                 "residual mode: v (or, in free space, its correction) of an action of 1"),
        Argument("residual_contact_scale", "interface", 2000.0, Spec("N", 0.0, 1.0e5, low_open=True),
                 "residual mode, 'reaction_compensation' and 'poles' bases: the correction of an action of 1 "
                 "along a loaded direction (σ = 1)"),
        Argument("poles_base_action", "interface", actions.POLES_BASE_ACTION, Spec("", -1.0, 1.0, size=3),
                 f"residual_base or torque_base 'poles': {_GAINS_LAW}"),
        Argument("gains_parametrization", "interface", "poles", Choice(actions.GAINS_PARAMETRIZATIONS),
                 "gains mode: the action places the force loop's poles, or sets the gains themselves"),
        Argument("gains_integral", "interface", "paper", Choice(actions.GAINS_INTEGRALS),
                 "gains mode: kfi ∫ef with the latest kfi (the paper's law), or ∫ kfi ef dt, which a change "
                 "of kfi does not make jump (bumpless transfer)"),
        Argument("gains_stiffness_margin", "interface", None, Spec("", 1.0, 100.0, optional=True),
                 "poles laws: ωf's upper end, per ζ, is the fastest law stable on the episode's own sampled loop "
                 "on walls from K̂e to m K̂e; None: 500 rad/s, stable on K̂e at 1 kHz"),
        Argument("torque_base", "interface", "servo", Choice(actions.TORQUE_BASES),
                 "torque mode: a correction of the position servo's torques, of the servo driven by the "
                 "'poles' law, by the tuned hybrid or impedance law, or raw torques"),
        Argument("base_law_gains", "interface", None, Spec("", 0.0, 1.0e6, size=3, optional=True),
                 "torque_base 'hybrid' (kf 1, ki 1/s, kd N s/m) or 'impedance' (Md kg, Bd N s/m, Kd N/m): the base law's "
                 "gains; None: those tuned on the rated benchmark's development split (actions.BASE_LAW_GAINS)"),
        Argument("torque_scale", "interface", 50.0, Spec("N m", 0.0, 1.0e5, low_open=True),
                 "torque mode with the 'servo', 'poles', 'hybrid' or 'impedance' base: the correction of an action of 1"),
        Argument("rated_authority", "interface", False, Flag(),
                 "fit the action's authority to a rated drive: the force law's v and the torque correction shrink "
                 "as a joint nears its rated speed, raw torques span the drive's torque rating (Action Space)"),
        Argument("stiffness_estimate", "interface", None, _episode("stiffness_estimate", optional=True),
                 "K̂e of the environment's force laws (gains mode, RC and poles bases); None: wall_stiffness"),
        Argument("frame_skip", "interface", 1, Spec("control steps", 1, 100, integer=True),
                 "control steps per step(): one action per frame_skip control periods"),
        Argument("decide_at_contact", "interface", False, Flag(),
                 "with frame_skip > 1: the step that first senses contact ends there, so that the next action "
                 "is chosen at the impact (the episode's length is unchanged)"),
        Argument("observe_loop", "interface", False, Flag(),
                 "append the control period, the sensor delay and the filter's α to the observation"),
        Argument("observe_history", "interface", 0, Spec("control steps", 0, MAX_HISTORY, integer=True),
                 "append the sensed force, tip position and tip velocity of each of the last k control steps "
                 "to the observation (memory, kept in the core); 0: none"),
        Argument("observe_drive", "interface", False, Flag(),
                 "append what the controller knows of its own loop's state: the drives' torque commands, the last "
                 "action, the sensed force's rate, the time since contact and the wall's stiffness identified online "
                 "(Observation Space)"),
        Argument("tare_force", "interface", False, Flag(),
                 "the controller tares its force sensor: until contact it averages the readings that read no "
                 "load (the offset; a reading more than NOISE_BAND times the noise figure above it is left out) and subtracts "
                 "that mean "
                 "from every reading its law, its contact detection and the observation use"),
        # --- the scenario --------------------------------------------------------------------
        Argument("task", "scenario", "regulation", _episode("task"),
                 "regulation (a step to a point behind the wall, 20 N) or tracking (a sinusoid along the wall "
                 "and a sinusoidal force), docs/design.md §3"),
        Argument("wall_position", "scenario", 1.2, _episode("wall_position"), "x0 of the wall plane",
                 valid_text="(1.02, 1.75 − force_target / wall_stiffness) m"),
        Argument("wall_stiffness", "scenario", 150.0, _episode("wall_stiffness"), "ke of the wall's spring"),
        Argument("wall_normal_angle", "scenario", 0.0, _episode("wall_normal_angle"),
                 "the wall's normal turned from +x about +z, through the nominal contact point (1.2, 0.9544) m"),
        Argument("force_target", "scenario", 20.0, _episode("force_target"), "desired contact force",
                 valid_text="(0, min(force_limit, 1000)) N"),
        Argument("randomize", "scenario", False, Randomization(),
                 "per-reset draws: True draws wall position, stiffness, target, start and noise; a dict draws "
                 "the keys it names (rcforce_gym.episode.RANDOMIZABLE)"),
        Argument("torque_limit", "scenario", None, _episode("torque_limit"),
                 "symmetric joint torque saturation; None: ideal actuators"),
        Argument("force_noise_std", "scenario", 0.0, _episode("force_noise_std"),
                 "white Gaussian sensor noise, std per axis"),
        Argument("force_bias", "scenario", (0.0, 0.0), _episode("force_bias"), "constant sensor offset (x, y)"),
        Argument("sensor_delay", "scenario", 0, _episode("sensor_delay"), "pure delay of the force reading"),
        Argument("force_filter_hz", "scenario", None, _episode("force_filter_hz"),
                 "cutoff of the sensor's first-order low-pass; None: no filter"),
        Argument("force_drift", "scenario", (0.0, 0.0), _episode("force_drift"),
                 "the sensor offset's drift: the offset is force_bias + force_drift t (a thermal ramp)"),
        Argument("force_noise_rating", "scenario", None, Spec("N", 0.0, 10.0, optional=True),
                 "the sensor's datasheet noise figure (std per axis): the contact level and the tare's band are "
                 "NOISE_BAND times it above the threshold; None: the episode's force_noise_std (v0's rule)"),
        Argument("actuator", "scenario", None, Choice(tuple(ACTUATORS), optional=True),
                 "a rated joint drive (rcforce_gym.actuator: torque and torque-rate limits, friction, rated speed; "
                 "the servo then keeps the nominal arm); None: ideal actuators, the paper's"),
        Argument("tool_mass", "scenario", 0.0, Spec("kg", 0.0, 5.0),
                 "a tool beyond the force sensor, known to the servo and the sensor pipeline (which compensates "
                 "its weight and inertia from the measured motion); needs an actuator"),
        Argument("payload", "scenario", 0.0, _episode("payload"),
                 "an unknown mass at the wrist (before the sensor) that the servo's model lacks; needs an actuator"),
        Argument("link_mass_scale", "scenario", 1.0, _episode("link_mass_scale"),
                 "the links' true mass and inertia over the nominal the servo uses; needs an actuator"),
        Argument("friction_scale", "scenario", 1.0, _episode("friction_scale"),
                 "the joints' Coulomb friction over the actuator's rated figure; needs an actuator"),
        Argument("viscous_friction", "scenario", 0.0, _episode("viscous_friction"),
                 "viscous joint friction added to the actuator's; needs an actuator"),
        Argument("torque_constant_scale", "scenario", 1.0, _episode("torque_constant_scale"),
                 "the drives' true torque constant over the nominal the servo commands with; needs an actuator"),
        Argument("force_limit", "scenario", 200.0, Spec("N", 0.0, math.inf, low_open=True),
                 "a true normal force above it is unsafe and ends the episode"),
        # --- the control loop ----------------------------------------------------------------
        Argument("control_frequency", "loop", 1000.0, Spec("Hz", 10.0, 10000.0),
                 "rate of the policy, force law, sensor and servo"),
        Argument("physics_timestep", "loop", None, Spec("s", 0.0, 0.001, low_open=True, optional=True),
                 "MuJoCo's step; None: the largest ≤ 1 ms that divides the control period",
                 valid_text="(0, 0.001] s dividing the control period, or None"),
        Argument("integrator", "loop", "RK4", Choice(tuple(INTEGRATORS)), "MuJoCo's integrator"),
        Argument("contact_threshold", "loop", 0.1, Spec("N", 0.0, MAX_FORCE_TARGET, low_open=True, high_open=True),
                 "sensed normal force above which contact is sensed (plus 3 noise std)",
                 valid_text="(0, force_target) N"),
        # --- the reward ----------------------------------------------------------------------
        Argument("reward_force_error", "reward", 0.0, Spec("", 0.0, 100.0),
                 "weight w of the quadratic force error after contact, −w min(e_f², c²) / (2 N)²"),
        Argument("reward_force_error_cap", "reward", 10.0, Spec("N", 0.0, 1000.0, low_open=True),
                 "c: the error above which the quadratic force error stops growing"),
        Argument("reward_force_error_before_contact", "reward", False, Flag(),
                 "the quadratic force error before contact too, against the target force"),
        Argument("reward_mode", "reward", "kernels", Choice(REWARD_MODES),
                 "'kernels': the saturating kernels (and the optional quadratic term); 'headline': −(e_f / 2 N)², e_f "
                 "the headline's error from the touch on, capped, and the headline's lost steps at a termination"),
        Argument("reward_headline_cap", "reward", 40.0, Spec("N", 0.0, 1000.0, low_open=True),
                 "reward_mode 'headline': the force error above which its square stops growing"),
        Argument("reward_headline_approach", "reward", 0.1, Spec("", 0.0, 10.0),
                 "reward_mode 'headline': ρ, each control step before the touch costs ρ of the target's squared error "
                 "(so that a discounted return does not pay for a late touch)"),
        Argument("end_after_contact", "reward", None, Spec("s", 0.0, 100.0, low_open=True, optional=True),
                 "training only: the episode ends (truncated) this long after the touch, so that a run meets many "
                 "impacts; None: the task's length (what the evaluation runs)"),
        # --- rendering -----------------------------------------------------------------------
        Argument("render_mode", "render", None, Choice(RENDER_MODES, optional=True),
                 "None, 'rgb_array', 'depth_array' or 'human' (the single env)"),
        Argument("width", "render", 640, Spec("px", 1, 8192, integer=True), "render width"),
        Argument("height", "render", 480, Spec("px", 1, 8192, integer=True), "render height"),
        Argument("camera_name", "render", None, Text("a camera of the model"),
                 "render camera; None (and no camera_id): 'side_view'"),
        Argument("camera_id", "render", None, Spec("", -1, 1000, integer=True, optional=True),
                 "render camera by index (-1: the free camera; not with camera_name)"),
        Argument("default_camera_config", "render", None, Mapping("a dict of MjvCamera fields"),
                 "the free camera's setup, as in Reacher-v5"),
    )
}  # fmt: skip


def names_in(*groups: str) -> tuple[str, ...]:
    """The arguments of ``groups``, in the table's order."""
    unknown = set(groups) - set(GROUPS)
    if unknown:
        raise ValueError(f"unknown argument groups {sorted(unknown)}; groups: {list(GROUPS)}")
    return tuple(name for name, a in ARGUMENTS.items() if a.group in groups)


#: what an agent acts through (kept with it); the rest is the scenario it meets
INTERFACE_ARGUMENTS = names_in("interface")
SCENARIO_ARGUMENTS = names_in(*SCENARIO_GROUPS)
#: arguments that may differ between the envs of one batched core (given as per-env reset options; the rest
#: must be equal within a core): the nominal, randomized and out-of-range walls of one interface share a core
PER_ENV_OPTIONS = ("task", "torque_limit", "wall_normal_angle", "randomize")
#: arguments that shape only what the observation holds (entries added to it): a policy that does not read its
#: observation runs the same episodes whatever they are (tests/test_evaluate.py holds the shipped pairs to it)
OBSERVATION_ONLY = ("observe_history", "observe_loop", "observe_drive")


def per_env_split(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``kwargs`` as (the arguments of their batched core, their env's reset options: :data:`PER_ENV_OPTIONS`)."""
    shared = dict(kwargs)
    return shared, {k: shared.pop(k) for k in PER_ENV_OPTIONS if k in shared}


RENDER_ARGUMENTS = names_in("render")


def canonical_key(value: Any) -> Any:
    """A hashable key of an env argument, equal where two arguments configure the env alike: a dict by its sorted
    items, a tuple, a list and an array alike (the env takes either), a scalar with its type (1, 1.0 and True apart),
    anything else unhashable by its repr."""
    if isinstance(value, dict):
        return ("dict", tuple(sorted((str(k), canonical_key(v)) for k, v in value.items())))
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist") and hasattr(value, "shape"):
        items = value.tolist() if hasattr(value, "tolist") else value
        return ("sequence", tuple(canonical_key(v) for v in items)) if isinstance(items, list | tuple) else (
            type(items).__name__, items)  # fmt: skip
    try:
        hash(value)
    except TypeError:
        return (type(value).__name__, repr(value))
    return (type(value).__name__, value)


def check_names(kwargs: Iterable[str], where: str, groups: Iterable[str] = tuple(GROUPS)) -> None:
    """TypeError naming any keyword of ``kwargs`` that is not an argument of ``groups`` (with close matches)."""
    valid = names_in(*groups)
    unknown = [k for k in kwargs if k not in valid]
    if not unknown:
        return
    hints = []
    for k in unknown:
        close = difflib.get_close_matches(str(k), ARGUMENTS, n=1)
        if close and close[0] not in valid:
            hints.append(f"{k!r}: {close[0]!r} is a {ARGUMENTS[close[0]].group} argument, not one of {where}")
        elif close:
            hints.append(f"{k!r}: did you mean {close[0]!r}?")
    detail = f" ({'; '.join(hints)})" if hints else f"; valid: {', '.join(valid)}"
    raise TypeError(f"{where} got unknown arguments {unknown}{detail}")


def resolve(kwargs: dict[str, Any], groups: Iterable[str]) -> dict[str, Any]:
    """Every argument of ``groups``: the given value, validated, or the default."""
    return {
        name: ARGUMENTS[name].check(kwargs[name]) if name in kwargs else ARGUMENTS[name].default
        for name in names_in(*groups)
    }


def signature(*leading: inspect.Parameter, groups: Iterable[str] = tuple(GROUPS)) -> inspect.Signature:
    """A face's signature: its own parameters, then every argument of ``groups`` as a keyword with its default
    (what ``help()`` and IDEs show; the face takes them as ``**kwargs``)."""
    self = inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)
    own = {p.name for p in leading}
    params = [
        inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=ARGUMENTS[n].default)
        for n in names_in(*groups)
        if n not in own
    ]
    return inspect.Signature([self, *leading, *params])


def _default_text(a: Argument) -> str:
    if isinstance(a.default, str):
        return f'``"{a.default}"``'
    return f"``{a.default!r}``"


def arguments_table(groups: Iterable[str] = tuple(GROUPS), code: str = "``") -> str:
    """The Markdown table of the arguments of ``groups``: argument, group, default, unit, valid, meaning.

    ``code`` is the inline-code marker: "``" in docstrings (reStructuredText), "`" in Markdown files.
    """
    rows = ["| argument | group | default | unit | valid | meaning |", "|---|---|---|---|---|---|"]
    for name in names_in(*groups):
        a = ARGUMENTS[name]
        default = _default_text(a).replace("``", code)
        rows.append(f"| {code}{name}{code} | {a.group} | {default} | {a.unit or '–'} | {a.describe()} | {a.meaning} |")
    return "\n".join(rows)
