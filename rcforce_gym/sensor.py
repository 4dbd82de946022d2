"""The force/torque sensor model: bias, white noise, saturation, a first-order low-pass, a pure delay.

Everything works on N sensors at once (a leading axis).  Once per control step the sensor reads
the true force f (N, 2) the tip exerts on the wall and reports

    raw_k      = saturate(f_k + b + n_k)                     bias b, white noise n_k ~ N(0, σ²), ±range
    filtered_k = filtered_{k-1} + α (raw_k − filtered_{k-1})  α = 1 − exp(−2π f_c T)
    sensed_k   = filtered_{k-d}                              d control steps of pure delay

α is the exact discretisation of the first-order low-pass 1 / (1 + s / (2π f_c)) for an input held
over each control period T (α = 1 when the filter is off).  The order follows a real F/T sensor:
the strain gauges carry the offset and the noise and saturate at the range, the sensor's
electronics filter, and the reading reaches the controller after the bus delay.  At reset the
filter and the delay line hold the first reading, so the sensor starts settled.  The controller's
pipeline may then tare the reading (``tare_force``): it subtracts the offset it estimated, and what it
reports stays within the range too (:func:`saturate`): a saturated reading less a negative offset
would otherwise read more than any reading the gauges can give.

The state lives in :class:`SensorState`; :func:`sense_at` advances one sensor (the environment's
core calls it per env), :func:`sensor_step` N of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, stage

#: Range (N) of the force sensor per axis; readings saturate there, as a real F/T sensor's do.
SENSOR_RANGE = 1.0e4
#: Noise deviations a reading may lie above the offset and still read no load: the contact level's margin
#: over the threshold, and the band the tare averages.  The deviation is the sensor's rated noise figure
#: (``force_noise_rating``), or without one v0's rule, the episode's ``force_noise_std``; on a sensor with
#: no noise the tare then averages only readings equal to the offset, and is nothing on a clean one.
NOISE_BAND = 3.0


def filter_coefficient(cutoff_hz, period: float) -> np.ndarray:
    """α = 1 − exp(−2π f_c T) (N,) of the discretised first-order low-pass; 1 where the cutoff is inf (off)."""
    fc = np.asarray(cutoff_hz, dtype=float)
    on = np.isfinite(fc)
    return np.where(on, -np.expm1(-2.0 * np.pi * np.where(on, fc, 0.0) * period), 1.0)


@dataclass
class SensorState:
    """Per-sensor state: filter output (N, 2), delay line (N, max_delay + 1, 2), noise block.

    ``noise_block[i, noise_pos[i]]`` is sensor i's next standard-normal pair; the caller refills
    a block from the env's generator when its position reaches the block's end.  ``head[i]`` is
    the index of the newest entry of sensor i's delay line (each advances with its own env's
    control steps).
    """

    filtered: np.ndarray
    delay_line: np.ndarray
    noise_block: np.ndarray
    noise_pos: np.ndarray
    head: np.ndarray

    @classmethod
    def empty(cls, num: int, max_delay: int, noise_block: int) -> SensorState:
        return cls(
            np.zeros((num, 2)),
            np.zeros((num, max_delay + 1, 2)),
            np.zeros((num, noise_block, 2)),
            np.full(num, noise_block, dtype=np.int64),
            np.zeros(num, dtype=np.int64),
        )


@jit
def saturate(value):
    """``value`` (N) within the sensor's range, ±:data:`SENSOR_RANGE`: the gauges' raw reading, and what the
    pipeline reports after it tares a reading (a saturated reading less the offset reads the range: the gauges
    only say the load is at least that)."""
    return min(max(value, -SENSOR_RANGE), SENSOR_RANGE)


@jit
def _raw_at(i, f0, f1, bias0, bias1, noise_std, noise_block, noise_pos):
    """Env i's raw reading (N, 2 values): true force + bias + noise, saturated; its noise advances."""
    raw0, raw1 = f0 + bias0, f1 + bias1
    if noise_std > 0.0:
        raw0 += noise_std * noise_block[i, noise_pos[i], 0]
        raw1 += noise_std * noise_block[i, noise_pos[i], 1]
        noise_pos[i] += 1
    return saturate(raw0), saturate(raw1)


@jit
def sense_at(i, f0, f1, bias0, bias1, noise_std, alpha, delay, noise_block, noise_pos, filtered, delay_line, head):
    """Sensor i's reading (N, 2 values) of the true force (f0, f1) one control step on.

    Args:
        i: the sensor (row of the state arrays).
        f0, f1: the force the tip exerts on the wall, N.
        bias0, bias1: its offset, N; noise_std: its white-noise std, N; alpha: its low-pass
            coefficient (1 = off); delay: its delay, control steps (< the delay line's length).
        noise_block, noise_pos: standard normals (N, B, 2) and the next one's index (N,).
        filtered: low-pass state (N, 2); delay_line: (N, D + 1, 2); head: this step's newest index.

    The filter, the delay line and the noise position advance in place.
    """
    raw0, raw1 = _raw_at(i, f0, f1, bias0, bias1, noise_std, noise_block, noise_pos)
    if alpha >= 1.0:  # no filter: the reading itself (y + (raw − y) may differ from raw in the last bit)
        y0, y1 = raw0, raw1
    else:
        y0 = filtered[i, 0] + alpha * (raw0 - filtered[i, 0])
        y1 = filtered[i, 1] + alpha * (raw1 - filtered[i, 1])
    filtered[i, 0], filtered[i, 1] = y0, y1
    delay_line[i, head, 0], delay_line[i, head, 1] = y0, y1
    old = (head - delay) % delay_line.shape[1]
    return delay_line[i, old, 0], delay_line[i, old, 1]


@jit
def settle_at(i, f0, f1, bias0, bias1, noise_std, noise_block, noise_pos, filtered, delay_line):
    """Sensor i's first reading at a reset (N, 2 values): the filter and the whole delay line hold it."""
    raw0, raw1 = _raw_at(i, f0, f1, bias0, bias1, noise_std, noise_block, noise_pos)
    filtered[i, 0], filtered[i, 1] = raw0, raw1
    for j in range(delay_line.shape[1]):
        delay_line[i, j, 0], delay_line[i, j, 1] = raw0, raw1
    return raw0, raw1


@jit
def sensor_step(true_force, bias, noise_std, noise_block, noise_pos, alpha, filtered, delay_line, head, delay):
    """Advance N sensors one control step; return the sensed forces (N, 2), N, and the new head.

    Arrays as :func:`sense_at` takes them, per sensor: ``true_force`` and ``bias`` (N, 2),
    ``noise_std``, ``alpha`` and ``delay`` (N,); ``head`` is the current newest index.
    """
    n = true_force.shape[0]
    new_head = (head + 1) % delay_line.shape[1]
    sensed = np.empty((n, 2))
    for i in range(n):
        sensed[i, 0], sensed[i, 1] = sense_at(
            i,
            true_force[i, 0],
            true_force[i, 1],
            bias[i, 0],
            bias[i, 1],
            noise_std[i],
            alpha[i],
            delay[i],
            noise_block,
            noise_pos,
            filtered,
            delay_line,
            new_head,
        )
    return sensed, new_head


@stage
def tare_at(e, s0, s1):
    """The reading (s0, s1) less the tare, the sensor's offset, which it updates until contact: the
    running mean of the readings that read no load.  A reading more than the episode's band (NOISE_BAND
    times the configured noise figure) above the offset so far, along the normal, is the start of the
    load the contact threshold lets through, and is left out.  The tared reading stays within the sensor's range."""
    excess = (s0 - e.tare[0]) * e.normal[0] + (s1 - e.tare[1]) * e.normal[1]
    if not e.force_phase and (e.tare_count == 0 or excess <= e.tare_band):
        e.tare_count += 1
        w = 1.0 / e.tare_count
        e.tare[0] += w * (s0 - e.tare[0])
        e.tare[1] += w * (s1 - e.tare[1])
    return saturate(s0 - e.tare[0]), saturate(s1 - e.tare[1])


@stage
def detect_contact_at(x, e, t):
    """Contact from the sensed force (``x.sensed``) at time t (s): ``x.contact`` while the force along
    the normal exceeds the episode's contact level; the first contact starts the force phase.  Returns
    whether this is the first contact."""
    x.contact = x.sensed[0] * e.normal[0] + x.sensed[1] * e.normal[1] > e.contact_level
    first_contact = x.contact and not e.force_phase
    if first_contact:
        e.force_phase = True
        e.contact_time = t
    return first_contact
