"""The control laws: the servo against the textbook eqs. 2–7, the stability bound, the sampled loop."""

import numpy as np
import pytest

from rcforce_gym import control


def _inv(m):
    return np.linalg.inv(m)


def textbook_torque(mass, bias, jac, jdq, accel, f, v, ka):
    """τ = M J⁻¹ (a − J̇q̇) + bias + Jᵀ h with h = f + Λ Ka⁻¹ v, Λ = (J M⁻¹ Jᵀ)⁻¹ (docs/design.md §2), as written."""
    lam = _inv(jac @ _inv(mass) @ jac.T)
    h = f + lam @ v / ka
    return mass @ _inv(jac) @ (accel - jdq) + bias + jac.T @ h


def _random_case(rng):
    c = rng.uniform(-0.5, 0.5)
    mass = np.array([[2.0 + c, 0.5 + c / 2], [0.5 + c / 2, 0.33]])
    jac = rng.normal(size=(2, 2)) + 2 * np.eye(2)
    return mass, jac, *(rng.normal(size=2) for _ in range(8))


def test_servo_is_the_textbook_inverse_dynamics_with_partial_compensation():
    rng = np.random.default_rng(1)
    n = 20
    cases = [_random_case(rng) for _ in range(n)]
    mass, jac, bias, jdq, x, xdot, xd, xd_dot, xd_ddot, f = (np.array([c[k] for c in cases]) for k in range(10))
    v = rng.normal(size=(n, 2)) * 50
    gains = control.PositionGains(ka=2.5, kv=20.0, kp=100.0)
    tau = control.servo_torque(mass, bias, jac, jdq, x, xdot, xd, xd_dot, xd_ddot, f, v, gains.ka, gains.kv, gains.kp)
    for i in range(n):
        accel = xd_ddot[i] + (gains.kv * (xd_dot[i] - xdot[i]) + gains.kp * (xd[i] - x[i])) / gains.ka
        expected = textbook_torque(mass[i], bias[i], jac[i], jdq[i], accel, f[i], v[i], gains.ka)
        np.testing.assert_allclose(tau[i], expected, rtol=1e-9, atol=1e-9)


def test_partial_compensation_gives_eq7_for_any_ka():
    """With h = f + Λ Ka⁻¹ v the tip acceleration is a + Ka⁻¹ v, so Ka ëp + Kv ėp + Kp ep = −v (eq. 6 → 7)."""
    gains = control.PositionGains(ka=2.5, kv=20.0, kp=100.0)
    mass = np.array([[[3.1, 0.9], [0.9, 0.4]]])
    jac = np.array([[[-0.7, -0.3], [1.2, 0.6]]])
    bias, jdq = np.array([[1.0, -2.0]]), np.array([[0.2, 0.1]])
    x, xdot, xd, xd_dot, xd_ddot = (
        np.array([v]) for v in ([1.1, 0.9], [0.3, -0.2], [1.5, 0.886], [0.0, 0.1], [0.0, -0.3])
    )
    f, v = np.array([[12.0, 0.5]]), np.array([[-40.0, 8.0]])
    tau = control.servo_torque(mass, bias, jac, jdq, x, xdot, xd, xd_dot, xd_ddot, f, v, gains.ka, gains.kv, gains.kp)[
        0
    ]
    # the arm's response with the true force equal to the sensed one: M q̈ + bias + Jᵀ f = τ
    qddot = np.linalg.solve(mass[0], tau - bias[0] - jac[0].T @ f[0])
    xddot = jac[0] @ qddot + jdq[0]
    ep, ep_dot, ep_ddot = xd[0] - x[0], xd_dot[0] - xdot[0], xd_ddot[0] - xddot
    np.testing.assert_allclose(gains.ka * ep_ddot + gains.kv * ep_dot + gains.kp * ep, -v[0], rtol=1e-10, atol=1e-10)


def test_reaction_compensation_law():
    ef, int_ef, fdot, xdot, f = (
        np.array([[a, b]]) for a, b in ((2.0, 0.1), (0.3, -0.01), (5.0, 0.0), (0.01, 0.2), (18.0, 0.0))
    )
    v = control.reaction_compensation_v(
        ef, int_ef, fdot, xdot, f, np.array([1000.0]), np.array([5.0]), np.array([6000.0]), np.array([150.0])
    )[0]
    sigma = 1.0 - np.exp(-((f[0] / control.SWITCH_FORCE) ** 2))
    expected = 1000.0 * ef[0] + 5.0 * sigma * (fdot[0] - 150.0 * xdot[0]) + 6000.0 * int_ef[0]
    np.testing.assert_allclose(v, expected, rtol=1e-12)
    assert sigma[1] == 0.0  # the free direction gets no damping (exact: 1 − exp(−0) on any CPU)


def test_stability_bound_and_poles_agree():
    for kfp, kfv, ke in ((1000.0, 5.0, 150.0), (100.0, 0.5, 600.0), (50.0, 2.0, 50.0)):
        bound = control.max_stable_kfi(kfp, kfv, ke)
        assert np.all(control.force_dynamics_poles(kfp, kfv, 0.98 * bound, ke).real < 0)
        assert np.any(control.force_dynamics_poles(kfp, kfv, 1.02 * bound, ke).real > 0)
    poles = np.sort(control.force_dynamics_poles(1000, 5, 6000, 150).real)
    np.testing.assert_allclose(poles, [-403.8, -360.0, -6.19], rtol=2e-3)  # docs/design.md §2


def test_contact_switch_is_off_in_free_motion_and_on_in_contact():
    s = control.contact_switch(np.array([0.0, 0.05, 1.5, 20.0]))
    # exact at the ends: exp(−0) = 1, and exp(−1600) underflows to 0
    assert s[0] == 0.0 and s[1] < 0.011 and s[2] > 0.999 and s[3] == 1.0


def test_sampled_loop_tends_to_the_continuous_poles():
    """As the period shrinks, ln(z)/T of the sampled model's poles approach the continuous roots."""
    kfp, kfv, kfi, ke = 1000.0, 5.0, 6000.0, 150.0
    period = 1e-6
    z = control.sampled_force_loop_poles(kfp, kfv, kfi, ke, period)
    s = np.sort(np.log(z.astype(complex)).real / period)
    # the three force poles, plus the filter state's pole at z = 0 (α = 1: no memory) removed
    s = s[np.isfinite(s)][-3:]
    np.testing.assert_allclose(s, np.sort(control.force_dynamics_poles(kfp, kfv, kfi, ke).real), rtol=0.02)


def test_sampled_loop_bound_matches_the_continuous_bound_at_fast_sampling():
    kfp, kfv, ke = 10.0, 0.1, 150.0
    bound = control.max_stable_kfi(kfp, kfv, ke)
    assert control.sampled_loop_stable(kfp, kfv, 0.95 * bound, ke, 1e-5)
    assert not control.sampled_loop_stable(kfp, kfv, 1.05 * bound, ke, 1e-5)


def test_paper_gains_lose_stability_between_500_and_250_hz_and_delay_costs_rate():
    """The paper's gains: stable sampled at 500 Hz, unstable at 250 Hz; a sensor delay needs a faster loop."""
    kfp, kfv, kfi, ke = control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI, 150.0
    assert control.sampled_loop_stable(kfp, kfv, kfi, ke, 1 / 500)
    assert not control.sampled_loop_stable(kfp, kfv, kfi, ke, 1 / 250)
    longest = control.max_stable_period(kfp, kfv, kfi, ke)
    assert 1 / 500 < longest < 1 / 250
    assert control.max_stable_period(kfp, kfv, kfi, ke, sensor_delay=1) < longest


@pytest.mark.parametrize("mu", [control.NOMINAL_INVERSE_MASS])
def test_nominal_inverse_mass_is_the_arms_at_the_contact_pose(mu):
    from rcforce_gym.kinematics import inverse_kinematics
    from rcforce_gym.physics import ArmWallPhysics

    p = ArmWallPhysics(1)
    p.set_state(None, inverse_kinematics([[1.2, 0.9544]]), np.zeros((1, 2)))
    dyn = p.dynamics()
    lam_inv = dyn.jacobian[0] @ np.linalg.solve(dyn.mass_matrix[0], dyn.jacobian[0].T)
    assert lam_inv[0, 0] == pytest.approx(mu, rel=1e-4)


def _scalar_loop_matrix(kfp, kfv, kfi, stiffness_estimate, period, wall_stiffness, gains, inverse_mass, sensor_delay,
                        filter_alpha):  # fmt: skip
    """The loop's one-period transition written out for one loop, with Python's scalars and libm: the arithmetic the
    benchmark's stability box was computed with before it was batched (the reference it must equal, bit for bit)."""
    import math

    ke = stiffness_estimate if wall_stiffness is None else wall_stiffness
    ka, kv, kp = gains.ka, gains.kv, gains.kp
    mu, t, d = inverse_mass, period, int(sensor_delay)
    w0 = math.sqrt(mu * ke)
    c, s = math.cos(w0 * t), math.sin(w0 * t)
    phi = np.array([[c, s / w0], [-w0 * s, c]])
    gam = np.array([(1.0 - c) / w0**2, s / w0])
    # state z = [x, ẋ, I, y_k, y_{k-1}, …, y_{k-d}]; the law reads the sensed s = y_{k-d}
    size = 4 + d
    sensed = 3 + d
    # u_k = a_k + v_k / ka + μ s_k, all linear in z_k (references and fd only shift the equilibrium)
    u = np.zeros(size)
    u[0] = -kp / ka
    u[1] = -kv / ka - kfv * stiffness_estimate / ka
    u[2] = kfi / ka
    u[sensed] += -kfp / ka + mu
    a = np.zeros((size, size))
    a[0:2, 0:2] = phi
    a[0:2, :] += np.outer(gam, u)
    # new filter output from the new position, then the delay line shifts
    a[3, :] = filter_alpha * ke * a[0, :]
    a[3, 3] += 1.0 - filter_alpha
    for j in range(1, d + 1):
        a[3 + j, 3 + j - 1] = 1.0
    # ∫ef gains T (fd − s_{k+1}): s_{k+1} is row 3 + d of the new state
    a[2, :] = -t * a[sensed, :]
    a[2, 2] += 1.0
    return a


def _one_by_one_top(stiffness_estimate, margin, period, delay, alpha):
    """The stability box's ωf tops as the bisection reads them one loop at a time (control.sampled_loop_stable),
    each ζ on its own: the reference the batched search must replay."""
    import math

    from rcforce_gym import actions

    gains = control.PositionGains()
    walls = stiffness_estimate * np.array([1.0, math.sqrt(margin), margin])
    low, high = (math.log(b) for b in actions.POLE_RANGES[0])

    def stable(wf, zeta):
        return all(
            np.max(np.abs(np.linalg.eigvals(_scalar_loop_matrix(
                *actions.poles_to_gains(wf, zeta, p, stiffness_estimate, gains.ka, gains.kv, gains.kp),
                stiffness_estimate, period, ke, gains, control.NOMINAL_INVERSE_MASS, delay, alpha)))) < 1.0
            for p in actions.MARGIN_PS for ke in walls
        )  # fmt: skip

    top = []
    for zeta in actions.MARGIN_ZETAS:
        if stable(math.exp(high), zeta):
            top.append(math.exp(high))
            continue
        lo, hi = low, high
        if not stable(math.exp(lo), zeta):
            top.append(math.exp(low))
            continue
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if stable(math.exp(mid), zeta) else (lo, mid)
        top.append(math.exp(lo))
    return np.array(top)


#: loops whose tops lie inside the box, at its top (500 rad/s) and at its floor (30 rad/s, on a slow loop)
BOX_LOOPS = [(150.0, 8.0, 0.001, 0, 1.0), (150.0, 32.0, 0.001, 0, 1.0), (300.0, 4.0, 0.001, 1, 0.46),
             (55.0, 2.0, 0.002, 1, 0.24), (80.0, 8.0, 0.002, 2, 0.5)]  # fmt: skip


@pytest.mark.parametrize("loop", BOX_LOOPS)
def test_the_batched_stability_box_replays_the_loop_by_loop_bisection(loop):
    """Every ζ's bisection stepped together, each step's loops in one batched eigenvalue call: the same tops, bit
    for bit (the same matrices by the same operations, the same LAPACK routine on each)."""
    np.testing.assert_array_equal(control.fastest_stable_wf(*loop), _one_by_one_top(*loop))


def test_the_batched_loop_matrices_are_the_loop_by_loop_ones_bit_for_bit():
    """Every entry, signed zeros too (compared as their bits), on loops with and without delay and filter; and the
    one-loop form the other functions use is the batch's."""
    rng = np.random.default_rng(7)
    gains = control.PositionGains()
    for delay, alpha in ((0, 1.0), (1, 0.46), (2, 0.24), (3, 0.7)):
        n = 30
        kfp, kfv, kfi = rng.uniform(0.5, 50.0, n), rng.uniform(0.01, 1.0, n), rng.uniform(1.0, 300.0, n)
        ke = rng.choice([150.0, 300.0, 1200.0], n)
        batched = control._loop_matrices(kfp, kfv, kfi, 150.0, 0.002, ke, gains, control.NOMINAL_INVERSE_MASS, delay,
                                         alpha)  # fmt: skip
        one_by_one = np.stack([
            _scalar_loop_matrix(kfp[i], kfv[i], kfi[i], 150.0, 0.002, ke[i], gains, control.NOMINAL_INVERSE_MASS,
                                delay, alpha)
            for i in range(n)
        ])  # fmt: skip
        np.testing.assert_array_equal(batched.view(np.int64), one_by_one.view(np.int64))
        single = control.sampled_force_loop_matrix(kfp[0], kfv[0], kfi[0], 150.0, 0.002, ke[0], gains,
                                                   control.NOMINAL_INVERSE_MASS, delay, alpha)  # fmt: skip
        np.testing.assert_array_equal(single.view(np.int64), one_by_one[0].view(np.int64))
