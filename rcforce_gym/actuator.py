"""The actuator stage: what a rated joint drive does to the servo's torque command.

The paper's interface keeps an ideal actuator (any torque, at once).  A rated actuator
(``actuator="franka_research_3"``) turns each control period's commanded joint torque τc into

    τm = clamp(clamp(τc, ±τmax), τm⁻ ± τ̇max T)                      the motor torque (recorded, scored)
    τj = kt τm − fc tanh(q̇ / vc) − b q̇                               the torque the joint applies

held over the period: a per-joint torque limit τmax, a torque rate limit τ̇max, the drive's torque
constant as a fraction kt of its nominal (a per-episode draw: the servo commands with the nominal
one), and joint friction: Coulomb fc, smoothed over vc, and viscous b.  A joint faster than its rated
speed ends the episode as unsafe, as a real arm's safety reflex does.

:data:`ACTUATORS` holds the one documented class this benchmark uses, each value cited
(docs/benchmark.md, "The rated arm").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jit


@dataclass(frozen=True)
class ActuatorRating:
    """One class of joint drive, per joint (shoulder, elbow).

    Attributes:
        name: its key in :data:`ACTUATORS`.
        torque_limit: τmax, N m.
        torque_rate_limit: τ̇max, N m/s (both joints).
        rated_speed: |q̇| above which the episode ends as unsafe, rad/s.
        coulomb_friction: fc, N m; coulomb_velocity: vc, rad/s (fc tanh(q̇/vc)).
        viscous_friction: b, N m s/rad.
        source: where each value comes from.
    """

    name: str
    torque_limit: tuple[float, float]
    torque_rate_limit: float
    rated_speed: tuple[float, float]
    coulomb_friction: tuple[float, float]
    coulomb_velocity: tuple[float, float]
    viscous_friction: tuple[float, float]
    source: str


#: Franka Research 3's joints 2 and 4 (the shoulder and elbow pitch joints of a 7-axis arm that
#: moves in a plane like this arm):
#: - τmax 87 N m, τ̇max 1000 N m/s, q̇max 2.62 rad/s: Franka's "Robot and interface specifications"
#:   (frankaemika.github.io/docs/control_parameters.html, FR3 joints 1–4) and libfranka's
#:   ``kMaxTorqueRate``; the robot aborts on a joint speed past its limit (a velocity reflex).
#: - Coulomb friction: the identified Panda (FR3's predecessor, same drives) of Gaz et al., "Dynamic
#:   identification of the Franka Emika Panda robot with retrieval of feasible parameters using
#:   penalty-based optimization", IEEE RA-L 4(4), 2019: τf = φ1 / (1 + exp(−φ2 (q̇ + φ3))) − const,
#:   which is (φ1/2) tanh(φ2 q̇ / 2) about its offset: joint 2 φ1 = 0.87224 N m, φ2 = 9.0657 s/rad,
#:   joint 4 φ1 = 1.2794 N m, φ2 = 5.5903 s/rad.
#: - viscous friction 0: that identification has no linear term; the randomized split draws one
#:   (docs/benchmark.md).
FRANKA_RESEARCH_3 = ActuatorRating(
    name="franka_research_3",
    torque_limit=(87.0, 87.0),
    torque_rate_limit=1000.0,
    rated_speed=(2.62, 2.62),
    coulomb_friction=(0.87224 / 2.0, 1.2794 / 2.0),
    coulomb_velocity=(2.0 / 9.0657, 2.0 / 5.5903),
    viscous_friction=(0.0, 0.0),
    source="Franka Research 3 joints 2 and 4 (FCI specifications, libfranka); friction: Gaz et al., RA-L 2019",
)
#: The actuator classes ``actuator`` accepts.
ACTUATORS = {FRANKA_RESEARCH_3.name: FRANKA_RESEARCH_3}


def has_torque_limit(joint_limit) -> bool | np.ndarray:
    """Whether a drive set has torque limits: ``joint_limit`` (..., 2) per-joint N m, inf for an ideal drive
    (which has none: no ``torque_limit`` in the info, none in the episode record); one bool per env."""
    return np.isfinite(joint_limit).all(axis=-1)


@jit
def motor_torque_at(command, previous, limit, rate_step):
    """One joint's motor torque (N m) for ``command``: within ±``limit`` and within ``rate_step`` of the
    ``previous`` period's (``rate_step`` = τ̇max T; inf: no rate limit)."""
    t = min(max(command, -limit), limit)
    return min(max(t, previous - rate_step), previous + rate_step)


@jit
def joint_torque_at(motor, qdot, torque_constant, coulomb, coulomb_velocity, viscous):
    """The torque (N m) a joint applies for ``motor`` N m at ``qdot`` rad/s: the drive's torque constant
    (a fraction of nominal) less Coulomb friction (smoothed over ``coulomb_velocity``) and viscous."""
    return torque_constant * motor - coulomb * math.tanh(qdot / coulomb_velocity) - viscous * qdot


#: The rated arm every scenario of the benchmark but the paper's runs on (``ContactForceRated-v0``):
RATED_ARM = {
    # Franka Research 3's joint drives: 87 N m, 1000 N m/s, 2.62 rad/s, friction
    "actuator": FRANKA_RESEARCH_3.name,
    # a light probe beyond the F/T sensor (a choice: of the order of a small sensor's tool plate and a
    # probe tip), known to the servo and compensated in the sensor pipeline from the measured motion
    "tool_mass": 0.1,
    # the F/T sensor's noise figure as its datasheet would give it (hundredths of a newton): the contact
    # level (0.1 N + 3 x 0.05 N) and the tare's band follow from it, not from an episode's draw
    "force_noise_rating": 0.05,
    # the sensor pipeline tares before contact
    "tare_force": True,
}


#: The largest friction step gain a configuration may have (:func:`friction_step_gain`): below 1 the friction
#: held over a control period only slows a joint, never reverses it (2 is the bound of stability).
MAX_FRICTION_STEP_GAIN = 1.0


def friction_step_gain(rating: ActuatorRating, period: float, friction_scale: float, viscous: float,
                       smallest_inertia: float) -> float:  # fmt: skip
    """T × (the friction's largest slope) / (the arm's smallest joint-space inertia), dimensionless: how much
    of a joint's speed the friction, held over one control period ``period`` (s), can take in that period.
    The slope is fc/vc of the Coulomb term (``friction_scale`` times the rating's) plus the viscous
    coefficient (the rating's plus ``viscous``, N m s/rad); ``smallest_inertia`` is in kg m²."""
    slope = max(friction_scale * fc / vc + b + viscous for fc, vc, b in
                zip(rating.coulomb_friction, rating.coulomb_velocity, rating.viscous_friction))  # fmt: skip
    return period * slope / smallest_inertia
