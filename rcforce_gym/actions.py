"""Action mappings: an action in [−1, 1]ⁿ to a physical command, and back (pure functions).

| mode | shape | command | mapping |
|---|---|---|---|
| residual | (…, 2) | v of eq. 7, N | v = v_s sinh(a asinh(v_max / v_s)), v_s = 20 N, v_max = 3e4 N |
| torque | (…, 2) | joint torques, N m | τ = a τ_max |
| gains | (…, 3) | kfp (1), kfv (s), kfi (1/s) | log-uniform on GAIN_RANGES; a = 0 is the paper's gains |
"""

from __future__ import annotations

import math

import numpy as np
from numba import vectorize

from ._jit import jit

#: Largest |v| (N) in residual mode; the paper's law peaks near 2.0e4 N on the default scenario.
RESIDUAL_V_MAX = 3.0e4
#: Scale (N) of the residual mapping's linear region around v = 0.
RESIDUAL_V_SOFT = 20.0
#: Largest |τ| (N m) in torque mode when ``torque_limit`` is None.
TORQUE_ACTION_MAX = 100.0
#: Gains mode ranges (kfp (1), kfv (s), kfi (1/s)): a decade either side of the paper's gains,
#: log-uniform, so action 0 is the paper's (1000, 5, 6000).
GAIN_RANGES = ((100.0, 1.0e4), (0.5, 50.0), (600.0, 6.0e4))

_RESIDUAL_K = float(np.arcsinh(RESIDUAL_V_MAX / RESIDUAL_V_SOFT))
_LOG_GAIN_LOW, _LOG_GAIN_HIGH = (np.ascontiguousarray(v) for v in np.log(np.array(GAIN_RANGES)).T)
ACTION_DIMS = {"residual": 2, "torque": 2, "gains": 3}


@vectorize(["float64(float64)"], cache=True)
def action_to_v(action):
    """Residual action → v (N): v = v_s sinh(a asinh(v_max / v_s)); a ufunc."""
    return RESIDUAL_V_SOFT * math.sinh(action * _RESIDUAL_K)


@vectorize(["float64(float64)"], cache=True)
def v_to_action(v):
    """Inverse of :func:`action_to_v`; |v| > 3e4 N maps outside [−1, 1] (and is clipped); a ufunc."""
    return math.asinh(v / RESIDUAL_V_SOFT) / _RESIDUAL_K


def action_to_torque(action, torque_max: float) -> np.ndarray:
    """Torque action → joint torques (N m)."""
    return np.asarray(action, dtype=float) * torque_max


def torque_to_action(torque, torque_max: float) -> np.ndarray:
    """Inverse of :func:`action_to_torque`."""
    return np.asarray(torque, dtype=float) / torque_max


@jit
def gain_at(k, action):
    """Gain k (0: kfp, 1: kfv, 2: kfi) of a gains action component, log-uniform on ``GAIN_RANGES[k]``."""
    return math.exp(_LOG_GAIN_LOW[k] + (action + 1.0) * 0.5 * (_LOG_GAIN_HIGH[k] - _LOG_GAIN_LOW[k]))


@jit
def _gains(actions):
    out = np.empty(actions.shape)
    for i in range(actions.shape[0]):
        for k in range(3):
            out[i, k] = gain_at(k, actions[i, k])
    return out


def action_to_gains(action) -> np.ndarray:
    """Gains action (…, 3) → (kfp, kfv, kfi), log-uniform on ``GAIN_RANGES``."""
    a = np.asarray(action, dtype=float)
    return _gains(np.ascontiguousarray(a.reshape(-1, 3))).reshape(a.shape)


def gains_to_action(gains) -> np.ndarray:
    """Inverse of :func:`action_to_gains`; gains must be positive."""
    return 2.0 * (np.log(np.asarray(gains, dtype=float)) - _LOG_GAIN_LOW) / (_LOG_GAIN_HIGH - _LOG_GAIN_LOW) - 1.0
