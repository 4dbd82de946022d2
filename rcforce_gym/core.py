"""The one simulation core of ContactForce-v0: N environments stepped together on arrays.

A value flows one way (docs/design.md §5): action → action map → force law → servo → MuJoCo →
sensor → observation, reward.  Every stage is a small module of pure array functions
(:mod:`.actions`, :mod:`.control`, :mod:`.physics`, :mod:`.sensor`, :mod:`.tasks`, :mod:`.reward`);
this module holds the per-env state and runs them in order.  The single env
(:class:`rcforce_gym.env.ContactForceEnv`) is this core with N = 1; the vector env and the SB3
adapter are views of it with any N: no step logic is written twice.

Per-env randomness: env i draws from its own ``numpy.random.Generator``, seeded at reset exactly as
Gymnasium seeds a single env, so env i of a batch reset with seed s replays the single env reset
with seed s + i, bit for bit.  Sensor noise is drawn from that generator in blocks of
``NOISE_BLOCK`` control steps per env, so a Python loop over envs runs once per block.

The per-env arithmetic runs in two compiled kernels per control step (:mod:`._jit`): the
controller (force law, servo, torque limit) before MuJoCo's step and the observer (sensor,
contact, references, observation, reward, episode end) after it, each a loop over the envs that
calls the modules' per-env helpers.  The state they work on lives in structured arrays, one
record per env: ``now`` (what the last control step measured and computed), ``ep`` (the
episode's derived parameters and progress) and a per-step scratch record.  A kernel writes an
env's record only while that env runs, so an env that has stopped keeps its last observation.
Everything handed out (observations, records) is a copy.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from gymnasium.utils import seeding

from . import actions, control, physics, reward, sensor, tasks
from ._jit import bind, jit
from .config import EnvConfig
from .parameters import EPISODE_PARAMETERS, Randomization, Spec, check_combination, draw, parse_randomize
from .physics import WALL_PIVOT_HEIGHT, ArmWallPhysics
from .tasks import START_POSITION, TASKS, reference_target, wall_axes

#: Joint rate (rad/s) above which the simulation counts as unstable and the episode ends.
MAX_JOINT_RATE = 200.0
#: Control steps of sensor noise drawn at once per env.
NOISE_BLOCK = 256
#: Link lengths (m), docs/design.md §1; for the inverse kinematics of the start pose.
LINK_LENGTHS = (1.0, 1.0)
#: A start position given in ``reset(options=...)``: within the arm's reach, in front of the wall.
START_SPEC = Spec("m", -2.0, 2.0, size=2)

OBSERVATION_NAMES = (
    "q1", "q2",                      # joint angles, rad
    "q1_dot", "q2_dot",              # joint rates, rad/s
    "x", "y",                        # tip position, m
    "x_dot", "y_dot",                # tip velocity, m/s
    "x_des", "y_des",                # desired tip position, m
    "x_dot_des", "y_dot_des",        # desired tip velocity, m/s
    "x_ddot_des", "y_ddot_des",      # desired tip acceleration, m/s²
    "f_x", "f_y",                    # sensed force on the wall, N
    "f_des_x", "f_des_y",            # desired force, N
    "f_dot_des_x", "f_dot_des_y",    # desired force rate, N/s
    "ef_x", "ef_y",                  # force error fd − f (sensed), N
    "int_ef_x", "int_ef_y",          # ∫ ef dt since the start, N s
    "contact",                       # 1 while a contact force is sensed, else 0
)  # fmt: skip
OBS_INDEX = {n: i for i, n in enumerate(OBSERVATION_NAMES)}
# the kernels' observation indices, by name (numba reads them as constants); each (x, y) pair is adjacent
OBS_Q, OBS_Q_DOT, OBS_X, OBS_X_DOT = (OBS_INDEX[n] for n in ("q1", "q1_dot", "x", "x_dot"))
OBS_X_DES, OBS_X_DOT_DES, OBS_X_DDOT_DES = (OBS_INDEX[n] for n in ("x_des", "x_dot_des", "x_ddot_des"))
OBS_F, OBS_F_DES, OBS_F_DOT_DES = (OBS_INDEX[n] for n in ("f_x", "f_des_x", "f_dot_des_x"))
OBS_EF, OBS_INT_EF, OBS_CONTACT = OBS_INDEX["ef_x"], OBS_INDEX["int_ef_x"], OBS_INDEX["contact"]
assert all(
    OBSERVATION_NAMES[i + 1].replace("2", "1").replace("y", "x") == OBSERVATION_NAMES[i]
    for i in (
        OBS_Q,
        OBS_Q_DOT,
        OBS_X,
        OBS_X_DOT,
        OBS_X_DES,
        OBS_X_DOT_DES,
        OBS_X_DDOT_DES,
        OBS_F,
        OBS_F_DES,
        OBS_F_DOT_DES,
        OBS_EF,
        OBS_INT_EF,
    )
)
#: With ``observe_loop=True``, entries appended to the observation: the controller's own loop, which
#: any implementation knows (not the wall, the noise or the bias): a learner can tell a fast clean
#: loop from a slow, delayed, filtered one, on which other gains are stable.
LOOP_OBSERVATION_NAMES = (
    "control_period",  # T, s
    "sensor_delay",  # pure delay of the force reading, control steps
    "filter_alpha",  # the force low-pass's α = 1 − exp(−2π fc T); 1 = no filter
)
#: With ``observe_history=k``, the entries of each of the last k control steps appended to the
#: observation (newest first): what the controller sensed and measured then, from which a learner
#: can tell the wall's stiffness (force against depth), the sensor's lag and the actuator's limit.
HISTORY_ENTRIES = ("f_x", "f_y", "x", "y", "x_dot", "y_dot")
#: Noise deviations (of ``force_noise_std``) a reading may lie above the offset and still read no load:
#: the contact threshold's margin over the threshold, and the band the tare averages.  On a sensor with
#: no noise the tare then averages only readings equal to the offset, and is nothing on a clean one.
NOISE_BAND = 3.0


def history_names(steps: int) -> tuple[str, ...]:
    """Names of the history's entries: ``f_x_lag1`` ... ``y_dot_lag{steps}`` (lag j: j control steps ago)."""
    return tuple(f"{name}_lag{j}" for j in range(1, steps + 1) for name in HISTORY_ENTRIES)


def observation_names(observe_loop: bool = False, observe_history: int = 0) -> tuple[str, ...]:
    """Every observation entry's name: ``OBSERVATION_NAMES``, the loop's, the history's."""
    return OBSERVATION_NAMES + (LOOP_OBSERVATION_NAMES if observe_loop else ()) + history_names(observe_history)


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
    ]
)
#: One record per env of a step's commands and bookkeeping (the kernels' scratch).
STEP_DTYPE = np.dtype(
    [
        ("active", "?"),
        ("ok", "?"),
        ("unstable", "?"),
        ("unsafe", "?"),
        ("truncated", "?"),
        ("count", "i8"),
        ("terms", "f8", 3),
        ("v", "f8", 2),
        ("v_law", "f8", 2),
        ("torque_command", "f8", 2),
        ("torque", "f8", 2),
        ("clipped_action", "?"),
        ("clipped", "?"),
        # the step's results (_end), handed out as views of this fresh array: no array to box per result
        ("terminated", "?"),
        ("reward", "f8"),
        ("reward_terms", "f8", 4),
    ]
)
#: parameters whose None ("off") is kept as inf in the arrays
_OFF_IS_INF = ("force_filter_hz", "torque_limit")
#: The per-control-step record (``info`` and the metrics) as one flat float64 row per env
#: (``ContactForceCore.records``), written by the observer kernel: its keys and columns (one copy of a row
#: hands out the whole record; numpy copies a structured record ten times slower)
RECORD_COLUMNS = {"time": slice(0, 1), "force": slice(1, 3), "force_true": slice(3, 5), "force_desired": slice(5, 7),
                  "position": slice(7, 9), "position_desired": slice(9, 11), "torque": slice(11, 13),
                  "contact": slice(13, 14), "clipped": slice(14, 15)}  # fmt: skip
RECORD_WIDTH = 15
RECORD_KEYS = tuple(RECORD_COLUMNS)
#: Per-episode parameters, as (N,) or (N, 2) arrays (see rcforce_gym.parameters).
EPISODE_KEYS = tuple(EPISODE_PARAMETERS)
#: reset options beside the per-episode parameters: where the tip starts, and what is drawn
RESET_ONLY_OPTIONS = {"start_position": START_SPEC, "randomize": Randomization()}
RESET_OPTIONS = (*EPISODE_KEYS, *RESET_ONLY_OPTIONS)
_PAPER_GAINS = (control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)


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
    )


#: α's step in the margin tables' cache: α is rounded down to it (a heavier filter, less phase margin)
MARGIN_ALPHA_STEP = 0.02


@functools.lru_cache(maxsize=512)
def _margin_table(stiffness_estimate, margin, period, delay, alpha, gains) -> tuple:
    return tuple(control.fastest_stable_wf(stiffness_estimate, margin, period, delay, alpha, gains))


def margin_table(stiffness_estimate, margin, period, delay, alpha, gains) -> np.ndarray:
    """``gains_stiffness_margin``'s table of ωf's upper end (rad/s) per ``actions.MARGIN_ZETAS`` for one
    episode's loop: cached, with the filter's α rounded down to ``MARGIN_ALPHA_STEP`` (1 stays 1)."""
    alpha = 1.0 if alpha >= 1.0 else max(MARGIN_ALPHA_STEP, math.floor(alpha / MARGIN_ALPHA_STEP) * MARGIN_ALPHA_STEP)
    return np.array(
        _margin_table(float(stiffness_estimate), float(margin), float(period), int(delay), round(alpha, 6), gains)
    )


def inverse_kinematics(tip) -> np.ndarray:
    """Joint angles (…, 2), rad, that put the tip at ``tip`` (…, 2), m; elbow-down branch (q2 > 0)."""
    l1, l2 = LINK_LENGTHS
    tip = np.asarray(tip, dtype=float)
    x, y = tip[..., 0], tip[..., 1]
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if np.any(np.abs(c2) >= 1.0):
        raise ValueError(f"tip position {tip.tolist()} m is outside the arm's reach ({abs(l1 - l2)}, {l1 + l2}) m")
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.stack([q1, q2], axis=-1)


def _refuse_unknown(options: dict[str, Any], where: str) -> None:
    """ValueError naming the keys of ``options`` that are not reset options."""
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"{where} has unknown keys {unknown}; valid keys: {list(RESET_OPTIONS)}")


def _check_option(where: str, key: str, value: Any) -> Any:
    """A reset option's value, checked like the constructor's argument (``where`` names it)."""
    return (RESET_ONLY_OPTIONS.get(key) or EPISODE_PARAMETERS[key]).check(where, value)


def _ranges(randomize: Any) -> dict[str, Any]:
    """The parsed ranges of a ``randomize`` option (cached by value: a batch's envs share a few)."""
    key = json.dumps(randomize, sort_keys=True, default=str)
    if key not in _RANGES:
        _RANGES[key] = parse_randomize(randomize)
    return _RANGES[key]


_RANGES: dict[str, dict[str, Any]] = {}


def _for_env(key: str, value: Any, i: int, n: int) -> Any:
    """Env i's value of a reset option: one value for all envs, or a sequence with one per env."""
    per_env_ndim = 2 if key in ("force_bias", "start_position") else 1
    if value is None or isinstance(value, (str, bytes)) or np.ndim(value) < per_env_ndim:
        return value
    if len(value) != n:
        raise ValueError(f"options[{key!r}] must be one value or one per env ({n}), got {len(value)}")
    return value[i]


@jit
def _begin(step, stepping, needs_reset, action, d, ep, residual_scale, torque_scale, ka, kv, kp):
    """Per env that steps: the action clipped into [−1, 1] (and flagged) and mapped to its command
    (:mod:`rcforce_gym.actions`, switched by the :class:`Dispatch` ``d``): v or its correction
    (residual, N), the law's gains (gains, into ``ep``) or joint torques or their correction (torque,
    N m).  A correction of a law is scaled by contact, so :func:`_controller` applies its scale.
    Returns the number of stepping envs that must be reset first; where there are any, it changes
    nothing."""
    n = step.shape[0]
    waiting = 0
    for i in range(n):
        if stepping[i] and needs_reset[i]:
            waiting += 1
    if waiting:
        return waiting
    a = np.empty(3)
    for i in range(n):
        r = step[i]
        r.active = stepping[i]
        if not stepping[i]:
            continue
        clipped = False
        for k in range(action.shape[1]):
            a[k] = action[i, k]
            if a[k] > 1.0 or a[k] < -1.0:
                clipped = True
                a[k] = min(max(a[k], -1.0), 1.0)
        r.clipped_action = clipped
        if d.action_sets_v:
            for k in range(2):
                if d.v_full_range:
                    r.v[k] = actions.action_to_v_at(a[k])
                elif d.v_corrects_law:  # scaled with σ in _controller
                    r.v[k] = a[k]
                else:
                    r.v[k] = residual_scale * a[k]
        elif d.action_sets_gains:
            e = ep[i]
            if d.gains_by_poles and d.margin:
                e.gains[0], e.gains[1], e.gains[2] = actions.margin_pole_gains_at(
                    a[0], a[1], a[2], e.stiffness_estimate, ka, kv, kp, e.wf_top
                )
            elif d.gains_by_poles:
                e.gains[0], e.gains[1], e.gains[2] = actions.pole_gains_at(
                    a[0], a[1], a[2], e.stiffness_estimate, ka, kv, kp
                )
            else:
                for k in range(3):
                    e.gains[k] = actions.gain_at(k, a[k])
        elif d.action_sets_torque:
            for k in range(2):
                r.torque_command[k] = torque_scale * a[k]
    return 0


@jit
def _end(step, termination_penalty, needs_reset):
    """The step's results per env, into ``step``: terminated (unstable or unsafe), truncated (and not
    terminated), the reward terms (the mean of each term over the control steps executed, and the
    termination penalty) and the reward, their sum."""
    for i in range(step.shape[0]):
        r = step[i]
        r.terminated = r.unstable or r.unsafe
        r.truncated = r.truncated and not r.terminated
        count = max(r.count, 1)
        for j in range(3):
            r.reward_terms[j] = r.terms[j] / count
        r.reward_terms[3] = -termination_penalty if r.terminated else 0.0
        r.reward = r.reward_terms[0] + r.reward_terms[1] + r.reward_terms[2] + r.reward_terms[3]
        if r.terminated or r.truncated:
            needs_reset[i] = True


@jit
def _controller(d, residual_scale, contact_scale, now, ep, step, sparse_mass, mass_index, bias, l1, l2, ka, kv, kp):
    """Before MuJoCo's step: each active env's force law, servo and torque limit (switched by ``d``).

    v is the residual's command; or, where the law runs, the reaction-compensation law of the
    paper's gains or the episode's (``ep.gains``), to which a residual correction adds its action
    times a scale that grows from ``residual_scale`` to ``contact_scale`` with each direction's
    contact switch σ; or 0.  The servo turns v into torques (unless the action is raw torques), a
    torque action adds to them, and the env's torque limit clips them.  Writes ``step.torque``
    (N m), ``step.clipped`` and ``step.ok`` (False for a non-finite torque, which is then zeroed:
    that env ends unstable).
    """
    active = 0
    for i in range(now.shape[0]):
        r = step[i]
        if not r.active:
            continue
        active += 1
        x, e = now[i], ep[i]
        if d.law_runs:
            # the reaction-compensation law, from the observation the agent receives (float32)
            o = x.obs
            if d.law_gains_of_episode:
                kfp, kfv, kfi = e.gains[0], e.gains[1], e.gains[2]
            else:
                kfp, kfv, kfi = control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI
            int0, int1 = float(o[OBS_INT_EF]), float(o[OBS_INT_EF + 1])
            if d.bumpless:  # the integral term is Σ kfi ef T: a change of kfi moves v continuously
                int0, int1, kfi = x.law_integral[0], x.law_integral[1], 1.0
            v0, v1 = control.reaction_compensation_at(
                float(o[OBS_EF]),
                float(o[OBS_EF + 1]),
                int0,
                int1,
                float(o[OBS_F_DOT_DES]),
                float(o[OBS_F_DOT_DES + 1]),
                float(o[OBS_X_DOT]),
                float(o[OBS_X_DOT + 1]),
                float(o[OBS_F]),
                float(o[OBS_F + 1]),
                kfp,
                kfv,
                kfi,
                e.stiffness_estimate,
            )
            if d.v_corrects_law:  # the residual's correction on the law, scaled up along loaded directions (σ)
                s0 = residual_scale + control.contact_switch_at(float(o[OBS_F])) * (contact_scale - residual_scale)
                s1 = residual_scale + control.contact_switch_at(float(o[OBS_F + 1])) * (contact_scale - residual_scale)
                r.v_law[0], r.v_law[1] = v0 + s0 * r.v[0], v1 + s1 * r.v[1]
            else:
                r.v_law[0], r.v_law[1] = v0, v1
        else:
            r.v_law[0], r.v_law[1] = r.v[0], r.v[1]  # the residual's v, or 0 in torque mode
        t0 = t1 = 0.0
        if d.servo_runs:
            u0, u1 = control.commanded_acceleration_at(
                x.position, x.velocity, x.xd, x.xd_dot, x.xd_ddot, r.v_law, ka, kv, kp
            )
            m00, m01, m11 = physics.mass_at(sparse_mass[i], mass_index)
            j00, j01, j10, j11, jd0, jd1 = physics.tip_jacobian_at(x.q[0], x.q[1], x.qdot[0], x.qdot[1], l1, l2)
            t0, t1 = control.servo_at(
                m00, m01, m11, bias[i, 0], bias[i, 1], j00, j01, j10, j11, jd0, jd1, u0, u1, x.sensed[0], x.sensed[1]
            )
        if d.action_sets_torque:
            t0 += r.torque_command[0]
            t1 += r.torque_command[1]
        limit = e.torque_limit
        r.clipped = r.clipped_action or abs(t0) > limit or abs(t1) > limit
        r.ok = abs(t0) < np.inf and abs(t1) < np.inf
        if r.ok:
            r.torque[0], r.torque[1] = min(max(t0, -limit), limit), min(max(t1, -limit), limit)
        else:
            r.torque[0] = r.torque[1] = 0.0
    return active


@jit
def _observer(
    resetting,
    now,
    records,
    ep,
    step,
    physics_ok,
    sensordata,
    adr,
    noise_block,
    noise_pos,
    filtered,
    delay_line,
    head,
    period,
    force_limit,
    weights,
    decide_at_contact,
    tare,
    history,
):
    """After MuJoCo's step: each active env's measurement, sensor, contact, references, observation,
    reward and episode end.  At a reset (``resetting``) the sensor settles and nothing advances.

    ``physics_ok`` (N,) is False where MuJoCo went unstable; ``head`` (N,) each env's newest delay-line
    entry (per env: an env that stops within a step keeps its own).  With ``decide_at_contact`` an env
    that first senses contact stops stepping for this step.  With ``tare`` the readings are tared: until
    contact each env averages its readings that read no load (``ep.tare``, within :data:`NOISE_BAND` noise
    deviations of the offset) and subtracts that mean from every reading.
    ``history`` (N, k, 6) holds each env's last k sensed forces and tip states, newest first
    (``HISTORY_ENTRIES``); at a reset every lag holds the first measurement.  Returns whether any env
    is still active.
    """
    any_active = False
    for i in range(now.shape[0]):
        r = step[i]
        if not r.active:
            continue
        x, e = now[i], ep[i]
        q1, q2, qd1, qd2, px, py, vx, vy, f0, f1 = physics.sensors_at(sensordata[i], adr, e.wall_stiffness, e.normal)
        if not resetting and not (r.ok and physics_ok[i] and abs(qd1) < MAX_JOINT_RATE and abs(qd2) < MAX_JOINT_RATE):
            r.unstable = True  # this env keeps its last (finite) record
            r.active = False
            continue
        lags = history.shape[1]
        if lags > 0 and not resetting:  # the previous step's measurement moves into the history
            for j in range(lags - 1, 0, -1):
                for m in range(6):
                    history[i, j, m] = history[i, j - 1, m]
            h = history[i, 0]
            h[0], h[1], h[2], h[3] = x.sensed[0], x.sensed[1], x.position[0], x.position[1]
            h[4], h[5] = x.velocity[0], x.velocity[1]
        x.q[0], x.q[1], x.qdot[0], x.qdot[1] = q1, q2, qd1, qd2
        x.position[0], x.position[1], x.velocity[0], x.velocity[1] = px, py, vx, vy
        x.wall_force[0], x.wall_force[1] = f0, f1
        if resetting:
            s0, s1 = sensor.settle_at(
                i, f0, f1, e.bias[0], e.bias[1], e.noise_std, noise_block, noise_pos, filtered, delay_line
            )
        else:
            head[i] = (head[i] + 1) % delay_line.shape[1]
            s0, s1 = sensor.sense_at(
                i,
                f0,
                f1,
                e.bias[0],
                e.bias[1],
                e.noise_std,
                e.alpha,
                e.delay,
                noise_block,
                noise_pos,
                filtered,
                delay_line,
                head[i],
            )
            e.step_count += 1
        if tare:
            # until contact, the running mean of the readings that read no load (the sensor's offset): a
            # reading more than NOISE_BAND noise deviations above the offset so far, along the normal, is
            # the start of the load the contact threshold lets through, and is left out
            excess = (s0 - e.tare[0]) * e.normal[0] + (s1 - e.tare[1]) * e.normal[1]
            if not e.force_phase and (e.tare_count == 0 or excess <= NOISE_BAND * e.noise_std):
                e.tare_count += 1
                w = 1.0 / e.tare_count
                e.tare[0] += w * (s0 - e.tare[0])
                e.tare[1] += w * (s1 - e.tare[1])
            s0, s1 = s0 - e.tare[0], s1 - e.tare[1]
        x.sensed[0], x.sensed[1] = s0, s1
        t = e.step_count * period
        x.time = t
        x.contact = s0 * e.normal[0] + s1 * e.normal[1] > e.contact_level
        first_contact = x.contact and not e.force_phase
        if first_contact:
            e.force_phase = True
            e.contact_time = t
        x.fd_normal = tasks.references_at(
            t,
            e.contact_time,
            e.force_phase,
            e.force_target,
            e.target,
            e.normal,
            e.tangent,
            e.task,
            x.xd,
            x.xd_dot,
            x.xd_ddot,
            x.fd,
            x.fd_dot,
        )
        # the observation: ∫ef advances one control period (at a reset it starts at 0)
        o = x.obs
        for k in range(2):
            ef = x.fd[k] - x.sensed[k]
            x.integral[k] = 0.0 if resetting else x.integral[k] + ef * period
            # the bumpless integral term Σ kfi ef T, with the gains of the step that produced ef
            x.law_integral[k] = 0.0 if resetting else x.law_integral[k] + e.gains[2] * ef * period
            o[OBS_Q + k] = (x.q[k] + np.pi) % (2.0 * np.pi) - np.pi  # wrapped to [−π, π)
            o[OBS_Q_DOT + k], o[OBS_X + k], o[OBS_X_DOT + k] = x.qdot[k], x.position[k], x.velocity[k]
            o[OBS_X_DES + k], o[OBS_X_DOT_DES + k], o[OBS_X_DDOT_DES + k] = x.xd[k], x.xd_dot[k], x.xd_ddot[k]
            o[OBS_F + k], o[OBS_F_DES + k], o[OBS_F_DOT_DES + k] = x.sensed[k], x.fd[k], x.fd_dot[k]
            o[OBS_EF + k], o[OBS_INT_EF + k] = ef, x.integral[k]
        o[OBS_CONTACT] = 1.0 if x.contact else 0.0
        x.torque[0], x.torque[1], x.clipped = r.torque[0], r.torque[1], r.clipped
        row = records[i]  # RECORD_COLUMNS' layout
        row[0] = t
        for k in range(2):
            row[1 + k], row[3 + k], row[5 + k] = x.sensed[k], x.wall_force[k], x.fd[k]
            row[7 + k], row[9 + k], row[11 + k] = x.position[k], x.xd[k], x.torque[k]
        row[13] = 1.0 if x.contact else 0.0
        row[14] = 1.0 if x.clipped else 0.0
        if resetting:
            for j in range(lags):
                h = history[i, j]
                h[0], h[1], h[2], h[3], h[4], h[5] = s0, s1, px, py, vx, vy
            continue
        # the reward and the episode end use the true force, in the wall's frame
        normal_force = f0 * e.normal[0] + f1 * e.normal[1]
        goal = x.fd_normal if e.force_phase else e.force_target  # before contact: the target
        e_t = (x.xd[0] - px) * e.tangent[0] + (x.xd[1] - py) * e.tangent[1]
        terms = reward.reward_terms_at(
            normal_force, goal, e.force_target, e_t, r.torque[0], r.torque[1], e.force_phase, weights
        )
        for j in range(3):
            r.terms[j] += terms[j]
        r.count += 1
        r.unsafe = normal_force > force_limit
        r.truncated = e.step_count >= e.episode_steps
        r.active = not (r.unsafe or r.truncated or (decide_at_contact and first_contact))
        any_active = any_active or r.active
    return any_active


def split_records(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Flat record rows (..., RECORD_WIDTH) as the record's fresh arrays: time (...), the 2-vectors (..., 2),
    contact and clipped bool (...)."""
    out = {}
    for key, cols in RECORD_COLUMNS.items():
        if key in ("contact", "clipped"):
            out[key] = rows[..., cols.start] > 0.5
        elif key == "time":
            out[key] = rows[..., 0].copy()
        else:
            out[key] = rows[..., cols].copy()
    return out


@dataclass
class StepResult:
    """What :meth:`ContactForceCore.step` returns for the N envs: arrays of its own (views of the step's
    fresh per-env record, never reused by a later step).

    Attributes:
        observation: (N, n_obs) float32, fresh.
        reward: (N,) float64: the mean over the step's control steps of the per-control-step
            reward, plus the termination penalty on a terminating step.
        terminated, truncated, sim_unstable, unsafe_force: (N,) bool.
        reward_terms: (N, 4): force, position, torque, termination (they sum to ``reward``).
        substeps: a copy of the flat ``records`` after every control step executed, when recording
            was asked for (``ContactForceCore.record_of`` turns one into a record).
        substep_count: (N,) control steps each env executed in this step.
    """

    observation: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    sim_unstable: np.ndarray
    unsafe_force: np.ndarray
    reward_terms: np.ndarray
    substeps: list[np.ndarray] | None
    substep_count: np.ndarray


class ContactForceCore:
    """N environments of ContactForce-v0 on one batched simulation.

    Args:
        config: the validated arguments (:func:`rcforce_gym.config.make_config`).
        num_envs: N.
        nthread: threads of MuJoCo's batch executor; None = 1 for N = 1, else every core.
    """

    def __init__(
        self,
        config: EnvConfig,
        num_envs: int = 1,
        nthread: int | None = None,
        env_options: list[dict[str, Any]] | None = None,
    ):
        self.config = c = config
        self.num_envs = n = int(num_envs)
        self.env_options = self._check_env_options(env_options)
        self.physics = ArmWallPhysics(n, c.physics_timestep, c.integrator, nthread)
        self.period = c.control_period
        self.torque_max = c.torque_limit if c.torque_limit is not None else actions.TORQUE_ACTION_MAX
        #: N m of a torque action of 1: the correction's scale on the servo, or the raw range
        self.torque_action_scale = self.torque_max if c.torque_base == "none" else c.torque_scale
        self.dispatch = dispatch(c)
        self._weights = c.reward_weights.as_array()
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.params: dict[str, np.ndarray] = {}  # the episode's physical parameters, (N,) or (N, 2)
        for key in EPISODE_KEYS:
            value = c.fixed[key]
            if key == "force_bias":
                self.params[key] = np.tile(np.asarray(value, dtype=float), (n, 1))
            elif key == "sensor_delay":
                self.params[key] = np.full(n, int(value), dtype=np.int64)
            elif key == "task":
                self.params[key] = np.full(n, value, dtype=object)
            elif key in _OFF_IS_INF:
                self.params[key] = np.full(n, np.inf if value is None else float(value))
            else:
                self.params[key] = np.full(n, float(value))
        self.start = np.tile(np.asarray(START_POSITION, dtype=float), (n, 1))
        self.sensor = sensor.SensorState.empty(n, EPISODE_PARAMETERS["sensor_delay"].high, NOISE_BLOCK)
        self.needs_reset = np.ones(n, dtype=bool)
        self.now = np.zeros(n, dtype=NOW_DTYPE)
        #: (N, RECORD_WIDTH) the latest control step's record of each env, flat (RECORD_COLUMNS)
        self.records = np.zeros((n, RECORD_WIDTH))
        self.ep = np.zeros(n, dtype=EPISODE_DTYPE)
        self.ep["gains"] = _PAPER_GAINS
        #: (N, k, 6) each env's last k control steps' sensed force and tip state, newest first (HISTORY_ENTRIES)
        self.history = np.zeros((n, c.observe_history, len(HISTORY_ENTRIES)))
        self._refresh_derived(np.arange(n))
        self._bind_kernel_arguments()

    def _bind_kernel_arguments(self) -> None:
        """The kernels' other arguments: live MuJoCo arrays, the sensor state and constants."""
        c, p, g, s = self.config, self.physics, self.config.position_gains, self.sensor
        self._control_args = (p.sparse_mass, p.mass_index, p.bias, *p.link_lengths, g.ka, g.kv, g.kp)
        self._observe_args = (
            p.sensordata,
            p.sensor_addresses,
            s.noise_block,
            s.noise_pos,
            s.filtered,
            s.delay_line,
            s.head,
        )
        self._observe_constants = (self.period, c.force_limit, self._weights, c.decide_at_contact, c.tare_force,
                                   self.history)  # fmt: skip
        # the kernels' entry points for these arguments' types (no per-call type dispatch)
        n, example = self.num_envs, np.zeros(self.num_envs, dtype=STEP_DTYPE)
        self._all = np.ones(n, dtype=bool)
        self._begin = bind(_begin, example, self._all, self.needs_reset, np.zeros((n, c.n_actions)), self.dispatch,
                           self.ep, c.residual_scale, self.torque_action_scale, g.ka, g.kv, g.kp)  # fmt: skip
        self._controller = bind(_controller, self.dispatch, c.residual_scale, c.residual_contact_scale, self.now,
                                self.ep, example, *self._control_args)  # fmt: skip
        self._observer = bind(_observer, False, self.now, self.records, self.ep, example, self._all,
                              *self._observe_args, *self._observe_constants)  # fmt: skip
        self._end = bind(_end, example, c.reward_weights.termination, self.needs_reset)

    #: attributes rebuilt after unpickling: the batch's live arrays and compiled entry points
    _UNPICKLED = ("_control_args", "_observe_args", "_observe_constants", "_all", "_begin", "_controller", "_observer",
                  "_end")  # fmt: skip

    def __getstate__(self):
        state = self.__dict__.copy()
        for key in self._UNPICKLED:
            del state[key]  # the physics rebuilds its live arrays when unpickled; the kernels are bound again
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_kernel_arguments()

    # --- views by name ----------------------------------------------------------------------------
    @property
    def normal(self) -> np.ndarray:
        """Each env's wall normal (N, 2)."""
        return self.ep["normal"]

    @property
    def tangent(self) -> np.ndarray:
        """Each env's wall tangent (N, 2)."""
        return self.ep["tangent"]

    @property
    def force_phase(self) -> np.ndarray:
        """(N,) bool: contact has been sensed in this episode."""
        return self.ep["force_phase"]

    @property
    def contact_time(self) -> np.ndarray:
        """(N,) s: when contact was first sensed (meaningful where ``force_phase``)."""
        return self.ep["contact_time"]

    @property
    def step_count(self) -> np.ndarray:
        """(N,) control steps since each env's reset."""
        return self.ep["step_count"]

    @property
    def gains(self) -> np.ndarray:
        """(N, 3) the gains-mode law's kfp, kfv, kfi."""
        return self.ep["gains"]

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of every observation entry: ``OBSERVATION_NAMES``, then with ``observe_loop`` the loop's,
        then with ``observe_history`` the history's (:func:`history_names`)."""
        c = self.config
        return observation_names(c.observe_loop, c.observe_history)

    def observation(self) -> np.ndarray:
        """(N, n_obs) float32, a fresh copy: each env's latest observation (with ``observe_loop``, the
        loop's entries appended, then with ``observe_history`` the history, newest first)."""
        c = self.config
        if not (c.observe_loop or c.observe_history):
            return self.now["obs"].copy()
        parts = [self.now["obs"]]
        if c.observe_loop:  # the loop's entries, from the episode's own parameters
            parts.append(np.column_stack((np.full(len(self.ep), self.period), self.ep["delay"], self.ep["alpha"])))
        if c.observe_history:
            parts.append(self.history.reshape(self.num_envs, -1))
        return np.concatenate(parts, axis=1, dtype=np.float32)

    # --- per-episode parameters ------------------------------------------------------------------
    def _refresh_derived(self, ids) -> None:
        """The kernels' per-episode values of envs ``ids``, from their physical parameters."""
        p, e = self.params, self.ep
        normal, tangent = wall_axes(p["wall_normal_angle"][ids])
        e["normal"][ids], e["tangent"][ids] = normal, tangent
        e["target"][ids] = reference_target(p["wall_normal_angle"][ids])
        e["force_target"][ids] = p["force_target"][ids]
        e["contact_level"][ids] = self.config.contact_threshold + NOISE_BAND * p["force_noise_std"][ids]
        e["stiffness_estimate"][ids] = p["stiffness_estimate"][ids]
        e["wall_stiffness"][ids] = p["wall_stiffness"][ids]
        e["noise_std"][ids] = p["force_noise_std"][ids]
        e["bias"][ids] = p["force_bias"][ids]
        e["alpha"][ids] = sensor.filter_coefficient(p["force_filter_hz"][ids], self.period)
        e["delay"][ids] = p["sensor_delay"][ids]
        tasks_ = [TASKS[name] for name in p["task"][ids]]
        e["task"][ids] = [t.parameters for t in tasks_]
        e["episode_steps"][ids] = [round(t.duration * self.config.control_frequency) for t in tasks_]
        e["torque_limit"][ids] = p["torque_limit"][ids]
        if self.dispatch.margin:
            c = self.config
            for i in np.atleast_1d(ids):
                e["wf_top"][i] = margin_table(
                    e["stiffness_estimate"][i],
                    c.gains_stiffness_margin,
                    self.period,
                    int(e["delay"][i]),
                    e["alpha"][i],
                    c.position_gains,
                )
        self.noisy = p["force_noise_std"] > 0
        self.any_noise = bool(self.noisy.any())

    def _set_base_gains(self, ids) -> None:
        """The "poles" base (residual or torque): the law of the gains action ``poles_base_action`` on each env's
        K̂e (and, with ``gains_stiffness_margin``, its loop's pole box), fixed for the episode."""
        c, g, e = self.config, self.config.position_gains, self.ep
        for i in np.atleast_1d(ids):
            top = e["wf_top"][i] if self.dispatch.margin else None
            e["gains"][i] = actions.action_to_pole_gains(
                c.poles_base_action, e["stiffness_estimate"][i], g.ka, g.kv, g.kp, top
            )

    def _check_env_options(self, env_options) -> list[dict[str, Any]]:
        """Per-env options (one dict per env, applied at every reset of that env), checked now."""
        if env_options is None:
            return [{} for _ in range(self.num_envs)]
        env_options = [dict(o or {}) for o in env_options]
        if len(env_options) != self.num_envs:
            raise ValueError(f"env_options must hold one dict per env ({self.num_envs}), got {len(env_options)}")
        for i, opts in enumerate(env_options):
            _refuse_unknown(opts, f"env_options[{i}]")
            for key, value in opts.items():
                _check_option(f"env_options[{i}][{key!r}]", key, value)
        return env_options

    def _episode_values(self, i: int, options: dict[str, Any]) -> tuple[dict[str, Any], np.ndarray]:
        """Env i's parameters for a new episode: fixed, drawn (the config's ``randomize``, or this env's
        own ``randomize`` option), overridden (its ``env_options``, then this reset's ``options``)."""
        c = self.config
        merged = {**self.env_options[i], **{k: _for_env(k, v, i, self.num_envs) for k, v in options.items()}}
        randomize = merged.pop("randomize", None)
        ranges = (
            c.ranges if randomize is None else _ranges(_check_option("options['randomize']", "randomize", randomize))
        )
        values, start = draw(self.rngs[i], ranges, c.fixed, START_POSITION)
        for key, v in merged.items():
            checked = _check_option(f"options[{key!r}]", key, v)
            if key == "start_position":
                start = np.asarray(checked, dtype=float)
            else:
                values[key] = checked
        where = "reset options" if merged else ""
        check_combination(values, c.force_limit, c.contact_threshold, where=where)
        normal = wall_axes(values["wall_normal_angle"])[0]
        if normal @ (start - (values["wall_position"], WALL_PIVOT_HEIGHT)) >= 0.0:
            raise ValueError(
                f"{where or 'reset'}: the start {tuple(np.round(start, 4))} m must lie in front of the wall"
            )
        return values, start

    # --- reset ------------------------------------------------------------------------------------
    def reset(self, ids=None, seeds=None, options: dict[str, Any] | None = None) -> None:
        """Start new episodes in envs ``ids`` (None = all); the results are in ``now``.

        Args:
            ids: env indices.
            seeds: None (each env's generator continues; a new one from OS entropy if it has none),
                or one int or None per env of ``ids``: that env's generator restarts from it.
            options: per-episode overrides of the physical parameters (keys of
                :data:`rcforce_gym.parameters.EPISODE_PARAMETERS`, plus ``start_position`` and
                ``randomize``, which replaces the configuration's randomization for those envs), a
                scalar for every env or a sequence with one value per env of the whole batch.
                Validated like the constructor's arguments; nothing changes if one is invalid.
        """
        n = self.num_envs
        ids = np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64)
        options = dict(options or {})
        _refuse_unknown(options, "reset options")
        # draw on new or saved generators, so that an invalid option leaves every env as it was
        rngs = list(self.rngs)
        for j, i in enumerate(ids):
            seed = None if seeds is None else seeds[j]
            if seed is not None or rngs[i] is None:
                rngs[i] = seeding.np_random(seed)[0]
        states = {int(i): rngs[i].bit_generator.state for i in ids}
        old_rngs, self.rngs = self.rngs, rngs
        try:
            values, starts = zip(*(self._episode_values(int(i), options) for i in ids))
            qpos = inverse_kinematics(np.array(starts))
        except ValueError:
            for i, state in states.items():
                rngs[i].bit_generator.state = state
            self.rngs = old_rngs
            raise
        p = self.params
        for key in EPISODE_KEYS:
            p[key][ids] = [np.inf if (key in _OFF_IS_INF and v[key] is None) else v[key] for v in values]
        self.start[ids] = starts
        self._refresh_derived(ids)
        point = np.stack([p["wall_position"][ids], np.full(len(ids), WALL_PIVOT_HEIGHT)], axis=-1)
        self.physics.set_walls(ids, point, p["wall_normal_angle"][ids], p["wall_stiffness"][ids])
        self.physics.set_state(ids, qpos, np.zeros((len(ids), 2)))
        e = self.ep
        e["step_count"][ids] = 0
        e["tare"][ids] = 0.0
        e["tare_count"][ids] = 0
        e["contact_time"][ids] = 0.0
        e["force_phase"][ids] = False
        e["gains"][ids] = _PAPER_GAINS
        if self.dispatch.episode_base_law:
            self._set_base_gains(ids)
        self.sensor.noise_pos[ids] = NOISE_BLOCK  # a fresh block at the first noisy reading
        self.needs_reset[ids] = False
        # the first reading: the sensor settles on it
        step = np.zeros(n, dtype=STEP_DTYPE)
        step["active"][ids] = True
        step["ok"][ids] = True
        self._refill_noise(step["active"])
        self._observe(True, step, step["ok"].copy())  # a contiguous copy: the kernel's argument types

    # --- one control step -------------------------------------------------------------------------
    def _refill_noise(self, active: np.ndarray) -> None:
        """A new block of standard normals for every active noisy env that has used up its block."""
        if not self.any_noise:
            return
        s = self.sensor
        for i in np.flatnonzero(active & self.noisy & (s.noise_pos >= NOISE_BLOCK)):
            s.noise_block[i] = self.rngs[i].standard_normal((NOISE_BLOCK, 2))
            s.noise_pos[i] = 0

    def _control(self, step: np.ndarray) -> int:
        """The force laws and servos of the active envs; returns how many are active."""
        c = self.config
        return self._controller(self.dispatch, c.residual_scale, c.residual_contact_scale, self.now, self.ep, step,
                         *self._control_args)  # fmt: skip

    def _observe(self, resetting: bool, step: np.ndarray, physics_ok: np.ndarray) -> bool:
        return self._observer(resetting, self.now, self.records, self.ep, step, physics_ok, *self._observe_args,
                              *self._observe_constants)  # fmt: skip

    def record_of(self, records: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The per-control-step record (``RECORD_KEYS``) of flat ``records`` (default: the latest), fresh arrays."""
        return split_records(self.records if records is None else records)

    def step(self, action: np.ndarray, record: bool = False, skip: np.ndarray | None = None,
             on_control_step: Callable[[np.ndarray], None] | None = None) -> StepResult:  # fmt: skip
        """Advance every env by ``frame_skip`` control steps under ``action`` (N, n_act).

        ``action`` must be finite (the faces validate it); values outside [−1, 1] are clipped and
        flagged.  An env that ends within the frame skip stops there.  Envs whose episode has
        ended must be reset before they step again.  Envs in the mask ``skip`` (N,) do not move:
        their observation stays and their reward is 0 (a vector env's autoreset step).
        With ``record`` the result holds a copy of the flat ``records`` after every control step; a
        recorder that reads them in place passes ``on_control_step``, called with them after each.
        """
        c, n = self.config, self.num_envs
        stepping = self._all if skip is None else ~np.asarray(skip, dtype=bool)
        step = np.zeros(n, dtype=STEP_DTYPE)
        g = c.position_gains
        action = np.ascontiguousarray(action, dtype=np.float64)
        if self._begin(step, stepping, self.needs_reset, action, self.dispatch, self.ep, c.residual_scale,
                       self.torque_action_scale, g.ka, g.kv, g.kp):  # fmt: skip
            raise RuntimeError(
                f"envs {np.flatnonzero(self.needs_reset & stepping).tolist()} must be reset before they step"
            )
        substeps = [] if record else None
        for _ in range(c.frame_skip):
            active_count = self._control(step)
            active = step["active"]
            ok = self.physics.step(step["torque"], c.substeps, None if active_count == n else np.flatnonzero(active))
            self._refill_noise(active)
            running = self._observe(False, step, ok)
            if substeps is not None:
                substeps.append(self.records.copy())
            if on_control_step is not None:  # a recorder reads the record rows in place
                on_control_step(self.records)
            if not running:
                break
        self._end(step, c.reward_weights.termination, self.needs_reset)
        return StepResult(self.observation(), step["reward"], step["terminated"], step["truncated"], step["unstable"],
                          step["unsafe"], step["reward_terms"], substeps, step["count"])  # fmt: skip
