"""The paper's control laws as small pure functions (docs/design.md §2), and their stability.

Units: positions m, velocities m/s, forces N, torques N m, time s.  Each law is a compiled
per-env helper (``*_at``, :mod:`._jit`), which the environment's core calls, and a batch
function over N envs (task vectors (N, 2), matrices (N, 2, 2), per-env gains (N,), float64);
``parallel_v`` is plain numpy.

Inverse-dynamics position loop (paper eqs. 2–5):

    a = ẍd + Ka⁻¹ (Kv (ẋd − ẋ) + Kp (xd − x))
    α = J⁻¹ (a − J̇ q̇)
    τ = M α + C q̇ + G + Jᵀ h

Partial reaction compensation in the form consistent for any Ka (docs/design.md §2):

    h = f + Λ Ka⁻¹ v,   Λ = (J M⁻¹ Jᵀ)⁻¹   ⇒   Ka ëp + Kv ėp + Kp ep = −v

Since Jᵀ Λ = M J⁻¹ for this arm's square Jacobian, the servo computes
τ = M J⁻¹ (a − J̇ q̇ + Ka⁻¹ v) + C q̇ + G + Jᵀ f: the same torque with one 2×2 solve and no
inverse of M (tests hold it to the textbook form within 1e-9).

Stability: :func:`max_stable_kfi` is the continuous bound of docs/design.md §2;
:func:`sampled_force_loop_poles` the poles of the loop as it runs, sampled once per control
period with the torque held, through the force sensor's filter and delay.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from . import actions
from ._jit import jit


@dataclass(frozen=True)
class PositionGains:
    """Gains of the inverse-dynamics position loop, Ka = ka I, Kv = kv I, Kp = kp I.

    Defaults (docs/design.md §2): critically damped at 10 rad/s, "tuned for satisfactory free motion".
    """

    ka: float = 1.0  #: kg
    kv: float = 20.0  #: N s/m
    kp: float = 100.0  #: N/m


#: The position loop of the paper's experiments (the defaults above).
PAPER_POSITION_GAINS = PositionGains()

#: The paper's reaction-compensation gains (§3.2): kfp (1), kfv (s), kfi (1/s).
PAPER_KFP, PAPER_KFV, PAPER_KFI = 1000.0, 5.0, 6000.0
#: Force (N) at which the force-damping switch σ reaches 1 − 1/e (see :func:`contact_switch`).
SWITCH_FORCE = 0.5
#: Below this |det J| (m²/rad², l1 l2 |sin q2|: the arm within 3° of full extension) the servo
#: replaces J⁻¹ by the damped least-squares inverse, with damping growing to SINGULAR_DAMPING² (m²).
SINGULAR_DET = 0.05
SINGULAR_DAMPING = 0.05


@jit
def _switch(force, switch_force):
    return 1.0 - math.exp(-((force / switch_force) ** 2))


@jit
def contact_switch_at(sensed_force):
    """σ of one direction's sensed force (N): :func:`contact_switch` for kernels."""
    return _switch(sensed_force, SWITCH_FORCE)


@jit
def _switches(forces):
    out = np.empty_like(forces)
    for i in range(forces.size):
        out[i] = _switch(forces[i], SWITCH_FORCE)
    return out


def contact_switch(sensed_force):
    """σ ∈ [0, 1) per direction: 1 − exp(−(f/f_s)²), smooth, ≈ 0 in free motion, ≈ 1 in contact.

    Elementwise over the sensed force (N), any shape, with the kernels' own arithmetic.  With
    f_s = 0.5 N, σ > 0.999 from 1.3 N on; the free direction (no force) keeps σ = 0 and so pure
    position control (paper §2.2: "(almost) zero ... when there is no force error").
    """
    f = np.asarray(sensed_force, dtype=np.float64)
    return _switches(np.ascontiguousarray(f).ravel()).reshape(f.shape)[()]


@jit
def commanded_acceleration_at(position, velocity, x_des, xdot_des, xddot_des, v, ka, kv, kp):
    """One arm's a + Ka⁻¹ v (m/s², 2 values): eq. 4's commanded tip acceleration shifted by eq. 7's v.

    Arguments are (2,) arrays (m, m/s, m, m/s, m/s², N) and the position gains (kg, N s/m, N/m).
    """
    u0 = xddot_des[0] + (kv * (xdot_des[0] - velocity[0]) + kp * (x_des[0] - position[0]) + v[0]) / ka
    u1 = xddot_des[1] + (kv * (xdot_des[1] - velocity[1]) + kp * (x_des[1] - position[1]) + v[1]) / ka
    return u0, u1


@jit
def servo_at(m00, m01, m11, b0, b1, j00, j01, j10, j11, jd0, jd1, u0, u1, f0, f1):
    """One arm's servo torques (N m, 2 values): τ = M J⁻¹ (u − J̇ q̇) + C q̇ + G + Jᵀ f.

    M = [[m00, m01], [m01, m11]] (kg m²), b = C q̇ + G (N m), J and J̇ q̇ as
    :func:`rcforce_gym.kinematics.tip_jacobian_at` gives them, u = a + Ka⁻¹ v (m/s², from
    :func:`commanded_acceleration_at`), f the sensed force (N).  This is eqs. 2 and 5 with the
    partial compensation h = f + Λ Ka⁻¹ v (see the module docstring).  Within ``SINGULAR_DET`` of
    the arm's singularity J⁻¹ gives way to the damped least-squares inverse (the paper's
    scenarios never come near: there |det J| > 0.9).
    """
    r0, r1 = u0 - jd0, u1 - jd1
    det = j00 * j11 - j01 * j10
    if abs(det) >= SINGULAR_DET:
        alpha0 = (j11 * r0 - j01 * r1) / det
        alpha1 = (j00 * r1 - j10 * r0) / det
    else:
        # near full extension: α = Jᵀ (J Jᵀ + λ² I)⁻¹ r, λ² growing as the arm stretches (Nakamura &
        # Hanafusa's damped least squares), so a motion commanded out of reach gets bounded torques
        lam2 = (SINGULAR_DAMPING * (1.0 - abs(det) / SINGULAR_DET)) ** 2
        a00, a01, a11 = j00 * j00 + j01 * j01 + lam2, j00 * j10 + j01 * j11, j10 * j10 + j11 * j11 + lam2
        d = a00 * a11 - a01 * a01
        w0, w1 = (a11 * r0 - a01 * r1) / d, (a00 * r1 - a01 * r0) / d
        alpha0, alpha1 = j00 * w0 + j10 * w1, j01 * w0 + j11 * w1
    return (
        m00 * alpha0 + m01 * alpha1 + b0 + j00 * f0 + j10 * f1,
        m01 * alpha0 + m11 * alpha1 + b1 + j01 * f0 + j11 * f1,
    )


@jit
def servo_torque(
    mass_matrix,
    bias_torques,
    jacobian,
    jdot_qdot,
    position,
    velocity,
    x_des,
    xdot_des,
    xddot_des,
    sensed_force,
    v,
    ka,
    kv,
    kp,
):
    """The servo's joint torques (N, 2), N m, for N arms (eqs. 2–5 with h = f + Λ Ka⁻¹ v).

    Args:
        mass_matrix: M (N, 2, 2), kg m².
        bias_torques: C q̇ + G (N, 2), N m.
        jacobian, jdot_qdot: J (N, 2, 2), m/rad, and J̇ q̇ (N, 2), m/s².
        position, velocity: measured tip x (N, 2), m, and ẋ, m/s.
        x_des, xdot_des, xddot_des: the motion reference (N, 2): m, m/s, m/s².
        sensed_force: f (N, 2), N, the force the tip exerts on the wall as sensed.
        v: the input of eq. 7 (N, 2), N.
        ka, kv, kp: the position gains (kg, N s/m, N/m).
    """
    n = position.shape[0]
    tau = np.empty((n, 2))
    for i in range(n):
        u0, u1 = commanded_acceleration_at(
            position[i], velocity[i], x_des[i], xdot_des[i], xddot_des[i], v[i], ka, kv, kp
        )
        m, j, jd, f = mass_matrix[i], jacobian[i], jdot_qdot[i], sensed_force[i]
        tau[i, 0], tau[i, 1] = servo_at(
            m[0, 0],
            m[0, 1],
            m[1, 1],
            bias_torques[i, 0],
            bias_torques[i, 1],
            j[0, 0],
            j[0, 1],
            j[1, 0],
            j[1, 1],
            jd[0],
            jd[1],
            u0,
            u1,
            f[0],
            f[1],
        )
    return tau


@jit
def reaction_compensation_at(
    ef0, ef1, int_ef0, int_ef1, fdot0, fdot1, xdot0, xdot1, f0, f1, kfp, kfv, kfi, stiffness_estimate
):
    """One arm's v (N, 2 values) of eq. 8: Kfp ef + Kfv σ (ḟd − K̂e ẋ) + Kfi ∫ef, σ = contact_switch(f)."""
    s0, s1 = _switch(f0, SWITCH_FORCE), _switch(f1, SWITCH_FORCE)
    v0 = kfp * ef0 + kfv * s0 * (fdot0 - stiffness_estimate * xdot0) + kfi * int_ef0
    v1 = kfp * ef1 + kfv * s1 * (fdot1 - stiffness_estimate * xdot1) + kfi * int_ef1
    return v0, v1


@jit
def reaction_compensation_v(
    force_error, force_error_integral, fdot_des, xdot, sensed_force, kfp, kfv, kfi, stiffness_estimate
):
    """v = Kfp ef + Kfv σ (ḟd − K̂e ẋ) + Kfi ∫ef (N, 2), N: paper eq. 8 with the switch σ.

    Args:
        force_error, force_error_integral: ef (N, 2), N, and ∫ef, N s.
        fdot_des: ḟd (N, 2), N/s.
        xdot: tip velocity (N, 2), m/s.
        sensed_force: f (N, 2), N, which sets σ = contact_switch(f) per direction.
        kfp, kfv, kfi: gains (N,): kfp (1), kfv (s), kfi (1/s).
        stiffness_estimate: K̂e (N,), N/m, the same in every direction (the law does not know the
            wall's direction; σ confines the damping to the loaded one).
    """
    n = force_error.shape[0]
    v = np.empty((n, 2))
    for i in range(n):
        v[i, 0], v[i, 1] = reaction_compensation_at(
            force_error[i, 0],
            force_error[i, 1],
            force_error_integral[i, 0],
            force_error_integral[i, 1],
            fdot_des[i, 0],
            fdot_des[i, 1],
            xdot[i, 0],
            xdot[i, 1],
            sensed_force[i, 0],
            sensed_force[i, 1],
            kfp[i],
            kfv[i],
            kfi[i],
            stiffness_estimate[i],
        )
    return v


def parallel_v(force_error, force_error_integral, cf, ci, gains: PositionGains = PositionGains()):
    """v = Kp (CF ef + CI ∫ef) (…, 2), N: Chiaverini–Sciavicco's PI force action in this loop.

    It is the parallel scheme's shift of the position reference by CF ef + CI ∫ef (m), expressed
    as the input of eq. 7.  CF in m/N, CI in m/(N s); scalars or arrays that broadcast.
    """
    cf, ci = (np.asarray(g, dtype=float)[..., None] for g in (cf, ci))
    return gains.kp * (cf * force_error + ci * force_error_integral)


def max_stable_kfi(kfp, kfv, stiffness, gains: PositionGains = PositionGains()):
    """The largest kfi (1/s) for which the third-order force dynamics are stable (docs/design.md §2).

    ka s³ + (kv + ke kfv) s² + (kp + ke kfp) s + ke kfi  is Hurwitz  ⇔
    kfi < (kv + ke kfv)(kp + ke kfp) / (ka ke)      (with kfi, kfv, kfp ≥ 0, ke > 0).
    This is the continuous-time bound; at a finite control rate see :func:`sampled_force_loop_poles`.
    """
    return (gains.kv + stiffness * kfv) * (gains.kp + stiffness * kfp) / (gains.ka * stiffness)


def force_dynamics_poles(kfp, kfv, kfi, stiffness, gains: PositionGains = PositionGains()):
    """Roots (1/s) of ka s³ + (kv + ke kfv) s² + (kp + ke kfp) s + ke kfi."""
    return np.roots([gains.ka, gains.kv + stiffness * kfv, gains.kp + stiffness * kfp, stiffness * kfi])


#: Apparent inverse mass (1/kg) of the tip along the wall normal at the nominal contact pose,
#: n·J M⁻¹ Jᵀ n at the tip (1.2, 0.9544) m (the arm of docs/design.md §1).
NOMINAL_INVERSE_MASS = 2.9408


def sampled_force_loop_poles(
    kfp,
    kfv,
    kfi,
    stiffness_estimate,
    period,
    wall_stiffness=None,
    gains: PositionGains = PositionGains(),
    inverse_mass: float = NOMINAL_INVERSE_MASS,
    sensor_delay: int = 0,
    filter_alpha: float = 1.0,
) -> np.ndarray:
    """Poles (z-plane) of reaction compensation along the wall normal as the environment runs it: the eigenvalues
    of :func:`sampled_force_loop_matrix` (same arguments).  The loop is stable iff every pole lies inside the unit
    circle."""
    return np.linalg.eigvals(
        sampled_force_loop_matrix(
            kfp, kfv, kfi, stiffness_estimate, period, wall_stiffness, gains, inverse_mass, sensor_delay, filter_alpha
        )
    )


def sampled_force_loop_matrix(
    kfp,
    kfv,
    kfi,
    stiffness_estimate,
    period,
    wall_stiffness=None,
    gains: PositionGains = PositionGains(),
    inverse_mass: float = NOMINAL_INVERSE_MASS,
    sensor_delay: int = 0,
    filter_alpha: float = 1.0,
) -> np.ndarray:
    """The one-period state transition of reaction compensation along the wall normal as the environment runs it,
    (4 + d, 4 + d) for a sensor delay of d control steps.

    The model: the controller samples x, ẋ and the sensed force once per control period T and
    holds the servo's torque; between samples the tip obeys ẍ = u_k − μ ke x (μ = ``inverse_mass``,
    the apparent inverse mass along the normal, ke x the wall force growing while the compensation
    μ f_k is held), integrated exactly.  The sensor low-pass y_k = y_{k−1} + α (ke x_k − y_{k−1})
    and a delay of ``sensor_delay`` control steps feed the law; ∫ef is the rectangle rule of the
    environment.

    Args:
        kfp, kfv, kfi: the law's gains; stiffness_estimate: its K̂e, N/m.
        period: control period T, s.
        wall_stiffness: the true ke, N/m (default K̂e).
        gains: the position loop's gains.
        inverse_mass: μ, 1/kg.
        sensor_delay: d, control steps.
        filter_alpha: α of the sensor's low-pass (1 = none).
    """
    ke = stiffness_estimate if wall_stiffness is None else wall_stiffness
    one = [np.array([v], dtype=float) for v in (kfp, kfv, kfi, ke)]
    return _loop_matrices(
        *one[:3], stiffness_estimate, period, one[3], gains, inverse_mass, sensor_delay, filter_alpha
    )[0]


def _loop_matrices(kfp, kfv, kfi, stiffness_estimate, period, ke, gains, inverse_mass, sensor_delay, filter_alpha):
    """:func:`sampled_force_loop_matrix` of N loops at once ((N,) gains kfp, kfv, kfi and walls ke; (N, 4 + d, 4 + d)):
    elementwise, so each loop's matrix is the same whatever the others are (the trigonometry per wall with libm)."""
    ka, kv, kp = gains.ka, gains.kv, gains.kp
    mu, t, d = inverse_mass, period, int(sensor_delay)
    n, size, sensed = len(ke), 4 + d, 3 + d
    trig = {float(k): (w0, math.cos(w0 * t), math.sin(w0 * t)) for k in set(ke.tolist()) for w0 in [math.sqrt(mu * k)]}
    w0, c, s = (np.array([trig[float(k)][i] for k in ke]) for i in range(3))
    gam = np.stack([(1.0 - c) / w0**2, s / w0], axis=1)
    # state z = [x, ẋ, I, y_k, y_{k-1}, …, y_{k-d}]; the law reads the sensed s = y_{k-d}
    # u_k = a_k + v_k / ka + μ s_k, all linear in z_k (references and fd only shift the equilibrium)
    u = np.zeros((n, size))
    u[:, 0] = -kp / ka
    u[:, 1] = -kv / ka - kfv * stiffness_estimate / ka
    u[:, 2] = kfi / ka
    u[:, sensed] += -kfp / ka + mu
    a = np.zeros((n, size, size))
    a[:, 0, 0], a[:, 0, 1], a[:, 1, 0], a[:, 1, 1] = c, s / w0, -w0 * s, c
    a[:, 0:2, :] += gam[:, :, None] * u[:, None, :]
    # new filter output from the new position, then the delay line shifts
    a[:, 3, :] = (filter_alpha * ke)[:, None] * a[:, 0, :]
    a[:, 3, 3] += 1.0 - filter_alpha
    for j in range(1, d + 1):
        a[:, 3 + j, 3 + j - 1] = 1.0
    # ∫ef gains T (fd − s_{k+1}): s_{k+1} is row 3 + d of the new state
    a[:, 2, :] = -t * a[:, sensed, :]
    a[:, 2, 2] += 1.0
    return a


def sampled_loop_stable(*args, **kwargs) -> bool:
    """True if every pole of :func:`sampled_force_loop_poles` (same arguments) lies inside |z| < 1."""
    return bool(np.max(np.abs(sampled_force_loop_poles(*args, **kwargs))) < 1.0)


def max_stable_period(
    kfp,
    kfv,
    kfi,
    stiffness_estimate,
    wall_stiffness=None,
    gains: PositionGains = PositionGains(),
    inverse_mass: float = NOMINAL_INVERSE_MASS,
    sensor_delay: int = 0,
    filter_hz: float | None = None,
    longest: float = 0.1,
) -> float:
    """The longest control period (s) below which the sampled loop is stable, by bisection.

    The filter is given by its cutoff (Hz), so its α follows the period.  Returns ``longest`` if the
    loop is stable up to it, 0 if it is unstable at every period tried (down to 1 µs).
    """

    def stable(period):
        alpha = 1.0 if filter_hz is None else -math.expm1(-2.0 * math.pi * filter_hz * period)
        return sampled_loop_stable(
            kfp, kfv, kfi, stiffness_estimate, period, wall_stiffness, gains, inverse_mass, sensor_delay, alpha
        )

    if stable(longest):
        return longest
    lo, hi = 1e-6, longest
    if not stable(lo):
        return 0.0
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def fastest_stable_wf(
    stiffness_estimate: float,
    stiffness_margin: float,
    period: float,
    sensor_delay: int = 0,
    filter_alpha: float = 1.0,
    gains: PositionGains = PositionGains(),
    inverse_mass: float = NOMINAL_INVERSE_MASS,
) -> np.ndarray:
    """ωf's upper end (rad/s) per ζ of ``actions.MARGIN_ZETAS`` for ``gains_stiffness_margin``.

    For each ζ, the largest ωf in the pole box (30–500 rad/s, by bisection in log ωf) whose poles
    law is stable, for every p of ``actions.MARGIN_PS``, on the sampled loop of
    :func:`sampled_force_loop_poles` (period T s, ``sensor_delay`` control steps, the filter's α)
    on walls of K̂e, √m K̂e and m K̂e (m = ``stiffness_margin`` ≥ 1).  30 rad/s, the box's floor,
    where no law of the box is stable.  Stability is assumed to be lost once with growing ωf (the
    bisection's premise; the tests check the table's laws on a grid).
    """
    ka, kv, kp = gains.ka, gains.kv, gains.kp
    walls = stiffness_estimate * np.array([1.0, math.sqrt(stiffness_margin), stiffness_margin])
    low, high = (math.log(b) for b in actions.POLE_RANGES[0])

    def stable(log_wfs, zetas) -> np.ndarray:
        """Per (log ωf, ζ): the law stable for every p on every wall.  Every loop's poles in one batched eigenvalue
        call on :func:`_loop_matrices` (the same LAPACK routine on the same matrices as one by one: the same poles,
        bit for bit)."""
        if not len(log_wfs):
            return np.zeros(0, dtype=bool)
        wf = np.repeat([math.exp(w) for w in log_wfs], len(actions.MARGIN_PS) * len(walls))  # libm's exp
        zeta = np.repeat(np.asarray(zetas, dtype=float), len(actions.MARGIN_PS) * len(walls))
        p = np.tile(np.repeat(actions.MARGIN_PS, len(walls)), len(log_wfs))
        ke = np.tile(walls, len(log_wfs) * len(actions.MARGIN_PS))
        # the placement's own arithmetic, elementwise on the arrays (its Python form: numba's takes scalars)
        kfp, kfv, kfi = actions.poles_to_gains.py_func(wf, zeta, p, stiffness_estimate, ka, kv, kp)
        loops = _loop_matrices(kfp, kfv, kfi, stiffness_estimate, period, ke, gains, inverse_mass, sensor_delay,
                               filter_alpha)  # fmt: skip
        inside = np.max(np.abs(np.linalg.eigvals(loops)), axis=-1) < 1.0
        return inside.reshape(len(log_wfs), -1).all(axis=1)

    # each ζ's bisection in log ωf, every ζ a step at a time together: the box's top where it is stable, its
    # floor where not even that is, else 12 halvings to 0.1 % of the box's log range
    zetas = np.asarray(actions.MARGIN_ZETAS, dtype=float)
    n = len(zetas)
    top = np.full(n, math.exp(high))
    searching = ~stable([high] * n, zetas)
    floor = np.zeros(n, dtype=bool)
    floor[searching] = ~stable([low] * int(searching.sum()), zetas[searching])
    top[floor] = math.exp(low)
    searching &= ~floor
    lo, hi = np.full(n, low), np.full(n, high)
    for _ in range(12):
        idx = np.flatnonzero(searching)
        if not len(idx):
            break
        mid = 0.5 * (lo[idx] + hi[idx])
        ok = stable(mid.tolist(), zetas[idx])
        lo[idx] = np.where(ok, mid, lo[idx])
        hi[idx] = np.where(ok, hi[idx], mid)
    top[searching] = [math.exp(v) for v in lo[searching]]  # libm's exp, as every ωf above (not NumPy's SIMD)
    return top


#: α's step in the margin tables' cache: α is rounded down to it (a heavier filter, less phase margin)
MARGIN_ALPHA_STEP = 0.02


# per loop and K̂e: every told law's episode has a K̂e of its own, so the cache holds a whole run's (a few thousand
# small tuples) rather than evicting the nominal loops' tables between them
@functools.lru_cache(maxsize=16384)
def _margin_table(stiffness_estimate, margin, period, delay, alpha, gains) -> tuple:
    return tuple(fastest_stable_wf(stiffness_estimate, margin, period, delay, alpha, gains))


def margin_table(stiffness_estimate, margin, period, delay, alpha, gains) -> np.ndarray:
    """``gains_stiffness_margin``'s table of ωf's upper end (rad/s) per ``actions.MARGIN_ZETAS`` for one
    episode's loop: cached, with the filter's α rounded down to ``MARGIN_ALPHA_STEP`` (1 stays 1)."""
    alpha = 1.0 if alpha >= 1.0 else max(MARGIN_ALPHA_STEP, math.floor(alpha / MARGIN_ALPHA_STEP) * MARGIN_ALPHA_STEP)
    return np.array(
        _margin_table(float(stiffness_estimate), float(margin), float(period), int(delay), round(alpha, 6), gains)
    )
