"""The metrics of docs/design.md §4, computed the same way for every policy from an episode's record.

An episode record is a dict of equal-length per-control-step arrays, built by :func:`make_record`
(:func:`record_from_infos` from a single env's ``info`` dicts, the batched rollout from a vector
env's).  Forces are the true force along the wall normal (N); the tangential error is the
reference error along the wall (m): x and y for the paper's wall.  Every metric is a float, or
None where it is undefined (no contact, never settled), so that no NaN reaches a saved file.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: settling band: ±2 % of the desired force (docs/design.md §4)
SETTLING_BAND = 0.02
#: steady-state window: the last 0.2 s of the episode (docs/design.md §4)
STEADY_STATE_WINDOW = 0.2
#: the force error is read one second after contact (paper §3.1: "after a period of one time unit")
ERROR_DELAY = 1.0

METRIC_NAMES = (
    "contact_time_s",
    "peak_force_N",
    "overshoot_pct",
    "force_error_1s_N",
    "settling_time_s",
    "steady_state_error_N",
    "steady_state_error_pct",
    "rms_force_error_N",
    "rms_tangential_error_m",
    "peak_torque_Nm",
    "rms_torque_Nm",
    "effort_N2m2s",
    "contact_losses",
    "clipped_fraction",
    "episode_length_s",
    "terminated",
)

#: the per-control-step arrays an episode record takes from the env (:func:`make_record`'s arguments, under
#: the names the record keeps them by; the tangential error is derived from the positions).  Not the
#: kernels' ``RECORD_KEYS``: those are the columns of its raw per-step record.
RECORD_STEP_ARRAYS = ("time", "force", "force_desired", "position", "position_desired", "torque", "contact", "clipped")


def make_record(
    time,
    force_true,
    force_desired,
    position,
    position_desired,
    torque,
    contact,
    clipped,
    terminated: bool,
    wall_normal=(1.0, 0.0),
    force_target: float | None = None,
) -> dict[str, np.ndarray]:
    """An episode record from per-control-step arrays in the world frame (n steps).

    Args:
        time: (n,) s; force_true, force_desired: (n, 2) N, the true force on the wall and fd;
        position, position_desired: (n, 2) m; torque: (n, 2) N m; contact, clipped: (n,) bool;
        terminated: the episode ended unsafe or unstable; wall_normal: the wall's unit normal;
        force_target: the episode's target normal force, N (the error of an episode that never
            touches the wall; None: such an episode's force metrics stay undefined).

    The record keeps the forces along the wall normal (``force``, ``force_desired``, N) and the
    reference error along the wall tangent (``tangential_error``, m): the wall's frame, which is
    x and y for the paper's wall.
    """
    normal = np.asarray(wall_normal, dtype=float)
    tangent = np.array([-normal[1], normal[0]])
    position, position_desired = np.asarray(position, dtype=float), np.asarray(position_desired, dtype=float)
    return {
        "time": np.asarray(time, dtype=float),
        "force": np.asarray(force_true, dtype=float) @ normal,
        "force_desired": np.asarray(force_desired, dtype=float) @ normal,
        "position": position,
        "position_desired": position_desired,
        "tangential_error": (position_desired - position) @ tangent,
        "torque": np.asarray(torque, dtype=float),
        "contact": np.asarray(contact, dtype=bool),
        "clipped": np.asarray(clipped, dtype=bool),
        "terminated": bool(terminated),
        "wall_normal": normal,
        "force_target": None if force_target is None else float(force_target),
    }


def record_from_infos(infos: Sequence[dict]) -> dict[str, np.ndarray]:
    """An episode record from the single env's ``info`` dicts (the one ``reset`` returns first).

    The force is ``info["force_true"]`` (the physical force) where present, else ``info["force"]``.
    With ``frame_skip > 1`` each step's ``info["substeps"]`` (one entry per control step) is used
    instead of the step's own info, so every policy is measured at the control rate.
    """
    steps = []
    for info in infos:
        steps.extend(info.get("substeps") or [info])

    def stack(key):
        return np.array([np.asarray(i[key], dtype=float) for i in steps])

    force_key = "force_true" if "force_true" in infos[0] else "force"
    terminated = bool(infos[-1].get("sim_unstable", False) or infos[-1].get("unsafe_force", False))
    return make_record(
        stack("time"),
        stack(force_key),
        stack("force_desired"),
        stack("position"),
        stack("position_desired"),
        stack("torque"),
        stack("contact"),
        stack("clipped"),
        terminated,
        infos[0].get("wall_normal", (1.0, 0.0)),
        infos[0].get("force_target"),
    )


def _none_if_nan(x):
    return None if x is None or not np.isfinite(x) else float(x)


def settling_time(
    time, force, force_desired, start_index: int, band: float = SETTLING_BAND, hold: float = STEADY_STATE_WINDOW
):
    """Time (s) after ``time[start_index]`` from which |f − fd| ≤ band·|fd| holds to the end.

    None (never settles) unless the signal stays in the band for at least the last ``hold``
    seconds (0.2 s, the steady-state window), so a signal merely passing through the band at the
    end of the episode does not count as settled.
    """
    t = time[start_index:]
    err = np.abs(force[start_index:] - force_desired[start_index:])
    tol = band * np.abs(force_desired[start_index:])
    outside = np.nonzero(err > tol)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == err.size - 1 or t[-1] - t[last + 1] < hold - 1e-9:
        return None
    return float(t[last + 1] - t[0])


def episode_metrics(record: dict[str, np.ndarray]) -> dict[str, float | None]:
    """All metrics of docs/design.md §4 for one episode record.

    - contact_time_s: first time a contact force is sensed (s).
    - peak_force_N: largest normal force after contact.
    - overshoot_pct: 100 (peak − fd)/fd with fd the desired force at contact; for a time-varying
      fd, 100 max(f − fd)/fd(tc).  0 if the force never exceeds fd.
    - force_error_1s_N: |fd − f| at tc + 1 s (None if the episode is shorter).
    - settling_time_s: time after contact into the ±2 % band for good (None if never).
    - steady_state_error_N / _pct: mean of fd − f over the last 0.2 s, and 100 |.|/fd.
    - rms_force_error_N: RMS of fd − f from contact on.
    - rms_tangential_error_m: RMS of the reference error along the wall from contact on (whole
      episode without contact).
    - rms_force_error_N of an episode that never senses contact: its target force (the error of
      pressing with no force), where the record has it; the other force metrics stay None.
    - peak_torque_Nm: largest |τ_i|; rms_torque_Nm: RMS of ‖τ‖; effort_N2m2s: Σ ‖τ‖² Δt.
    - contact_losses: contact → no-contact transitions after first contact.
    - clipped_fraction: fraction of steps whose command was clipped.
    """
    t = np.asarray(record["time"], dtype=float)
    f = np.asarray(record["force"], dtype=float)
    fd = np.asarray(record["force_desired"], dtype=float)
    tau = np.asarray(record["torque"], dtype=float)
    contact = np.asarray(record["contact"], dtype=bool)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    out: dict[str, float | None] = {k: None for k in METRIC_NAMES}
    out["peak_torque_Nm"] = float(np.max(np.abs(tau))) if tau.size else 0.0
    out["rms_torque_Nm"] = float(np.sqrt(np.mean(np.sum(np.square(tau), axis=-1)))) if tau.size else 0.0
    out["effort_N2m2s"] = float(np.sum(np.square(tau)) * dt)
    out["clipped_fraction"] = float(np.mean(record["clipped"][1:])) if t.size > 1 else 0.0
    out["episode_length_s"] = float(t[-1] - t[0])
    out["terminated"] = float(bool(record.get("terminated", False)))
    e_t = np.asarray(record["tangential_error"], dtype=float)

    hits = np.nonzero(contact)[0]
    if hits.size == 0:
        out["rms_tangential_error_m"] = float(np.sqrt(np.mean(e_t**2)))
        out["contact_losses"] = 0.0
        if record.get("force_target") is not None:  # it never pressed: the whole target is its error
            out["rms_force_error_N"] = float(record["force_target"])
        return out
    c = int(hits[0])
    tc = t[c]
    after = slice(c, None)
    target = fd[c] if fd[c] > 0 else float(np.max(fd))
    err = fd - f
    peak = float(np.max(f[after]))
    out["contact_time_s"] = float(tc)
    out["peak_force_N"] = peak
    out["overshoot_pct"] = float(max(0.0, 100.0 * np.max(f[after] - fd[after]) / target)) if target > 0 else None
    k1 = np.searchsorted(t, tc + ERROR_DELAY - 0.5 * dt)
    out["force_error_1s_N"] = float(abs(err[k1])) if k1 < t.size else None
    out["settling_time_s"] = settling_time(t, f, fd, c) if target > 0 else None
    window = t >= t[-1] - STEADY_STATE_WINDOW + 0.5 * dt
    window &= t >= tc
    if np.any(window):
        sse = float(np.mean(err[window]))
        out["steady_state_error_N"] = sse
        out["steady_state_error_pct"] = 100.0 * abs(sse) / target if target > 0 else None
    out["rms_force_error_N"] = float(np.sqrt(np.mean(err[after] ** 2)))
    out["rms_tangential_error_m"] = float(np.sqrt(np.mean(e_t[after] ** 2)))
    out["contact_losses"] = float(np.sum(contact[c:-1] & ~contact[c + 1 :]))
    return {k: _none_if_nan(v) for k, v in out.items()}
