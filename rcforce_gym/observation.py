"""The observation's layout: every entry's name and index, in the order the kernels write them.

The base observation (:data:`OBSERVATION_NAMES`) is written by the observer kernel
(:mod:`.kernels`) into each env's ``now.obs``; ``observe_loop`` appends the loop's entries
(:data:`LOOP_OBSERVATION_NAMES`) and ``observe_history=k`` the last k control steps'
(:func:`history_names`), newest first.  Units are SI and given beside each name.
"""

from __future__ import annotations

import numpy as np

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
#: Longest observation history (control steps) the environment keeps.
MAX_HISTORY = 100


def history_names(steps: int) -> tuple[str, ...]:
    """Names of the history's entries: ``f_x_lag1`` ... ``y_dot_lag{steps}`` (lag j: j control steps ago)."""
    return tuple(f"{name}_lag{j}" for j in range(1, steps + 1) for name in HISTORY_ENTRIES)


#: With ``observe_drive=True``, entries appended to the observation (after the loop's and the history's): the state of
#: the controller's own loop that one observation does not show, each known on hardware (docs/reference.md's
#: Observation Space gives each one's source).  The last action has one entry per action dimension.
DRIVE_OBSERVATION_NAMES = (
    "tau_1", "tau_2",        # the drives' torque commands of the last control period (after their limits), N m
    "last_action",           # the last action, clipped to [−1, 1] (one entry per dimension: last_action_0 …)
    "f_dot_x", "f_dot_y",    # the sensed force's rate over the last control period, N/s
    "time_since_contact",    # since the sensed contact, s (0 before it), held at TIME_SINCE_CONTACT_CAP
    "stiffness_identified",  # the wall's stiffness fitted online (rcforce_gym.identification), N/m; K̂e until ready
)  # fmt: skip


#: s: the drive observation's time since contact stops there (the impact's 100 ms and the settling after it): the hold
#: beyond looks alike, so a policy trained on episodes that end soon after the touch (``end_after_contact``) meets no
#: time it has not seen
TIME_SINCE_CONTACT_CAP = 0.25
#: the drive observation's torque commands (N m) and identified stiffness (N/m) are clipped to ± these
DRIVE_TORQUE_BOUND, DRIVE_STIFFNESS_BOUND = 1.0e6, 1.0e6


def drive_names(n_actions: int) -> tuple[str, ...]:
    """Names of the drive observation's entries for an action of ``n_actions`` dimensions."""
    out: list[str] = []
    for name in DRIVE_OBSERVATION_NAMES:
        out += [f"last_action_{k}" for k in range(n_actions)] if name == "last_action" else [name]
    return tuple(out)


def drive_columns(now, ep, n_actions: int) -> list:
    """The drive observation's columns (``DRIVE_OBSERVATION_NAMES``) of a core's ``now`` and ``ep`` records, each
    within its bound: the torque commands and the identified stiffness clipped, the time since contact held."""
    since = np.minimum(np.where(ep["force_phase"], now["time"] - ep["contact_time"], 0.0), TIME_SINCE_CONTACT_CAP)
    return [np.clip(now["torque"], -DRIVE_TORQUE_BOUND, DRIVE_TORQUE_BOUND), ep["last_action"][:, :n_actions],
            now["force_rate"], since[:, None], np.clip(now["identified"], 0.0, DRIVE_STIFFNESS_BOUND)[:, None]]  # fmt: skip


def observation_names(observe_loop: bool = False, observe_history: int = 0, observe_drive: bool = False,
                      n_actions: int = 2) -> tuple[str, ...]:  # fmt: skip
    """Every observation entry's name: ``OBSERVATION_NAMES``, the loop's, the history's, the drive's."""
    return (OBSERVATION_NAMES + (LOOP_OBSERVATION_NAMES if observe_loop else ()) + history_names(observe_history)
            + (drive_names(n_actions) if observe_drive else ()))  # fmt: skip
