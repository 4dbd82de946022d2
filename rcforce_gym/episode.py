"""The per-episode physical parameters: their valid ranges, their randomization and one episode's draw.

One table (:data:`EPISODE_PARAMETERS`) says what each per-episode parameter means and which values
are valid.  The same checks run on a constructor argument, on both ends of a ``randomize`` range
(:func:`parse_randomize`) and on a ``reset(options=...)`` override; :func:`draw` picks one episode's
values, and :func:`check_combination` checks what only holds for several parameters together (the
arm must reach the wall's far side, the target must stay below the force limit, ...), naming the
combination and what would fix it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from .physics import WALL_PIVOT_HEIGHT
from .tasks import START_POSITION
from .validators import Choice, Spec, shown

#: The wall must lie beyond the start (x = 1 m) and within this reach (m) at the contact height.
MIN_WALL_POSITION = 1.02
MAX_REACH_X = 1.75
#: Largest target force (N) the environment accepts.
MAX_FORCE_TARGET = 1000.0
#: Longest sensor delay (control steps) the environment accepts.
MAX_SENSOR_DELAY = 100


#: Per-episode parameters: constructor arguments, ``randomize`` keys, ``reset`` options.
EPISODE_PARAMETERS: dict[str, Spec | Choice] = {
    "task": Choice(("regulation", "tracking")),
    "torque_limit": Spec("N m", 0.0, math.inf, low_open=True, high_open=True, optional=True),
    "wall_position": Spec("m", MIN_WALL_POSITION, MAX_REACH_X, low_open=True, high_open=True),
    "wall_stiffness": Spec("N/m", 0.0, 1.0e5, low_open=True),
    "wall_normal_angle": Spec("rad", -0.6, 0.6),
    "stiffness_estimate": Spec("N/m", 0.0, 1.0e5, low_open=True),
    "force_target": Spec("N", 0.0, MAX_FORCE_TARGET, low_open=True, high_open=True),
    "force_noise_std": Spec("N", 0.0, 10.0),
    "force_bias": Spec("N", -100.0, 100.0, size=2),
    "sensor_delay": Spec("control steps", 0, MAX_SENSOR_DELAY, integer=True),
    "force_filter_hz": Spec("Hz", 0.0, 1.0e6, low_open=True, optional=True),
    # the sensor's offset drift and the plant's parameters (the last five need a rated actuator)
    "force_drift": Spec("N/s", -10.0, 10.0, size=2),
    "payload": Spec("kg", 0.0, 10.0),
    "link_mass_scale": Spec("", 0.5, 2.0),
    "friction_scale": Spec("", 0.0, 10.0),
    "viscous_friction": Spec("N m s/rad", 0.0, 10.0),
    "torque_constant_scale": Spec("", 0.5, 1.5),
}
#: The per-episode parameters of the plant that only a rated actuator has (and their nominal values):
#: the servo, the laws and the observation keep the nominal; the plant takes the episode's.
PLANT_PARAMETERS = {"payload": 0.0, "link_mass_scale": 1.0, "friction_scale": 1.0, "viscous_friction": 0.0,
                    "torque_constant_scale": 1.0}  # fmt: skip
#: Per-episode parameters that are an (x, y) pair.
PAIRED_PARAMETERS = ("force_bias", "force_drift")
#: Half-width (m) of the square around the start where ``randomize`` may put the tip.
START_OFFSET = Spec("m", 0.0, 0.2)

#: Keys ``randomize`` accepts, in the order they are drawn at a reset.
RANDOMIZABLE = (
    "wall_position",
    "wall_stiffness",
    "force_target",
    "force_noise_std",
    "start_offset",
    "force_bias",
    "sensor_delay",
    "force_filter_hz",
    "wall_normal_angle",
    "task",
    "torque_limit",
    "force_drift",
    *PLANT_PARAMETERS,
)
#: What ``randomize=True`` draws (docs/design.md §3: wall, stiffness, target, start, noise).
DEFAULT_RANDOMIZATION: dict[str, Any] = dict(
    wall_position=(1.1, 1.25),
    wall_stiffness=(50.0, 600.0),
    force_target=(10.0, 20.0),
    force_noise_std=(0.0, 0.05),
    start_offset=0.05,
)


def parse_randomize(randomize: Any) -> dict[str, Any]:
    """Validated ranges of ``randomize``: {} (off), the defaults (True) or the keys a dict names.

    A dict randomizes only the keys it names; each value is a (low, high) pair (low <= high,
    both valid values of the parameter; an integer pair for ``sensor_delay``, drawn inclusive),
    for ``start_offset`` one half-width in m, and for ``task`` a sequence of task names to pick
    from uniformly.  ``force_bias`` draws each component from the range, ``force_filter_hz`` draws
    the cutoff uniformly; ``force_drift`` like ``force_bias``.
    """
    if randomize is False or randomize is None:
        return {}
    if randomize is True:
        randomize = DEFAULT_RANDOMIZATION
    if not isinstance(randomize, dict):
        raise ValueError(f"randomize must be False, True or a dict of ranges, got {randomize!r}")
    unknown = sorted(set(randomize) - set(RANDOMIZABLE))
    if unknown:
        raise ValueError(f"randomize has unknown keys {unknown}; valid keys: {list(RANDOMIZABLE)}")
    ranges: dict[str, Any] = {}
    for key in RANDOMIZABLE:
        if key not in randomize:
            continue
        value = randomize[key]
        if key == "start_offset":
            ranges[key] = START_OFFSET.check("randomize['start_offset']", value)
            continue
        if key == "task":
            if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) == 0:
                raise ValueError(f"randomize['task'] must be a sequence of task names, got {value!r}")
            ranges[key] = tuple(EPISODE_PARAMETERS["task"].check("randomize['task']", v) for v in value)
            continue
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") or len(value) != 2:
            raise ValueError(f"randomize[{key!r}] must be a (low, high) pair, got {value!r}")
        spec = EPISODE_PARAMETERS[key]
        scalar = spec.scalar()
        lo = scalar.check(f"randomize[{key!r}] low", value[0])
        hi = scalar.check(f"randomize[{key!r}] high", value[1])
        if lo > hi:
            raise ValueError(f"randomize[{key!r}] must have low <= high, got {shown(tuple(value))}")
        ranges[key] = (lo, hi)
    return ranges


@dataclass(frozen=True)
class Randomization:
    """Valid values of ``randomize``: False, True (the defaults) or a dict of ranges (:func:`parse_randomize`)."""

    unit: str = ""

    def describe(self) -> str:
        return "False, True or a dict of ranges (keys of RANDOMIZABLE)"

    def check(self, name: str, value: Any):
        parse_randomize(value)  # raises ValueError naming the key
        return value


def draw(
    rng: np.random.Generator, ranges: dict[str, Any], fixed: dict[str, Any], start
) -> tuple[dict[str, Any], np.ndarray]:
    """One episode's parameters: ``fixed`` with the keys of ``ranges`` drawn from ``rng``, and the start (m)."""
    values = dict(fixed)
    start = np.array(start, dtype=float)
    for key, rng_range in ranges.items():  # RANDOMIZABLE order (parse_randomize keeps it)
        if key == "start_offset":
            start = start + rng.uniform(-rng_range, rng_range, size=2)
        elif key in PAIRED_PARAMETERS:
            values[key] = tuple(float(v) for v in rng.uniform(*rng_range, size=2))
        elif key == "sensor_delay":
            values[key] = int(rng.integers(rng_range[0], rng_range[1] + 1))
        elif key == "task":
            values[key] = rng_range[int(rng.integers(len(rng_range)))]
        else:
            values[key] = float(rng.uniform(*rng_range))
    return values, start


def episode_draw(
    rng: np.random.Generator, ranges: dict[str, Any], fixed: dict[str, Any]
) -> tuple[dict[str, Any], np.ndarray]:
    """The draw of an env's reset: one episode's parameters (``fixed``, the keys of ``ranges`` drawn from
    ``rng``) and its start (m), from the tip's start position (:data:`rcforce_gym.tasks.START_POSITION`)."""
    return draw(rng, ranges, fixed, START_POSITION)


def seeded_draw(config, seed: int) -> dict[str, Any]:
    """The parameters that ``reset(seed=seed)`` without options draws in an env of ``config`` (an
    :class:`rcforce_gym.config.EnvConfig`): :func:`episode_draw` on the generator the seed starts, as the env's."""
    values, _ = episode_draw(seeding.np_random(int(seed))[0], config.ranges, config.fixed)
    return values


def check_combination(values: dict[str, Any], force_limit: float, contact_threshold: float, where: str = "") -> None:
    """Checks that need several parameters; each error names the combination and a fix.

    ``values`` holds one episode's parameters (scalars), or the worst case of a randomization.
    """
    pre = f"{where}: " if where else ""
    ft, ke, x0 = values["force_target"], values["wall_stiffness"], values["wall_position"]
    if ft >= force_limit:
        raise ValueError(
            f"{pre}force_target ({ft:g} N) must be below force_limit ({force_limit:g} N): "
            "lower force_target or raise force_limit"
        )
    if contact_threshold >= ft:
        raise ValueError(
            f"{pre}contact_threshold ({contact_threshold:g} N) must be below force_target ({ft:g} N): "
            "lower contact_threshold or raise force_target"
        )
    depth = ft / ke
    if x0 + depth >= MAX_REACH_X:
        raise ValueError(
            f"{pre}wall_position + force_target / wall_stiffness = {x0:g} + {ft:g}/{ke:g} = {x0 + depth:.4g} m must be "
            f"< {MAX_REACH_X} m, the arm's reach at the contact height (the tip must be able to press the wall "
            "to the target force): move the wall closer, stiffen it or lower force_target"
        )


def worst_case(fixed: dict[str, Any], ranges: dict[str, Any]) -> dict[str, Any]:
    """The corner of the randomization that :func:`check_combination` is hardest on."""
    w = dict(fixed)
    if "wall_position" in ranges:
        w["wall_position"] = ranges["wall_position"][1]
    if "wall_stiffness" in ranges:
        w["wall_stiffness"] = ranges["wall_stiffness"][0]
    if "force_target" in ranges:
        w["force_target"] = ranges["force_target"][1]
    return w


def check_start(wall_low: float, start_offset: float, where: str = "") -> None:
    """The wall must stay beyond the start square (the tip starts in free space)."""
    if wall_low <= MIN_WALL_POSITION + start_offset:
        pre = f"{where}: " if where else ""
        raise ValueError(
            f"{pre}the lowest wall_position ({wall_low:g} m) must exceed {MIN_WALL_POSITION} m + start_offset "
            f"({start_offset:g} m): the tip must start in front of the wall"
        )


#: How far (m) in front of every wall a start must lie for the check below: rounding of a draw inside the square
#: cannot cross the plane
_FRONT_MARGIN = 1e-9


def _wall_side(corner, wall_low: float, angle: float) -> float:
    """n(θ)·(corner − (x0, h)), m: how far ``corner`` lies behind the wall at ``wall_low`` turned by ``angle``
    (< 0: in front; the normal as :func:`rcforce_gym.tasks.wall_axes` turns it, to an ulp: the check's margin)."""
    return math.cos(angle) * (corner[0] - wall_low) + math.sin(angle) * (corner[1] - WALL_PIVOT_HEIGHT)


def _largest_offset(center, wall_low: float, angles) -> float:
    """The largest start square (half-width, m) about ``center`` in front of every wall from ``wall_low`` turned within
    ``angles``: (cos θ (x0 − cx) + sin θ (h − cy)) / (cos θ + |sin θ|), monotone on each side of θ = 0."""
    lo, hi = angles
    candidates = [lo, hi] + ([0.0] if lo < 0.0 < hi else [])
    return min((math.cos(t) * (wall_low - center[0]) + math.sin(t) * (WALL_PIVOT_HEIGHT - center[1]))
               / (math.cos(t) + abs(math.sin(t))) for t in candidates)  # fmt: skip


def check_start_in_front(center, start_offset: float, wall_low: float, angles, where: str = "") -> None:
    """Every start a reset can draw, the square of half-width ``start_offset`` (m) about ``center`` (m), must lie in
    front of every wall it can meet: positions from ``wall_low`` (m) on, normals turned within ``angles`` (a (low,
    high) pair, rad).  n(θ)·(s − (x0, h)) is largest at the square's corner along n and at the lowest x0 (n_x > 0),
    and over θ a sinusoid, largest at an end of the range or at its crest: those are the worst cases checked."""
    lo, hi = angles
    worst, at = -math.inf, None
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            corner = (center[0] + sx * start_offset, center[1] + sy * start_offset)
            crest = math.atan2(corner[1] - WALL_PIVOT_HEIGHT, corner[0] - wall_low)
            for angle in (lo, hi) + ((crest,) if lo < crest < hi else ()):
                side = _wall_side(corner, wall_low, angle)
                if side > worst:
                    worst, at = side, (corner, angle)
    if worst < -_FRONT_MARGIN:
        return
    pre = f"{where}: " if where else ""
    (cx, cy), angle = at
    wall = f"the wall at wall_position {wall_low:g} m turned by wall_normal_angle {angle:g} rad"
    if start_offset == 0.0:
        raise ValueError(f"{pre}the start ({cx:.4g}, {cy:.4g}) m must lie in front of {wall} (it lies {worst:.4g} m "
                         "behind it): move the wall further, turn it less or start elsewhere")  # fmt: skip
    largest = _largest_offset(center, wall_low, angles)
    valid = (f"start_offset must be below {math.floor(largest * 1e4) / 1e4:g} m for these walls" if largest > 0.0
             else "no start_offset keeps it in front")  # fmt: skip
    raise ValueError(
        f"{pre}the start square of start_offset {start_offset:g} m about ({center[0]:g}, {center[1]:g}) m must lie in "
        f"front of {wall} (its corner ({cx:.4g}, {cy:.4g}) m lies {worst:.4g} m behind it): {valid}, or move the wall "
        "further or turn it less"
    )
