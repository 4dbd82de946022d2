"""The records the core's compiled kernels (:mod:`.kernels`) work on, and the switches they read.

The state lives in structured arrays, one record per env: ``now`` (:data:`NOW_DTYPE`, what the last control
step measured and computed), ``ep`` (:data:`EPISODE_DTYPE`, the episode's derived parameters and progress)
and a per-step scratch record (:data:`STEP_DTYPE`); a recorded step is one flat row (:data:`RECORD_COLUMNS`).
One configuration's mode and options become named switches once (:class:`Dispatch`, :func:`dispatch`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import actions
from ._jit import stage
from .config import EnvConfig
from .identification import FIT_PAST
from .observation import OBSERVATION_NAMES

#: One record per env of what the last control step measured and computed (SI units).
NOW_DTYPE = np.dtype(
    [
        ("q", "f8", 2),
        ("qdot", "f8", 2),
        ("position", "f8", 2),
        ("velocity", "f8", 2),
        ("wall_force", "f8", 2),
        ("sensed", "f8", 2),
        ("contact", "?"),
        ("xd", "f8", 2),
        ("xd_dot", "f8", 2),
        ("xd_ddot", "f8", 2),
        ("fd", "f8", 2),
        ("fd_dot", "f8", 2),
        ("fd_normal", "f8"),
        ("integral", "f8", 2),
        ("law_integral", "f8", 2),
        ("obs", "f4", len(OBSERVATION_NAMES)),
        ("time", "f8"),
        ("torque", "f8", 2),
        ("clipped", "?"),
        ("force_rate", "f8", 2),  # the sensed force's rate over the last control period, N/s
        ("identified", "f8"),  # the wall's stiffness identified online (N/m; the estimate K̂e until it is ready)
    ]
)
#: One record per env of the episode's derived parameters and progress.
EPISODE_DTYPE = np.dtype(
    [
        ("step_count", "i8"),
        ("force_phase", "?"),
        ("contact_time", "f8"),
        ("normal", "f8", 2),
        ("tangent", "f8", 2),
        ("target", "f8", 2),
        ("force_target", "f8"),
        ("contact_level", "f8"),
        ("stiffness_estimate", "f8"),
        ("wall_stiffness", "f8"),
        ("noise_std", "f8"),
        ("bias", "f8", 2),
        ("tare", "f8", 2),
        ("tare_count", "i8"),  # readings the tare has averaged
        ("alpha", "f8"),
        ("delay", "i8"),
        ("gains", "f8", 3),
        ("task", "f8", 4),
        ("episode_steps", "i8"),
        ("torque_limit", "f8"),
        ("wf_top", "f8", len(actions.MARGIN_ZETAS)),
        # the sensor: the offset's drift (N/s) and the band a reading may lie above the offset (N)
        ("drift", "f8", 2),
        ("tare_band", "f8"),
        # the rated actuator (rcforce_gym.actuator): per-joint limit, the torque step a period allows,
        # rated speed, the drive's torque constant (fraction of nominal), friction, the last motor torque
        ("joint_limit", "f8", 2),
        ("rate_step", "f8"),
        ("rated_speed", "f8", 2),
        ("torque_constant", "f8"),
        ("coulomb", "f8", 2),
        ("coulomb_velocity", "f8", 2),
        ("viscous", "f8", 2),
        ("motor", "f8", 2),
        ("tool_mass", "f8"),
        # the touch (the first step with a physical contact force) and the training episode's end after it
        ("touched", "?"),
        ("touch_step", "i8"),  # its control step (−1 before it)
        ("end_after_touch", "i8"),  # control steps from the touch to a training episode's end; −1: none
        ("last_action", "f8", 3),  # the last action, clipped to [−1, 1]
        ("identify", "?"),  # run the online identifier (observe_drive)
        # the online identifier: n, Σx, Σf, Σx², Σxf of the fit's samples, their x span, the tip's past x
        ("fit", "f8", 5),
        ("fit_span", "f8", 2),
        ("x_past", "f8", FIT_PAST),
    ]
)
#: One record per env of a step's commands and bookkeeping (the kernels' scratch).
STEP_DTYPE = np.dtype(
    [
        ("active", "?"),
        ("ok", "?"),
        ("unstable", "?"),
        ("unsafe", "?"),
        ("overspeed", "?"),  # a joint past the rated actuator's speed
        ("truncated", "?"),
        ("count", "i8"),
        ("terms", "f8", 3),
        ("v", "f8", 2),
        ("v_law", "f8", 2),
        ("torque_command", "f8", 2),
        ("torque", "f8", 2),
        ("applied", "f8", 2),  # the torque the joints apply (N m): the motor's less friction, rated
        ("clipped_action", "?"),
        ("clipped", "?"),
        # the step's results (:func:`end`), handed out as views of this fresh array: no array to box per result
        ("terminated", "?"),
        ("reward", "f8"),
        ("reward_terms", "f8", 4),
    ]
)
#: The per-control-step record (``info`` and the metrics) as one flat float64 row per env
#: (``ContactForceCore.records``), written by the observer kernel: its keys and columns (one copy of a row
#: hands out the whole record; numpy copies a structured record ten times slower)
RECORD_COLUMNS = {"time": slice(0, 1), "force": slice(1, 3), "force_true": slice(3, 5), "force_desired": slice(5, 7),
                  "position": slice(7, 9), "position_desired": slice(9, 11), "torque": slice(11, 13),
                  "contact": slice(13, 14), "clipped": slice(14, 15), "joint_velocity": slice(15, 17)}  # fmt: skip
RECORD_WIDTH = 17
RECORD_KEYS = tuple(RECORD_COLUMNS)


class Dispatch(NamedTuple):
    """What an action sets and which stages run, as named switches for the kernels.

    One configuration's mode and options (:data:`rcforce_gym.actions.ACTION_MAPPINGS`) become these
    flags once, in :func:`dispatch`; the kernels read the flags, never a mode's name or code.
    """

    #: residual mode: the action sets v (N) or its correction
    action_sets_v: bool
    #: gains mode: the action sets the force law's gains
    action_sets_gains: bool
    #: torque mode: the action adds joint torques to the servo's (or is them, without the servo)
    action_sets_torque: bool
    #: residual base "none": v = v_s sinh(a asinh(v_max / v_s)), the paper's full range
    v_full_range: bool
    #: residual bases "reaction_compensation" and "poles": v corrects a law, scaled with each direction's σ
    v_corrects_law: bool
    #: the reaction-compensation law runs in the environment (gains mode, a law base)
    law_runs: bool
    #: that law's gains are the episode's (gains mode, "poles" bases), else the paper's
    law_gains_of_episode: bool
    #: gains mode, bumpless: the law's integral term is Σ kfi ef T
    bumpless: bool
    #: gains mode: the action places poles (else it sets the gains log-uniformly)
    gains_by_poles: bool
    #: the poles box is bounded by the episode's ``gains_stiffness_margin`` table
    margin: bool
    #: the position servo runs (all but raw torques)
    servo_runs: bool
    #: a "poles" base: the fixed law of ``poles_base_action`` is set per episode
    episode_base_law: bool
    #: a rated actuator: the servo's nominal model, the actuator stage, the rated speed, the tool's load
    rated: bool
    #: ``rated_authority`` with the servo: v and the torque correction shrink near the rated speed
    governed: bool
    #: gains mode, ``gains_parametrization="rated"`` on a rated drive: the gains on ``RATED_GAIN_RANGES``
    rated_gains: bool
    #: torque base "hybrid": the hybrid baseline's v (gains in ``ep.gains``) drives the servo every control period
    hybrid_base: bool
    #: torque base "impedance": the impedance baseline's v drives it
    impedance_base: bool


def dispatch(config: EnvConfig) -> Dispatch:
    """The kernels' switches for ``config``."""
    mode, option = config.action_mode, config.mode_option
    residual, gains, torque = mode == "residual", mode == "gains", mode == "torque"
    corrects = residual and option in ("reaction_compensation", "poles")
    base_law = option == "poles" and not gains
    return Dispatch(
        action_sets_v=residual,
        action_sets_gains=gains,
        action_sets_torque=torque,
        v_full_range=residual and option == "none",
        v_corrects_law=corrects,
        law_runs=gains or corrects or (torque and option == "poles"),
        law_gains_of_episode=gains or base_law,
        bumpless=gains and config.gains_integral == "bumpless",
        gains_by_poles=config.gains_parametrization == "poles",
        margin=config.gains_stiffness_margin is not None,
        servo_runs=not (torque and option == "none"),
        episode_base_law=base_law,
        rated=config.actuator is not None,
        governed=config.rated_authority and not (torque and option == "none"),
        rated_gains=gains and option == "rated" and config.actuator is not None,
        hybrid_base=torque and option == "hybrid",
        impedance_base=torque and option == "impedance",
    )


@stage
def write_record_at(row, x, t):
    """The control step's flat record row (RECORD_COLUMNS' layout) from ``x`` at time t (s)."""
    row[0] = t
    for k in range(2):
        row[1 + k], row[3 + k], row[5 + k] = x.sensed[k], x.wall_force[k], x.fd[k]
        row[7 + k], row[9 + k], row[11 + k] = x.position[k], x.xd[k], x.torque[k]
    row[13] = 1.0 if x.contact else 0.0
    row[14] = 1.0 if x.clipped else 0.0
    row[15], row[16] = x.qdot[0], x.qdot[1]
