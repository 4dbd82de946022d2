"""The pure control laws: broadcasting, the consistent eq. 7 and the stability bound."""

import numpy as np

from rcforce_gym import control


def test_laws_broadcast_over_a_batch():
    rng = np.random.default_rng(1)
    n = 5
    mass = np.array([[[2.0 + c, 0.5 + c / 2], [0.5 + c / 2, 0.33]] for c in rng.uniform(-0.5, 0.5, n)])
    jac = rng.normal(size=(n, 2, 2)) + 2 * np.eye(2)
    f, v = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    h = control.compensation_force(f, v, mass, jac)
    tau = control.inverse_dynamics_torque(mass, f, jac, v, f, h)
    vr = control.reaction_compensation_v(f, v, f, v, np.ones((n, 2)), np.full(n, 1000.0), 5.0, 6000.0, 150.0)
    assert h.shape == tau.shape == vr.shape == (n, 2)
    for i in range(n):
        np.testing.assert_allclose(h[i], control.compensation_force(f[i], v[i], mass[i], jac[i]), rtol=1e-12)
        np.testing.assert_allclose(vr[i], control.reaction_compensation_v(f[i], v[i], f[i], v[i], 1.0, 1000.0, 5.0, 6000.0, 150.0))


def test_partial_compensation_gives_eq7_for_any_ka():
    """With h = f + Λ Ka⁻¹ v the tip acceleration is a − Ka⁻¹ v exactly (eq. 6 → eq. 7)."""
    gains = control.PositionGains(ka=2.5, kv=20.0, kp=100.0)
    mass = np.array([[3.1, 0.9], [0.9, 0.4]])
    jac = np.array([[-0.7, -0.3], [1.2, 0.6]])
    f, v, a = np.array([12.0, 0.5]), np.array([-40.0, 8.0]), np.array([0.3, -1.1])
    h = control.compensation_force(f, v, mass, jac, gains)
    # ẍ = a + J M⁻¹ Jᵀ (h − f)  (paper §2.2)
    xddot = a + jac @ np.linalg.solve(mass, jac.T @ (h - f))
    # so ëp = ẍd − ẍ gives Ka ëp + Kv ėp + Kp ep = −v
    np.testing.assert_allclose(gains.ka * (xddot - a), v, rtol=1e-12)


def test_stability_bound_and_poles_agree():
    for kfp, kfv, ke in ((1000.0, 5.0, 150.0), (100.0, 0.5, 600.0), (50.0, 2.0, 50.0)):
        bound = control.max_stable_kfi(kfp, kfv, ke)
        assert np.all(control.force_dynamics_poles(kfp, kfv, 0.98 * bound, ke).real < 0)
        assert np.any(control.force_dynamics_poles(kfp, kfv, 1.02 * bound, ke).real > 0)
    poles = np.sort(control.force_dynamics_poles(1000, 5, 6000, 150).real)
    np.testing.assert_allclose(poles, [-403.8, -360.0, -6.19], rtol=2e-3)  # design.md §2


def test_contact_switch_is_off_in_free_motion_and_on_in_contact():
    s = control.contact_switch(np.array([0.0, 0.05, 1.5, 20.0]))
    assert s[0] == 0.0 and s[1] < 0.011 and s[2] > 0.999 and s[3] == 1.0
