"""Action mappings: an action in [−1, 1]ⁿ to a physical command, and back (pure functions).

Each mode has a learner-friendly default, under which a uniformly random action explores
without ending the episode, and the paper's exact semantics for the analytic policies.  What an
action means in each mode and option is written once, in :data:`ACTION_MAPPINGS`: the env's
docstring, ``docs/reference.md`` (:func:`mappings_table`) and the one-line summary of a
configuration (:meth:`rcforce_gym.config.EnvConfig.action_summary`) all print it.

The poles parametrization (docs/design.md §2's third-order force dynamics on the estimated wall K̂e):
the action sets the natural frequency ωf (rad/s) and damping ratio ζ of the fast pair and the
slow pole p (1/s), and the gains follow from

    ka s³ + (kv + K̂e kfv) s² + (kp + K̂e kfp) s + K̂e kfi = ka (s² + 2ζ ωf s + ωf²)(s + p)

so every action is a stable law on the estimated wall, as sampled at 1 kHz too (the box is
checked with :func:`rcforce_gym.control.sampled_force_loop_poles`).  The paper's gains are
(ωf, ζ, p) = (381 rad/s, 1.00, 6.2 1/s), the action (0.81, 0.59, 0.31).  (A box centred on the
paper's poles, a = 0 being its law, was tried: PPO stayed near the paper's high gains, which the
randomized sensor loop makes fragile, and trained to a worse law than from the box's centre.)

The box is stable on the estimated wall sampled at 1 kHz, not on the loop an episode runs (500 Hz,
a delayed, filtered sensor) nor on a wall stiffer than K̂e: on 6 K̂e its fast, lightly damped
corner is unstable (the sampled loop's limit at ζ 0.5 is about 308 rad/s).
``gains_stiffness_margin`` m tabulates, per episode and per ζ of ``MARGIN_ZETAS``, the fastest ωf
stable for every p of ``MARGIN_PS`` on that episode's loop and on walls of K̂e, √m K̂e and m K̂e
(:func:`rcforce_gym.control.fastest_stable_wf`; the filter's α rounded down for the cache), and
maps a0 onto [30 rad/s, ``MARGIN_SAFETY`` × the table interpolated at ζ].
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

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

#: Gains mode's ``gains_parametrization="rated"`` ranges on a rated drive (kfp (1), kfv (s), kfi (1/s)), log-uniform:
#: the laws a rated arm's drives hold, which the paper's ranges miss (its tuned RC: kfp 5.6, kfv 0.32, kfi 46; the
#: adaptive anchor's placements from ωf 30 rad/s on walls of 50–2000 N/m); on ideal drives ``GAIN_RANGES``
RATED_GAIN_RANGES = ((0.5, 1.0e3), (0.05, 5.0), (1.0, 1.0e4))

_RESIDUAL_K = float(np.arcsinh(RESIDUAL_V_MAX / RESIDUAL_V_SOFT))
_LOG_GAIN_LOW, _LOG_GAIN_HIGH = (np.ascontiguousarray(v) for v in np.log(np.array(GAIN_RANGES)).T)
_LOG_RATED_LOW, _LOG_RATED_HIGH = (np.ascontiguousarray(v) for v in np.log(np.array(RATED_GAIN_RANGES)).T)
ACTION_DIMS = {"residual": 2, "torque": 2, "gains": 3}
#: Gains mode, poles parametrization: ranges of ωf (rad/s), ζ (1) and p (1/s), each log-uniform.
POLE_RANGES = ((30.0, 500.0), (0.5, 1.2), (0.3, 30.0))
_LOG_POLE_LOW, _LOG_POLE_HIGH = (np.ascontiguousarray(v) for v in np.log(np.array(POLE_RANGES)).T)
#: ζ grid of the ``gains_stiffness_margin`` table of ωf's upper end (the pole box's ζ range)
MARGIN_ZETAS = np.ascontiguousarray(np.geomspace(POLE_RANGES[1][0], POLE_RANGES[1][1], 8))
#: p values (1/s) over which that table takes the slowest-stable ωf (the box's p range)
MARGIN_PS = np.geomspace(POLE_RANGES[2][0], POLE_RANGES[2][1], 5)
#: the fraction of the tabulated (interpolated) limit that the box reaches
MARGIN_SAFETY = 0.95
_LOG_MARGIN_ZETA0 = math.log(POLE_RANGES[1][0])
_LOG_MARGIN_ZETA_STEP = math.log(POLE_RANGES[1][1] / POLE_RANGES[1][0]) / (len(MARGIN_ZETAS) - 1)
#: ``rated_authority``: the fraction of a drive's rated speed that a joint may reach while the drive, at its torque
#: rate limit, takes back the torque the action adds (the margin below 1 is for the plant the servo does not know)
AUTHORITY_SPEED = 0.8
#: ``rated_authority``: the fraction of a drive's rated speed up to which the action keeps its authority; it shrinks
#: linearly to none at ``AUTHORITY_SPEED`` (what the arm's momentum, which no torque of this period sets, may still
#: add)
AUTHORITY_FULL = 0.6
#: bisection steps of the authority's fraction (its resolution is 2⁻¹⁰)
AUTHORITY_STEPS = 10
ACTION_MODES = ("residual", "torque", "gains")
RESIDUAL_BASES = ("position", "reaction_compensation", "none", "poles")
#: the gains action of the "poles" base (residual and torque modes): ζ 1.2, ωf at 0.85 of its log range, p 1.5 1/s
POLES_BASE_ACTION = (0.7, 1.0, -0.3)
TORQUE_BASES = ("servo", "none", "poles", "hybrid", "impedance")
#: the classic laws a torque correction may run on (``torque_base``), every control period: their gains (hybrid: kf (1),
#: ki (1/s), kd (N s/m); impedance: Md (kg), Bd (N s/m), Kd (N/m)) by default those tuned on the rated benchmark's
#: development split (agents/tuning_grids/rated/tuned.json, tests/test_law_bases.py holds them equal), so that a zero
#: action is that baseline's row bit for bit
BASE_LAW_GAINS = {
    "hybrid": (7.498942093324558, 0.3, 70.0),
    "impedance": (0.31622776601683794, 21.544346900318843, 30.0),
}
GAINS_PARAMETRIZATIONS = ("poles", "paper", "rated")
#: gains mode's integral term: "paper" kfi ∫ef with the latest kfi; "bumpless" ∫ kfi ef dt
GAINS_INTEGRALS = ("paper", "bumpless")
#: the argument that picks a mode's mapping
MODE_OPTION = {"residual": "residual_base", "gains": "gains_parametrization", "torque": "torque_base"}


@dataclass(frozen=True)
class ActionMapping:
    """What an action a ∈ [−1, 1]ⁿ sets in one mode and option.

    Attributes:
        mode: the ``action_mode``.
        option: the value of the mode's option (:data:`MODE_OPTION`) that selects it.
        role: whether the action tunes, corrects or replaces the force law.
        command: what is commanded, with its unit.
        meaning: the mapping; ``{name}`` marks an argument's value (its name in the docs, its value
            with its unit in a configuration's summary; ``{torque_max}`` is ``EnvConfig.torque_action_max``).
    """

    mode: str
    option: str
    role: str
    command: str
    meaning: str


ACTION_MAPPINGS = (
    ActionMapping("residual", "position", "replaces the force law from scratch", "v of eq. 7 (N)",
                  "v = {residual_scale} · a on plain position control; a = 0 is position control"),
    ActionMapping("residual", "reaction_compensation", "corrects RC's law", "v (N)",
                  "v = v_RC + a · ({residual_scale} free, {residual_contact_scale} loaded): the paper's law "
                  "(its gains, K̂e = stiffness_estimate) plus a correction whose scale grows with each "
                  "direction's contact switch σ"),
    ActionMapping("residual", "poles", "corrects a fixed stable law", "v (N)",
                  "v = v_law + a · ({residual_scale} free, {residual_contact_scale} loaded), v_law the law of the "
                  "gains action {poles_base_action}, fixed per episode"),
    ActionMapping("residual", "none", "replaces the force law from scratch with the paper's input", "v (N)",
                  "v = 20 N · sinh(a · asinh(1500)), |v| ≤ 3e4 N: the paper's full range"),
    ActionMapping("gains", "poles", "tunes the force law", "kfp, kfv, kfi",
                  "RC's gains by pole placement on K̂e: ωf ∈ [30, 500] rad/s, ζ ∈ [0.5, 1.2], p ∈ [0.3, 30] 1/s, "
                  "each log-uniform; every action is stable on K̂e; the paper's gains are (0.81, 0.59, 0.31)"),
    ActionMapping("gains", "paper", "tunes the force law", "kfp (1), kfv (s), kfi (1/s)",
                  "RC's gains kfp, kfv, kfi log-uniform on [100, 1e4] × [0.5, 50] × [600, 6e4]; a = 0 is "
                  "the paper's (1000, 5, 6000)"),
    ActionMapping("gains", "rated", "tunes the force law", "kfp (1), kfv (s), kfi (1/s)",
                  "RC's gains kfp, kfv, kfi log-uniform: on a rated drive on [0.5, 1e3] × [0.05, 5] × [1, 1e4], the laws "
                  "its drives hold; on ideal drives as \"paper\""),
    ActionMapping("torque", "servo", "replaces the force law from scratch", "joint torques (N m)",
                  "τ = τ_servo(v = 0) + {torque_scale} · a, on position control's torques"),
    ActionMapping("torque", "poles", "corrects the servo torques of a fixed stable law", "joint torques (N m)",
                  "τ = τ_servo(v_law) + {torque_scale} · a, v_law the law of the gains action {poles_base_action}"),
    ActionMapping("torque", "hybrid", "corrects the servo torques of the tuned hybrid law", "joint torques (N m)",
                  "τ = τ_servo(v_hybrid) + {torque_scale} · a, v_hybrid the hybrid baseline's v (its gains "
                  "{base_law_gains}: kf, ki 1/s, kd N s/m; the normal told +x) every control period, as that baseline "
                  "sends it through the paper's full-range v; the correction acts from the sensed contact on, as far as its "
                  "impulse (with the drive's ramp back) keeps each joint's predicted speed within 0.97 of its rated "
                  "speed (or the law's own, past it; ideal drives: no speed bound); a = 0 is that baseline's row on the "
                  "rated scenarios (on the paper's, the baseline runs its paper-split gains)"),
    ActionMapping("torque", "impedance", "corrects the servo torques of the tuned impedance law", "joint torques (N m)",
                  "τ = τ_servo(v_impedance) + {torque_scale} · a, v_impedance the impedance baseline's v (its gains "
                  "{base_law_gains}: Md kg, Bd N s/m, Kd N/m) every control period, as that baseline sends it; the "
                  "correction as the hybrid's; a = 0 is that baseline's row on the rated scenarios"),
    ActionMapping("torque", "none", "sets raw joint torques", "joint torques (N m)",
                  "τ = {torque_max} · a"),
)  # fmt: skip
#: where a poles law uses ``gains_stiffness_margin``, what it adds to the mapping
MARGIN_MEANING = (
    "ωf bounded so that the law is stable on the episode's own loop on walls up to {gains_stiffness_margin} K̂e"
)
#: what ``rated_authority`` adds to the mapping of every mode with the servo (raw torques take only its range)
AUTHORITY_MEANING = (
    "on a rated drive the action keeps the fraction g ∈ [0, 1] of what it adds, v (the law's and its correction) "
    f"or the torque correction: g is 1 up to {AUTHORITY_FULL:g} of the rated speed on both joints, 0 from "
    f"{AUTHORITY_SPEED:g} of it, linear between, and at most what keeps every joint under {AUTHORITY_SPEED:g} of it "
    "while the drive, at its torque rate limit, takes that torque back (rated_authority_at), from the observed joint "
    'speeds and the drive\'s last torque (info["torque"]); part of the map, not a clip (info["clipped"] flags '
    "the drive's limits and actions outside [−1, 1] as before); ideal drives keep all of it"
)
#: how the docs name the placeholders that are not arguments
PLACEHOLDER_NAMES = {
    "torque_max": "τ_max (torque_limit, or 100 N m without one; with rated_authority, a rated drive's torque rating)"
}


def mapping(mode: str, option: str) -> ActionMapping:
    """The mapping of ``mode`` with its option's value ``option``."""
    for m in ACTION_MAPPINGS:
        if m.mode == mode and m.option == option:
            return m
    raise ValueError(f"no action mapping for action_mode={mode!r} with {MODE_OPTION.get(mode)}={option!r}")


def mappings_table(code: str = "``") -> str:
    """The Markdown table of every mapping (mode, option, role, command, meaning), placeholders as argument names."""
    names = {k: v for k, v in PLACEHOLDER_NAMES.items()}

    def symbolic(text: str) -> str:
        return re.sub(r"\{(\w+)\}", lambda m: names.get(m[1], f"{code}{m[1]}{code}"), text)

    rows = ["| mode | option | the action | command | mapping |", "|---|---|---|---|---|"]
    for m in ACTION_MAPPINGS:
        option = f"{code}{MODE_OPTION[m.mode]}={m.option!r}{code}".replace("'", '"')
        rows.append(f"| {code}{m.mode}{code} | {option} | {m.role} | {m.command} | {symbolic(m.meaning)} |")
    rows.append(
        f"| {code}gains{code}, {code}poles{code} bases | {code}gains_stiffness_margin=m{code} | – | – | "
        f"{symbolic(MARGIN_MEANING).replace(code + 'gains_stiffness_margin' + code, 'm')} |"
    )
    rows.append(f"| every mode with the servo | {code}rated_authority=True{code} | – | – | {AUTHORITY_MEANING} |")
    return "\n".join(rows)


@jit
def _faster(a, b):
    """Whichever of two speeds is larger in magnitude."""
    return a if abs(a) >= abs(b) else b


@jit
def _ramp_at(g, base, added, motor, limit, rate_step, period):
    """One joint (:func:`rated_authority_at`): the impulse (N m s) of the torque the action adds beyond the servo's
    own if it keeps the fraction ``g`` of it for one period and the drive then takes it back at its rate limit,
    and the time (s) that takes."""
    command = base + g * added
    # the motor torque after this period: within the rate limit of the last and within the torque limit
    after = min(max(min(max(command, motor - rate_step), motor + rate_step), -limit), limit)
    excess = after - base
    ramp = 0.5 * abs(excess) / rate_step  # the ramp back lasts 2 ramp periods (rate_step N m per period)
    return excess * period * (1.0 + ramp), period * (1.0 + 2.0 * ramp)


@jit
def _speed_excess_at(g, qdot, inertia, base_acc, base, added, motor, limit, rate_step, period, rated):
    """How far (rad/s, > 0: past it) a joint would run beyond ``AUTHORITY_SPEED`` of its rated speed if the action
    kept the fraction ``g`` of its torques for one period and the drives then returned to the servo's own
    (:func:`rated_authority_at`'s arguments: pairs, one value per joint, ``inertia`` the three of M)."""
    p0, t0 = _ramp_at(g, base[0], added[0], motor[0], limit[0], rate_step, period)
    p1, t1 = _ramp_at(g, base[1], added[1], motor[1], limit[1], rate_step, period)
    m00, m01, m11 = inertia
    det = m00 * m11 - m01 * m01
    dq0, dq1 = (m11 * p0 - m01 * p1) / det, (m00 * p1 - m01 * p0) / det
    # meanwhile the servo's own torque accelerates the joints as it does now, where that ends faster (a joint it
    # slows is taken to keep its speed)
    horizon = max(t0, t1)
    q0 = _faster(qdot[0], qdot[0] + base_acc[0] * horizon) + dq0
    q1 = _faster(qdot[1], qdot[1] + base_acc[1] * horizon) + dq1
    return max(abs(q0) - AUTHORITY_SPEED * rated[0], abs(q1) - AUTHORITY_SPEED * rated[1])


@jit
def rated_authority_at(qdot, inertia, base_acc, base, added, motor, limit, rate_step, period, rated):
    """The fraction g (0–1) of its command that an action keeps on rated drives (``rated_authority``).

    The action adds the joint torques ``added`` (N m, a pair) to the servo's own, ``base``, which accelerates
    the joints by ``base_acc`` (rad/s²): the command is ``base + g added``.  g is the largest value within two
    bounds:

    - the speed: 1 up to ``AUTHORITY_FULL`` of the rated speed (``rated``, rad/s) on both joints (at ``qdot``
      rad/s), 0 from ``AUTHORITY_SPEED`` of it on either, linear between;
    - the drive, which moves its motor torque (``motor``, N m, the last period's) towards a command by at most
      ``rate_step`` N m per control period (``period``, s), within ±``limit`` N m: after one period at the
      command and a ramp back to the servo's own torque at that rate (meanwhile the servo's own acceleration
      holds where it speeds a joint up), every joint stays within ``AUTHORITY_SPEED`` of its rated speed, on
      the servo's nominal inertia ``inertia`` = (m00, m01, m11) kg m²: an action adds no more speed than the
      drive can take back in time.

    The second by bisection (``AUTHORITY_STEPS`` halvings of the first); where even g = 0 breaks it (the
    drive's torque already committed), g is 0: the servo's own.  Ideal drives (inf rate step and rated
    speed) keep all of it.
    """
    ratio = max(abs(qdot[0]) / rated[0], abs(qdot[1]) / rated[1])
    window = min(max((AUTHORITY_SPEED - ratio) / (AUTHORITY_SPEED - AUTHORITY_FULL), 0.0), 1.0)
    args = (qdot, inertia, base_acc, base, added, motor, limit, rate_step, period, rated)
    full = _speed_excess_at(window, *args)
    if full <= 0.0:
        return window
    if _speed_excess_at(0.0, *args) > 0.0:  # already committed: the servo's own
        return 0.0
    low, high = 0.0, window
    for _ in range(AUTHORITY_STEPS):
        mid = 0.5 * (low + high)
        if _speed_excess_at(mid, *args) <= 0.0:
            low = mid
        else:
            high = mid
    return low


@jit
def action_to_v_at(action):
    """Residual action → v (N): v = v_s sinh(a asinh(v_max / v_s)), one value (the kernels' form)."""
    return RESIDUAL_V_SOFT * math.sinh(action * _RESIDUAL_K)


@jit
def v_to_action_at(v):
    """Inverse of :func:`action_to_v_at`."""
    return math.asinh(v / RESIDUAL_V_SOFT) / _RESIDUAL_K


@jit
def _each(values, inverse):
    out = np.empty_like(values)
    for i in range(values.size):
        out[i] = v_to_action_at(values[i]) if inverse else action_to_v_at(values[i])
    return out


def action_to_v(action):
    """Residual action(s) → v (N), elementwise (the kernels' own arithmetic, compiled once, lazily)."""
    a = np.asarray(action, dtype=np.float64)
    return _each(np.ascontiguousarray(a).ravel(), False).reshape(a.shape)[()]


def v_to_action(v):
    """Inverse of :func:`action_to_v`; |v| > 3e4 N maps outside [−1, 1] (and is clipped)."""
    x = np.asarray(v, dtype=np.float64)
    return _each(np.ascontiguousarray(x).ravel(), True).reshape(x.shape)[()]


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
def rated_gain_at(k, action):
    """Gain k (0: kfp, 1: kfv, 2: kfi) of a gains action component, log-uniform on ``RATED_GAIN_RANGES[k]``."""
    return math.exp(_LOG_RATED_LOW[k] + (action + 1.0) * 0.5 * (_LOG_RATED_HIGH[k] - _LOG_RATED_LOW[k]))


@jit
def _gains(actions, rated):
    out = np.empty(actions.shape)
    for i in range(actions.shape[0]):
        for k in range(3):
            out[i, k] = rated_gain_at(k, actions[i, k]) if rated else gain_at(k, actions[i, k])
    return out


def _rated_ranges(ranges) -> bool:
    """Whether ``ranges`` are ``RATED_GAIN_RANGES`` (else they must be ``GAIN_RANGES``)."""
    if ranges == RATED_GAIN_RANGES:
        return True
    if ranges != GAIN_RANGES:
        raise ValueError(f"ranges must be GAIN_RANGES {GAIN_RANGES} or RATED_GAIN_RANGES {RATED_GAIN_RANGES}, "
                         f"got {ranges!r}")  # fmt: skip
    return False


def action_to_gains(action, ranges=GAIN_RANGES) -> np.ndarray:
    """Gains action (…, 3) → (kfp, kfv, kfi), log-uniform on ``ranges`` (``GAIN_RANGES`` or ``RATED_GAIN_RANGES``)."""
    a = np.asarray(action, dtype=float)
    return _gains(np.ascontiguousarray(a.reshape(-1, 3)), _rated_ranges(ranges)).reshape(a.shape)


def gains_to_action(gains, ranges=GAIN_RANGES) -> np.ndarray:
    """Inverse of :func:`action_to_gains`; gains must be positive."""
    low, high = (_LOG_RATED_LOW, _LOG_RATED_HIGH) if _rated_ranges(ranges) else (_LOG_GAIN_LOW, _LOG_GAIN_HIGH)
    return 2.0 * (np.log(np.asarray(gains, dtype=float)) - low) / (high - low) - 1.0


@jit
def _pole_at(k, a):
    """Pole parameter k of action component a, log-uniform on ``POLE_RANGES[k]``."""
    return math.exp(_LOG_POLE_LOW[k] + (a + 1.0) * 0.5 * (_LOG_POLE_HIGH[k] - _LOG_POLE_LOW[k]))


def pole_parameters(action) -> tuple[float, float, float]:
    """(ωf rad/s, ζ, p 1/s) of a poles action (3,) in the box without a margin (``POLE_RANGES``, log-uniform)."""
    a = np.asarray(action, dtype=float)
    return tuple(float(_pole_at(k, a[k])) for k in range(3))


@jit
def poles_to_gains(wf, zeta, p, stiffness_estimate, ka, kv, kp):
    """(kfp, kfv, kfi) that place the force loop's poles at ωf (rad/s), ζ, p (1/s) on K̂e (N/m)."""
    kfv = (ka * (2.0 * zeta * wf + p) - kv) / stiffness_estimate
    kfp = (ka * (wf * wf + 2.0 * zeta * wf * p) - kp) / stiffness_estimate
    kfi = ka * wf * wf * p / stiffness_estimate
    return kfp, kfv, kfi


@jit
def pole_gains_at(a0, a1, a2, stiffness_estimate, ka, kv, kp):
    """(kfp, kfv, kfi) of a poles-parametrized gains action on the estimated wall K̂e (N/m)."""
    return poles_to_gains(_pole_at(0, a0), _pole_at(1, a1), _pole_at(2, a2), stiffness_estimate, ka, kv, kp)


@jit
def wf_top_at(zeta, wf_top):
    """ωf's upper end (rad/s) at damping ζ from the table ``wf_top`` on ``MARGIN_ZETAS``: linear in
    log ζ and log ωf between the grid points (continuous in the action), times ``MARGIN_SAFETY``
    for the curvature between them."""
    n = MARGIN_ZETAS.shape[0]
    t = (math.log(zeta) - _LOG_MARGIN_ZETA0) / _LOG_MARGIN_ZETA_STEP
    t = min(max(t, 0.0), n - 1.0)
    j = min(int(t), n - 2)
    frac = t - j
    return MARGIN_SAFETY * math.exp((1.0 - frac) * math.log(wf_top[j]) + frac * math.log(wf_top[j + 1]))


@jit
def margin_pole_gains_at(a0, a1, a2, stiffness_estimate, ka, kv, kp, wf_top):
    """(kfp, kfv, kfi) of a poles action whose ωf is log-uniform on [30 rad/s, ωf_top(ζ)]
    (``gains_stiffness_margin``: ``wf_top`` tabulates the fastest law stable on the episode's loop
    and walls up to the margin, :func:`rcforce_gym.control.fastest_stable_wf`)."""
    zeta, p = _pole_at(1, a1), _pole_at(2, a2)
    low = _LOG_POLE_LOW[0]
    wf = math.exp(low + (a0 + 1.0) * 0.5 * (math.log(wf_top_at(zeta, wf_top)) - low))
    return poles_to_gains(wf, zeta, p, stiffness_estimate, ka, kv, kp)


@jit
def _pole_gains(actions, stiffness_estimate, ka, kv, kp):
    out = np.empty(actions.shape)
    for i in range(actions.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = pole_gains_at(
            actions[i, 0], actions[i, 1], actions[i, 2], stiffness_estimate[i], ka, kv, kp
        )
    return out


def action_to_pole_gains(action, stiffness_estimate, ka: float, kv: float, kp: float, wf_top=None) -> np.ndarray:
    """Poles-parametrized gains action (…, 3) → (kfp, kfv, kfi) on the estimated wall K̂e (N/m);
    ``wf_top``: a ``gains_stiffness_margin`` table of ωf's upper end per ``MARGIN_ZETAS`` (rad/s)."""
    a = np.asarray(action, dtype=float)
    flat = np.ascontiguousarray(a.reshape(-1, 3))
    khat = np.ascontiguousarray(np.broadcast_to(np.asarray(stiffness_estimate, dtype=float), (flat.shape[0],)))
    if wf_top is None:
        return _pole_gains(flat, khat, ka, kv, kp).reshape(a.shape)
    top = np.ascontiguousarray(wf_top, dtype=float)
    out = [margin_pole_gains_at(x[0], x[1], x[2], k, ka, kv, kp, top) for x, k in zip(flat, khat)]
    return np.array(out, dtype=float).reshape(a.shape)


def pole_gains_to_action(gains, stiffness_estimate: float, ka: float, kv: float, kp: float, wf_top=None) -> np.ndarray:
    """Inverse of :func:`action_to_pole_gains` for one gain triple (kfp, kfv, kfi) (and its ``wf_top``).

    The closed loop's roots on the estimated wall give p (the slowest real root) and the fast
    pair's ωf and ζ.  Gains whose loop is unstable or whose poles lie outside POLE_RANGES map
    outside [−1, 1] (and would be clipped); ValueError if the slowest root is not real.
    """
    kfp, kfv, kfi = (float(g) for g in gains)
    khat = float(stiffness_estimate)
    roots = np.roots([ka, kv + khat * kfv, kp + khat * kfp, khat * kfi])
    slow, *fast = roots[np.argsort(np.abs(roots))]
    if abs(slow.imag) > 1e-9 * max(1.0, abs(slow)):
        raise ValueError(
            f"gains {tuple(gains)} have no real slowest pole on K̂e = {khat:g} N/m: not a poles-mode action"
        )
    fast_sum, fast_prod = -np.sum(fast).real, np.prod(fast).real
    wf = np.sqrt(fast_prod)
    zeta = fast_sum / (2.0 * wf)
    values = np.log([wf, zeta, -slow.real])
    high = _LOG_POLE_HIGH.copy()
    if wf_top is not None:
        high[0] = math.log(wf_top_at(float(zeta), np.ascontiguousarray(wf_top, dtype=float)))
    return 2.0 * (values - _LOG_POLE_LOW) / (high - _LOG_POLE_LOW) - 1.0
