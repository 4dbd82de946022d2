"""The spaces and input checks all three faces share: the observation space, action validation,
the number of envs and threads, and a vector reset's seeds.

The single env (:mod:`.env`), the vector env (:mod:`.vector`) and the SB3 adapter (:mod:`.sb3`)
sit side by side on the core (:mod:`.core`); none imports another, and each takes from here what
they have in common (the two Gymnasium faces share their setup and rendering too, :mod:`.faces`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from .observation import DRIVE_STIFFNESS_BOUND, DRIVE_TORQUE_BOUND, TIME_SINCE_CONTACT_CAP, observation_names
from .sensor import SENSOR_RANGE


def _bounds(*pairs):
    return {name: rng for names, rng in pairs for name in names}


#: Observation bounds and why they hold: angles are wrapped to [−π, π]; joint rates end the episode
#: above 200 rad/s, so the tip speed is below l1·200 + l2·400 = 600 m/s; positions lie within the
#: 2 m reach; the references are those of the tasks; the sensor saturates at ±1e4 N; fd is at most
#: 1.25 × 1000 N and ḟd at most 2π × 250 N/s; ∫ef over 4 s of |ef| ≤ 1.2e4 N stays below 1e5 N s.
OBSERVATION_BOUNDS = _bounds(
    (("q1", "q2"), (-np.pi, np.pi)),
    (("q1_dot", "q2_dot"), (-200.0, 200.0)),
    (("x", "y", "x_des", "y_des"), (-2.0, 2.0)),
    (("x_dot", "y_dot"), (-600.0, 600.0)),
    (("x_dot_des", "y_dot_des"), (-10.0, 10.0)),
    (("x_ddot_des", "y_ddot_des"), (-100.0, 100.0)),
    (("f_x", "f_y"), (-SENSOR_RANGE, SENSOR_RANGE)),
    (("f_des_x", "f_des_y"), (-2000.0, 2000.0)),
    (("f_dot_des_x", "f_dot_des_y"), (-1.0e4, 1.0e4)),
    (("ef_x", "ef_y"), (-2.0e4, 2.0e4)),
    (("int_ef_x", "int_ef_y"), (-1.0e5, 1.0e5)),
    (("contact",), (0.0, 1.0)),
    # observe_loop: the control period's and the delay's valid ranges; α of a first-order low-pass
    (("control_period",), (1.0e-4, 0.1)),
    (("sensor_delay",), (0.0, 100.0)),
    (("filter_alpha",), (0.0, 1.0)),
    # observe_drive: the core clips the torque commands and the identified stiffness to these; the last action is
    # clipped to [−1, 1]; the sensed force's rate is at most twice the sensor's range over the shortest period
    # (0.1 ms); the time since contact is held at its cap
    (("tau_1", "tau_2"), (-DRIVE_TORQUE_BOUND, DRIVE_TORQUE_BOUND)),
    (("last_action",), (-1.0, 1.0)),
    (("f_dot_x", "f_dot_y"), (-2.0e4 * SENSOR_RANGE, 2.0e4 * SENSOR_RANGE)),
    (("time_since_contact",), (0.0, TIME_SINCE_CONTACT_CAP)),
    (("stiffness_identified",), (0.0, DRIVE_STIFFNESS_BOUND)),
)


def _bound(name: str) -> tuple[float, float]:
    """An entry's bounds; a history entry (``f_x_lag3``) has its quantity's."""
    base = name.rsplit("_lag", 1)[0] if "_lag" in name else name
    base = "last_action" if base.startswith("last_action_") else base
    return OBSERVATION_BOUNDS[base]


def observation_space(observe_loop: bool = False, observe_history: int = 0, observe_drive: bool = False,
                      n_actions: int = 2) -> spaces.Box:  # fmt: skip
    """The single env's observation space: finite physical bounds, each one a guarantee; with
    ``observe_loop`` the loop's entries (``LOOP_OBSERVATION_NAMES``) follow, then with
    ``observe_history`` k the last k control steps' ``HISTORY_ENTRIES``, then with ``observe_drive`` the
    drive's entries (``DRIVE_OBSERVATION_NAMES``, the last action's ``n_actions``)."""
    names = observation_names(observe_loop, observe_history, observe_drive, n_actions)
    low = np.array([_bound(n)[0] for n in names], dtype=np.float32)
    high = np.array([_bound(n)[1] for n in names], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def validate_actions(action, shape: tuple[int, ...], mode: str, env_axis: bool = False) -> np.ndarray:
    """``action`` as a float64 array of ``shape``, or ValueError saying what was given.

    Only real numeric arrays pass (bool, int, float; not strings, objects, datetimes or masked
    arrays), and only finite values.  With ``env_axis`` the first axis indexes envs, and a
    non-finite value names its env.
    """
    if type(action) is np.ndarray and action.dtype.kind in "biuf" and action.shape == shape:  # the common case
        a = action.astype(np.float64)
        # one env's few entries: one Python sum (a NaN or an inf makes it non-finite; 6× numpy's); a batch: isfinite,
        # as fast as numpy's sum, which warns of an overflow on huge finite values
        if math.isfinite(sum(a.tolist())) if a.ndim == 1 else np.isfinite(a).all():
            return a
    if isinstance(action, np.ma.MaskedArray):
        raise ValueError(f"action must be a plain numeric array, not a masked array: {action!r}")
    try:  # a ragged nesting is no array (numpy refuses it in its own words)
        kind = np.asarray(action).dtype.kind if not isinstance(action, (str, bytes)) and action is not None else "U"
    except ValueError:
        kind = "O"
    if kind not in "biuf":
        raise ValueError(f"action must be a real numeric array of shape {shape}, got {action!r}")
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"action must be a real numeric array of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} in {mode!r} mode, got shape {a.shape}")
    finite = np.isfinite(a)
    if not finite.all():
        if env_axis:
            bad = np.flatnonzero(~finite.reshape(a.shape[0], -1).all(axis=1)).tolist()
            raise ValueError(f"action of envs {bad} is not finite: {a[bad]}; no env's state changed")
        raise ValueError(f"action must be finite, got {a}; the environment's state is unchanged")
    return a


def check_num_envs(num_envs: Any) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


def check_nthread(nthread: Any) -> int | None:
    if nthread is None:
        return None
    if isinstance(nthread, bool) or not isinstance(nthread, (int, np.integer)) or nthread < 1:
        raise ValueError(f"nthread must be None (every core) or an integer >= 1, got {nthread!r}")
    return int(nthread)


def seeds_for(seed, num_envs: int) -> list[int | None] | None:
    """Per-env seeds of a vector reset: s + i for an int s, a list as given, or None."""
    if seed is None:
        return None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed must be an int or a list of {num_envs} seeds (one per env), got {len(seeds)}")
    return seeds
