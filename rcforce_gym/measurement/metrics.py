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
#: the impact phase (s): the samples after the touch sample (the first with a physical contact force) up to
#: its time + 0.1 s, where the force rises to the target and overshoots; the hold phase is every later sample (the rated benchmark splits the error
#: there, so that a policy's impact transient and its holding are scored apart)
IMPACT_WINDOW = 0.1
#: a joint's torque counts as at its limit from this fraction of the limit up (float rounding of a clipped torque)
AT_LIMIT_TOLERANCE = 1e-9

#: the rated benchmark's headline: the RMS force error over the samples after the touch sample (the physical
#: contact: the same step for every sensor pipeline), a terminated episode scored to its nominal end (docs/benchmark.md); lower is better.  Its one definition: the report, the
#: plots, the tuning and the ceiling read it from here
HEADLINE = "rms_error_after_contact_N"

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
    # the metrics by phase (docs/benchmark.md), appended so that the paper's columns keep their order
    "rms_error_after_contact_N",
    "impact_rms_force_error_N",
    "hold_rms_force_error_N",
    "impact_share_pct",
    "impact_peak_force_N",
    "peak_joint_speed_rad_s",
    "torque_at_limit_fraction",
    "lost_share_pct",
)

#: the metrics of each phase of an episode, as the rated benchmark's report groups them: the impact (touch
#: sample to IMPACT_WINDOW after it), the hold (after the impact window), the whole contact phase, and the
#: actuator's effort.  The other metrics (contact time, the paper's 1 s error, the tangential error, counts)
#: belong to no single phase.
PHASES = {
    "impact": (
        "peak_force_N",
        "overshoot_pct",
        "settling_time_s",
        "impact_rms_force_error_N",
        "impact_share_pct",
        "impact_peak_force_N",
    ),
    "hold": ("hold_rms_force_error_N", "steady_state_error_N", "steady_state_error_pct"),
    "whole": ("rms_force_error_N", "rms_error_after_contact_N", "lost_share_pct"),
    "effort": ("peak_torque_Nm", "rms_torque_Nm", "effort_N2m2s", "torque_at_limit_fraction", "peak_joint_speed_rad_s"),
}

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
    *,
    joint_velocity=None,
    torque_limit=None,
    duration: float | None = None,
    force_profile=None,
) -> dict[str, np.ndarray]:
    """An episode record from per-control-step arrays in the world frame (n steps).

    Args:
        time: (n,) s; force_true, force_desired: (n, 2) N, the true force on the wall and fd;
        position, position_desired: (n, 2) m; torque: (n, 2) N m; contact, clipped: (n,) bool;
        terminated: the episode ended unsafe or unstable; wall_normal: the wall's unit normal;
        force_target: the episode's target normal force, N (the error of an episode that never
            touches the wall; None: such an episode's force metrics stay undefined).
        joint_velocity: (n, 2) rad/s, the joint speeds q̇ (None: the speed metric stays undefined).
        torque_limit: (2,) N m per joint, or one limit for both, each in (0, inf] (inf or None: an ideal
            actuator, never at its limit).
        duration: the episode's nominal length, s (the task's): a terminated episode's headline counts
            the control steps it did not run to it (None: it is scored on its record alone).
        force_profile: the task's force profile (ratio, frequency Hz): fd = target (1 + ratio sin(2π freq τ))
            τ seconds into the force phase (:attr:`rcforce_gym.tasks.Task.parameters`); the headline scores it
            from the touch on (None: the record's fd, see :func:`scored_reference`).

    The record keeps the forces along the wall normal (``force``, ``force_desired``, N) and the
    reference error along the wall tangent (``tangential_error``, m): the wall's frame, which is
    x and y for the paper's wall.
    """
    normal = np.asarray(wall_normal, dtype=float)
    tangent = np.array([-normal[1], normal[0]])
    position, position_desired = np.asarray(position, dtype=float), np.asarray(position_desired, dtype=float)
    time = np.asarray(time, dtype=float)
    torque = np.asarray(torque, dtype=float)
    if joint_velocity is not None:
        joint_velocity = np.asarray(joint_velocity, dtype=float)
        if joint_velocity.shape != (time.size, 2):
            raise ValueError(f"joint_velocity must have shape (n, 2) = ({time.size}, 2), one row per control step; "
                             f"got {joint_velocity.shape}")  # fmt: skip
    if torque_limit is not None:
        limit = np.asarray(torque_limit, dtype=float)
        if limit.shape not in ((), (2,)):
            raise ValueError(f"torque_limit must be one limit or one per joint, shape (2,); got shape {limit.shape}")
        if not np.all(limit > 0):  # also catches NaN
            raise ValueError(f"torque_limit must be in (0, inf] N m per joint; got {limit}")
        torque_limit = np.broadcast_to(limit, (2,)).copy()
    return {
        "time": time,
        "force": np.asarray(force_true, dtype=float) @ normal,
        "force_desired": np.asarray(force_desired, dtype=float) @ normal,
        "position": position,
        "position_desired": position_desired,
        "tangential_error": (position_desired - position) @ tangent,
        "torque": torque,
        "contact": np.asarray(contact, dtype=bool),
        "clipped": np.asarray(clipped, dtype=bool),
        "terminated": bool(terminated),
        "wall_normal": normal,
        "force_target": None if force_target is None else float(force_target),
        "joint_velocity": joint_velocity,
        "torque_limit": torque_limit,
        "duration": None if duration is None else float(duration),
        "force_profile": None if force_profile is None else np.asarray(force_profile, dtype=float).reshape(2),
    }


def record_from_infos(infos: Sequence[dict]) -> dict[str, np.ndarray]:
    """An episode record from the single env's ``info`` dicts (the one ``reset`` returns first).

    The force is ``info["force_true"]`` (the physical force) where present, else ``info["force"]``.
    With ``frame_skip > 1`` each step's ``info["substeps"]`` (one entry per control step) is used
    instead of the step's own info, so every policy is measured at the control rate.
    ``info["joint_velocity"]`` (rad/s) is kept where every control step has it, and the episode's
    ``infos[0]["torque_limit"]`` (N m) and ``infos[0]["episode_duration"]`` (s) where present.
    """
    steps = []
    for info in infos:
        steps.extend(info.get("substeps") or [info])

    def stack(key):
        return np.array([np.asarray(i[key], dtype=float) for i in steps])

    force_key = "force_true" if "force_true" in infos[0] else "force"
    last = infos[-1]
    terminated = bool(
        last.get("sim_unstable", False) or last.get("unsafe_force", False) or last.get("unsafe_speed", False)
    )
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
        joint_velocity=stack("joint_velocity") if all("joint_velocity" in i for i in steps) else None,
        torque_limit=infos[0].get("torque_limit"),
        duration=infos[0].get("episode_duration"),
        force_profile=infos[0].get("force_profile"),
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


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else None


def _phase_metrics(t: np.ndarray, f: np.ndarray, fd: np.ndarray, c: int, dt: float) -> dict[str, float | None]:
    """The force error by phase from the touch sample ``c`` on, over the samples the episode ran (the rated
    benchmark's metrics; the headline and the shares are :func:`_scored_to_the_end`'s); ``fd`` the
    :func:`scored_reference`.

    The touch sample itself is left out: there f is about 0 against the target, so |fd − f| is about the
    target for every policy.  The impact window is the later samples with
    t ≤ tc + IMPACT_WINDOW, to half a control step so that float rounding of the time stamps does not decide
    the phase of a sample at tc + 0.1 s; the hold is every sample after it.
    """
    err = fd - f
    later = np.arange(t.size) > c
    impact = later & (t <= t[c] + IMPACT_WINDOW + 0.5 * dt)
    hold = later & ~impact
    return {
        "impact_rms_force_error_N": _rms(err[impact]),
        "hold_rms_force_error_N": _rms(err[hold]),
        "impact_peak_force_N": float(np.max(f[impact])) if np.any(impact) else None,
    }


def _actuator_metrics(record: dict, tau: np.ndarray) -> dict[str, float | None]:
    """The joint speed's peak and the share of control steps at the torque limit (see :func:`episode_metrics`)."""
    qd = record.get("joint_velocity")
    peak_speed = _none_if_nan(np.max(np.abs(qd))) if qd is not None and np.size(qd) else None
    limit = record.get("torque_limit")
    at_limit = 0.0  # an ideal actuator (no limit, or an infinite one) is never at its limit
    if limit is not None and tau.shape[0] > 1:
        # from the second entry on, as clipped_fraction: the first is the reset's, before any command
        reached = np.abs(tau[1:]) >= np.asarray(limit, dtype=float) * (1.0 - AT_LIMIT_TOLERANCE)
        at_limit = float(np.mean(np.any(reached, axis=-1)))
    return {"peak_joint_speed_rad_s": peak_speed, "torque_at_limit_fraction": at_limit}


def episode_metrics(record: dict[str, np.ndarray]) -> dict[str, float | None]:
    """All metrics of docs/design.md §4 for one episode record, and the metrics by phase of docs/benchmark.md.

    tc is the time of the first sample that senses contact (the contact sample): the paper's metrics start
    there.  The rated benchmark's (the headline and the metrics by phase) start at the touch sample instead,
    the first with a physical contact force (:func:`touch_index`), the same step whatever the sensor's delay,
    filter or noise: the impact phase is the samples after it up to its time + IMPACT_WINDOW (0.1 s), the
    hold phase every later sample (:data:`PHASES`), each scored against :func:`scored_reference`.

    - contact_time_s: first time a contact force is sensed (s).
    - impact — peak_force_N: largest normal force from contact on (N; the whole contact phase).
    - impact — overshoot_pct: 100 (peak − fd)/fd with fd the desired force at contact; for a
      time-varying fd, 100 max(f − fd)/fd(tc).  0 if the force never exceeds fd.
    - force_error_1s_N: |fd − f| at tc + 1 s (N; None if the episode is shorter).
    - impact — settling_time_s: time after contact into the ±2 % band for good (s; None if never).
    - hold — steady_state_error_N / _pct: mean of fd − f over the last 0.2 s (N), and 100 |.|/fd (%).
    - whole — rms_force_error_N: RMS of fd − f from the contact sample on (N; the paper's).
    - rms_tangential_error_m: RMS of the reference error along the wall from contact on (m; whole
      episode without contact).
    - rms_force_error_N of an episode that never senses contact: its target force (the error of
      pressing with no force), where the record has it; the other force metrics stay None.
    - effort — peak_torque_Nm: largest |τ_i| (N m); rms_torque_Nm: RMS of ‖τ‖ (N m); effort_N2m2s:
      Σ ‖τ‖² Δt (N² m² s).
    - contact_losses: contact → no-contact transitions after first contact.
    - clipped_fraction: fraction of steps whose command was clipped (from the second entry on).
    - episode_length_s: last time − first time (s); terminated: 1.0 if the episode ended unsafe or
      unstable, else 0.0.
    - whole — rms_error_after_contact_N: RMS of fd − f over the samples after the touch sample (N; the
      rated benchmark's headline: at the touch sample the force is about 0 against the target, the same
      error for every policy), fd the :func:`scored_reference` (the task's profile from the touch on): so
      a slower sensor never scores better on the same force.  A terminated episode with a known
      ``duration`` is scored to its nominal end, each control step it did not run counting its target
      force.  Never touching the wall: the target force; None after a touch at the last sample only.
    - impact — impact_rms_force_error_N: RMS of fd − f over the impact window (N).
    - hold — hold_rms_force_error_N: RMS of fd − f after the impact window (N; None without such samples).
    - impact — impact_share_pct: 100 Σ_impact e² / (the headline's whole squared error) (%): the share of
      the headline the impact holds; None where that sum is 0 or there is no sample after the touch.
    - whole — lost_share_pct: the share (%) of the headline's squared error in the steps a terminated
      episode did not run (0 for an episode that ran to its end; None without contact).
    - impact — impact_peak_force_N: largest normal force within the impact window (N).
    - effort — peak_joint_speed_rad_s: max |q̇_i| over the episode (rad/s; None if the record has no
      joint_velocity).
    - effort — torque_at_limit_fraction: fraction of the entries from the second on (as clipped_fraction)
      at which some joint's |τ_i| ≥ limit_i (1 − 1e-9), the record's torque_limit; 0.0 for an ideal
      actuator (no torque_limit, or an infinite one).

    Without a touch the impact_* and hold_* metrics and impact_share_pct are None; without a sensed contact
    the paper's force metrics are.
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

    touch = touch_index(f)
    hits = np.nonzero(contact)[0]
    if hits.size == 0:
        out["rms_tangential_error_m"] = float(np.sqrt(np.mean(e_t**2)))
        out["contact_losses"] = 0.0
        if record.get("force_target") is not None:  # it never pressed: the whole target is its error
            out["rms_force_error_N"] = float(record["force_target"])
    else:
        out.update(_contact_metrics(t, f, fd, contact, e_t, int(hits[0]), dt))
    out.update(_from_the_touch(record, t, f, fd, touch, int(hits[0]) if hits.size else None, dt))
    out.update(_actuator_metrics(record, tau))
    return {k: _none_if_nan(v) for k, v in out.items()}


def touch_index(force: np.ndarray) -> int | None:
    """The touch sample: the first control step with a physical contact force along the normal (f > 0: the
    wall's force is ke d⁺, exactly 0 before the tip reaches it), or None if the tip never touches the wall.
    The same step for every sensor pipeline, where the contact sample (the first sensed) is not."""
    touched = np.nonzero(np.asarray(force) > 0.0)[0]
    return int(touched[0]) if touched.size else None


def scored_reference(t, fd, touch: int, sensed: int | None, target: float, profile=None) -> np.ndarray:
    """The desired normal force (N) the headline scores from the ``touch`` sample on: the task's force profile
    started at the touch, target (1 + ratio sin(2π freq (t − t_touch))) for ``profile`` = (ratio, freq Hz),
    the same for every sensor pipeline (the env's own reference starts at the sensed contact, later by the
    sensor's delay and filter).  Without a profile: the record's fd, with the ``target`` where the env has not
    sensed the contact yet (from the touch to the ``sensed`` sample, or to the end if it never senses it)."""
    scored = np.array(fd, dtype=float)
    if profile is not None:
        ratio, frequency = (float(x) for x in profile)
        tau = np.asarray(t, dtype=float)[touch:] - t[touch]
        scored[touch:] = target * (1.0 + ratio * np.sin(2.0 * np.pi * frequency * tau))
        return scored
    end = scored.size if sensed is None else sensed
    scored[touch:end] = target
    return scored


def _from_the_touch(record: dict, t, f, fd, touch: int | None, sensed: int | None, dt: float) -> dict:
    """The headline and the metrics by phase, from the touch sample on (see :func:`episode_metrics`)."""
    target = record.get("force_target")
    if target is None and sensed is not None:
        target = float(fd[sensed])
    if touch is None:  # it never touched the wall: the whole target is its error
        return {"rms_error_after_contact_N": None if target is None else float(target)}
    if target is None:  # no target to score against (a record without one, never sensed)
        return {}
    scored = scored_reference(t, fd, touch, sensed, float(target), record.get("force_profile"))
    return {**_phase_metrics(t, f, scored, touch, dt), **_scored_to_the_end(record, t, scored - f, touch, dt)}


def _contact_metrics(t, f, fd, contact, e_t, c: int, dt: float) -> dict[str, float | None]:
    """The force metrics from the contact sample ``c`` on (see :func:`episode_metrics`): contact time, peak,
    overshoot, the error 1 s on, settling, steady state, the RMS errors and the contact losses."""
    out: dict[str, float | None] = {"steady_state_error_N": None, "steady_state_error_pct": None}
    err = fd - f
    tc = t[c]
    after = slice(c, None)
    target = fd[c] if fd[c] > 0 else float(np.max(fd))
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
    return out


def _scored_to_the_end(record: dict, t: np.ndarray, err: np.ndarray, c: int, dt: float) -> dict[str, float | None]:
    """The headline and its split over the steps after the touch sample ``c``: for a terminated episode
    with a known nominal ``duration``, the steps it did not run count too, each with its target force as its
    error (the arm stopped, the force was lost; as an episode that never touches the wall).  Returns the
    headline, the impact's share of its squared error and the share of the steps not run (0 for an episode
    that ran to its end)."""
    later = np.arange(t.size) > c
    impact = later & (t <= t[c] + IMPACT_WINDOW + 0.5 * dt)
    ran = float(np.sum(np.square(err[later])))
    duration, target = record.get("duration"), record.get("force_target")
    missing = 0
    if record.get("terminated") and duration is not None and target is not None and dt > 0:
        missing = max(0, round((duration - (t[-1] - t[0])) / dt))
    lost = missing * float(target) ** 2 if missing else 0.0
    total, count = ran + lost, int(np.sum(later)) + missing
    return {
        "rms_error_after_contact_N": float(np.sqrt(total / count)) if count else None,
        "impact_share_pct": 100.0 * float(np.sum(np.square(err[impact]))) / total if total > 0 else None,
        "lost_share_pct": 100.0 * lost / total if total > 0 else None,
    }


#: the evaluation's row schema (metrics.csv, the ceiling's rows): the keys that name an episode and its run, then
#: the metrics (:data:`METRIC_NAMES`)
ROW_KEYS = ("policy", "env_id", "scenario", "group", "seed", "stiffness_estimate", "episode_return", *METRIC_NAMES)
