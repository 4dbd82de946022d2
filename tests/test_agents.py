"""The paper's analytic controllers acting through the environment's public interface."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym import control
from rcforce_gym.agents import Parallel, PositionOnly, ReactionCompensation, StabilityWarning
from rcforce_gym.agents.analytic import ENV_KWARGS
from rcforce_gym.running.rollout import evaluate, run_episode
from rcforce_gym.tuning.tune import PAPER_PAIR, objective, parallel_ci_bound


@pytest.fixture(scope="module")
def regulation():
    """Metrics and records of the three baselines on the regulation scenario (seed 0)."""
    return {
        cls.name: evaluate(cls, {"task": "regulation", **ENV_KWARGS}, [0])[0]
        for cls in (PositionOnly, Parallel, ReactionCompensation)
    }


def test_reaction_compensation_regulates_as_the_paper_says(regulation):
    m = regulation["reaction_compensation"].metrics
    assert m["overshoot_pct"] < 10.0
    assert m["settling_time_s"] is not None and m["settling_time_s"] < 0.5
    assert m["steady_state_error_pct"] < 0.1
    assert m["contact_losses"] == 0 and m["clipped_fraction"] == 0


def test_tuned_parallel_regulates_and_reaction_compensation_beats_it_as_in_the_paper(regulation):
    par, rc = regulation["parallel"].metrics, regulation["reaction_compensation"].metrics
    assert par["steady_state_error_pct"] < 2.0 and par["settling_time_s"] is not None
    reduction = (par["overshoot_pct"] - rc["overshoot_pct"]) / par["overshoot_pct"]
    assert reduction >= 0.47  # paper §3.2: "overshoot has been reduced by 47 %"
    assert rc["force_error_1s_N"] <= par["force_error_1s_N"]


def test_position_only_pushes_to_ke_times_the_reference_depth(regulation):
    m = regulation["position_only"].metrics
    assert m["steady_state_error_N"] == pytest.approx(20.0 - 150.0 * 0.3, rel=0.01)


def test_residual_and_gains_routes_give_the_same_episode():
    results = []
    for mode in ("residual", "gains"):
        env = gym.make("ContactForce-v0", action_mode=mode, residual_base="none", gains_parametrization="paper")
        results.append(run_episode(env, ReactionCompensation(env), seed=0))
    a, b = (r.record for r in results)
    for key in ("force", "position", "torque"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-9, atol=1e-9)  # the v -> action -> v round trip


def test_force_error_follows_the_linear_third_order_model():
    """After the switch is on, fd − f obeys eq. 10 in the consistent form of docs/design.md §2.

    z = ∫ef: (ka/ke) z''' + (kv/ke + kfv) z'' + (kp/ke + kfp) z' + kfi z = φd, with
    φd = kp (x0 − xd) + kp fd/ke for the regulation scenario.  The comparison starts 30 ms after
    contact, when the fast poles (−360, −404 1/s, sampled at ω·dt ≈ 0.4 so off the continuous
    model by design) have decayed by e^−10; the slow pole (−6.2 1/s, ω·dt = 0.006) is then
    the response, and sampling and float32 observations keep the two within 1 % of the error at
    the start (measured: 0.12 %).
    """
    env = gym.make("ContactForce-v0", **ENV_KWARGS)
    pol = ReactionCompensation(env)
    idx = {n: i for i, n in enumerate(env.unwrapped.observation_names)}
    obs, _ = env.reset(seed=0)
    observations, done = [obs], False
    while not done:
        obs, _, te, tr, info = env.step(pol.predict(obs)[0])
        observations.append(obs)
        done = te or tr
    o = np.array(observations, dtype=float)
    ka, kv, kp, ke, kfp, kfv, kfi = 1.0, 20.0, 100.0, 150.0, 1000.0, 5.0, 6000.0
    xd, x0, fd = 1.5, 1.2, 20.0
    k1 = round((info["contact_time"] + 0.03) / 1e-3)
    assert control.contact_switch(o[k1, idx["f_x"]]) > 0.999
    state0 = np.array([o[k1, idx["int_ef_x"]], fd - o[k1, idx["f_x"]], -ke * o[k1, idx["x_dot"]]])
    a3, a2, a1, a0 = ka / ke, kv / ke + kfv, kp / ke + kfp, kfi
    phi = kp * (x0 - xd) + kp * fd / ke
    A = np.array([[0, 1, 0], [0, 0, 1], [-a0 / a3, -a1 / a3, -a2 / a3]])
    w, V = np.linalg.eig(A)
    eq = np.array([phi / a0, 0.0, 0.0])
    c = np.linalg.solve(V, state0 - eq)
    t = np.arange(o.shape[0] - k1) * 1e-3
    model = ((V[None] * (np.exp(np.outer(t, w)) * c)[:, None, :]).sum(-1).real + eq)[:, 1]
    simulated = fd - o[k1:, idx["f_x"]]
    assert np.max(np.abs(model - simulated)) < 0.01 * abs(state0[1])


def test_gains_either_side_of_the_stability_bound():
    kfp, kfv = 10.0, 0.1  # a low bound (373 1/s), far from the 1 ms sampling limit
    bound = control.max_stable_kfi(kfp, kfv, 150.0)
    env = gym.make("ContactForce-v0", force_limit=np.inf, **ENV_KWARGS)
    stable = run_episode(env, ReactionCompensation(env, kfp=kfp, kfv=kfv, kfi=0.5 * bound), seed=0)
    m = stable.metrics
    assert not m["terminated"] and abs(m["steady_state_error_pct"]) < 1.0
    with pytest.warns(StabilityWarning, match="stability bound"):
        unstable_policy = ReactionCompensation(env, kfp=kfp, kfv=kfv, kfi=1.25 * bound)
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        obs, r, te, tr, info = env.step(unstable_policy.predict(obs)[0])
        done = te or tr
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert all(np.all(np.isfinite(np.asarray(v, dtype=float))) for k, v in info.items() if k != "contact_time")
    assert te and info["sim_unstable"]


def test_paper_gains_are_within_the_bound_and_do_not_warn():
    env = gym.make("ContactForce-v0", **ENV_KWARGS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ReactionCompensation(env)
    assert control.PAPER_KFI < control.max_stable_kfi(control.PAPER_KFP, control.PAPER_KFV, 150.0)


@pytest.mark.integration
def test_stiffness_sensitivity_behaves_as_section_3_4_describes():
    """Paper §3.4: K̂e off by up to ±40 %.

    Checked here: every case settles; below 20 % the overshoot moves by under half a point (the
    paper: "too small to be recorded"); for an underestimate, overshoot grows and convergence gets
    faster as the error grows (the paper's two trends).  The paper's "not above 15 % at 40 %" is
    not asserted: here −40 % gives about 21 % (evaluate.py reports the claim beside the figure).
    """
    m = {
        err: evaluate(
            lambda env, err=err: ReactionCompensation(env, stiffness_estimate=150.0 * (1 + err)), dict(ENV_KWARGS), [0]
        )[0].metrics
        for err in (-0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4)
    }
    for err, mm in m.items():
        assert not mm["terminated"] and mm["settling_time_s"] is not None, err
        assert mm["overshoot_pct"] < 30.0, err
    for err in (-0.1, 0.1):
        assert abs(m[err]["overshoot_pct"] - m[0.0]["overshoot_pct"]) < 0.5
    under = [m[e] for e in (-0.2, -0.3, -0.4)]
    assert under[0]["overshoot_pct"] < under[1]["overshoot_pct"] < under[2]["overshoot_pct"]
    assert m[-0.4]["settling_time_s"] < m[-0.2]["settling_time_s"] < m[0.0]["settling_time_s"]


def test_policies_batch_and_refuse_the_wrong_mode():
    env = gym.make("ContactForce-v0", **ENV_KWARGS)
    obs, _ = env.reset(seed=0)
    batch = np.stack([obs, obs, obs])
    for cls in (PositionOnly, Parallel, ReactionCompensation):
        pol = cls(env)
        single, _ = pol.predict(obs)
        many, _ = pol.predict(batch)
        assert single.shape == (2,) and many.shape == (3, 2) and np.allclose(many, single)
    with pytest.raises(ValueError, match="action_mode"):
        Parallel(gym.make("ContactForce-v0", action_mode="torque"))
    with pytest.raises(ValueError, match="stiffness_estimate"):
        ReactionCompensation(gym.make("ContactForce-v0", action_mode="gains"), stiffness_estimate=100.0)


def test_stable_poles_beats_rc_on_the_nominal_wall_and_holds_a_wall_eight_times_stiffer(regulation):
    """RC's law with its poles placed in the stability-aware box (ζ 1.2, ωf at the box's top, 475 rad/s
    on the clean loop): below the paper's gains' RMS error on the nominal wall (0.78 against 0.82 N),
    and stable, settled within 0.1 N, on a wall of 8 K̂e (1200 N/m), which the box was built for."""
    from rcforce_gym.agents import StablePoles
    from rcforce_gym.agents.analytic import STABLE_POLES_ENV_KWARGS

    nominal = evaluate(StablePoles, {"task": "regulation", **STABLE_POLES_ENV_KWARGS}, [0])[0].metrics
    assert nominal["rms_force_error_N"] < 0.97 * regulation["reaction_compensation"].metrics["rms_force_error_N"]
    stiff = evaluate(StablePoles, {"task": "regulation", "wall_stiffness": 1200.0, **STABLE_POLES_ENV_KWARGS}, [0])[0]
    assert not stiff.metrics["terminated"] and abs(stiff.metrics["steady_state_error_N"]) < 0.1
    with pytest.raises(ValueError, match="gains_stiffness_margin"):
        StablePoles(gym.make("ContactForce-v0", action_mode="gains"))
    with pytest.raises(ValueError, match=r"action must be 3 numbers in \[-1, 1\]"):
        StablePoles(gym.make("ContactForce-v0", **STABLE_POLES_ENV_KWARGS), action=(1.0, 2.0, 0.0))
    env = gym.make("ContactForce-v0", **STABLE_POLES_ENV_KWARGS)
    obs, _ = env.reset(seed=0)
    pol = StablePoles(env)
    assert pol.predict(obs)[0].shape == (3,) and pol.predict(np.stack([obs, obs]))[0].shape == (2, 3)


@pytest.mark.parametrize("space", ["residual", "torque"])
def test_bounded_rc_is_rc_at_full_range_and_misses_the_nominal_target_in_the_from_scratch_space(regulation, space):
    """RC's law sent through a from-scratch agent's action space (benchmarks/replacement_ceiling.py).

    At full range (v up to 3e4 N, or a 1e5 N m torque correction) and frame_skip 1 only the action's
    parametrization differs from RC, so the RMS force error agrees to 1 mN.  In the space the agent
    learns in (residual: s 100 N, frame_skip 5; torque: s_τ 50 N m, frame_skip 10; random actions
    survive in both) the paper's gains, a slow and the fastest stable pole placement all stay above
    1.5× RC's error on the nominal wall (measured 2.0–4.4 N against 0.82 N): the replacing configurations' nominal
    target is out of reach of this law family there."""
    from rcforce_gym import actions
    from rcforce_gym.agents.analytic import (
        BOUNDED_ENV_KWARGS,
        BOUNDED_TORQUE_ENV_KWARGS,
        BoundedReactionCompensation,
        BoundedTorqueReactionCompensation,
    )

    policy, kwargs, scale, full, agent = {
        "residual": (BoundedReactionCompensation, BOUNDED_ENV_KWARGS, "residual_scale", 3.0e4, (100.0, 5)),
        "torque": (BoundedTorqueReactionCompensation, BOUNDED_TORQUE_ENV_KWARGS, "torque_scale", 1.0e5, (50.0, 10)),
    }[space]
    rc = regulation["reaction_compensation"].metrics["rms_force_error_N"]
    same = evaluate(policy, {"task": "regulation", **kwargs, scale: full}, [0])[0].metrics
    assert same["rms_force_error_N"] == pytest.approx(rc, abs=1e-3) and same["clipped_fraction"] == 0
    g = control.PositionGains()
    laws = [(control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)]
    laws += [
        tuple(actions.action_to_pole_gains(np.array([a0, 1.0, -0.3]), 150.0, g.ka, g.kv, g.kp)) for a0 in (0.0, 1.0)
    ]
    scratch = {"task": "regulation", **kwargs, scale: agent[0], "frame_skip": agent[1]}
    for gains in laws:
        m = evaluate(lambda env, gains=gains: policy(env, *gains), scratch, [0])[0].metrics
        assert not m["terminated"] and m["clipped_fraction"] == 0  # saturated by the policy, never by the env
        assert m["rms_force_error_N"] > 1.5 * rc, gains
    with pytest.raises(ValueError, match="make the env with"):
        policy(gym.make("ContactForce-v0", **ENV_KWARGS))  # the paper's full-range residual
    with pytest.raises(ValueError, match=f"'{kwargs['action_mode']}' mode"):
        policy(gym.make("ContactForce-v0", action_mode="gains"))
    if space == "torque":
        with pytest.raises(ValueError, match="torque_base"):
            policy(gym.make("ContactForce-v0", action_mode="torque", torque_base="none"))


def test_the_torque_instrument_uses_the_arms_own_inertia():
    """BoundedTorqueReactionCompensation's closed-form M(q) equals MuJoCo's at random joint angles."""
    import mujoco

    from rcforce_gym.agents.analytic import BOUNDED_TORQUE_ENV_KWARGS, BoundedTorqueReactionCompensation

    env = gym.make("ContactForce-v0", **BOUNDED_TORQUE_ENV_KWARGS)
    pol = BoundedTorqueReactionCompensation(env)
    model = env.unwrapped.physics.mj_model()
    data = mujoco.MjData(model)
    q = np.random.default_rng(0).uniform(-np.pi, np.pi, (5, 2))
    for qi, mi in zip(q, pol.mass_matrix(q)):
        data.qpos[:] = qi
        mujoco.mj_forward(model, data)
        dense = np.zeros((2, 2))
        mujoco.mj_fullM(model, data, dense)
        np.testing.assert_allclose(mi, dense, rtol=1e-12, atol=1e-12)


def test_tuning_objective_and_the_papers_pair():
    assert objective({"terminated": 0.0, "overshoot_pct": 50.0, "force_error_1s_N": 2.0}) == pytest.approx(0.6)
    assert objective({"terminated": 1.0, "overshoot_pct": 5.0, "force_error_1s_N": 0.0}) == np.inf
    # the paper's (0.001, 0.7) read as (CF, CI) lies beyond parallel's stability limit in this loop
    assert PAPER_PAIR[1] > parallel_ci_bound(PAPER_PAIR[0])


def test_classic_baselines_regulate_the_nominal_wall():
    from rcforce_gym.agents import Admittance, Hybrid, Impedance
    from rcforce_gym.running.rollout import BatchMember, evaluate_batch

    results = evaluate_batch(
        {"task": "regulation", **ENV_KWARGS}, [BatchMember(c, [0]) for c in (Impedance, Admittance, Hybrid)]
    )
    for cls, res in zip((Impedance, Admittance, Hybrid), results):
        m = res[0].metrics
        assert not m["terminated"] and abs(m["steady_state_error_pct"]) < 1.0, cls.name
        assert m["overshoot_pct"] < 10.0, cls.name


def test_rc_tracks_the_tangential_reference_once_the_impact_is_past():
    """With an exactly normal wall force nothing integrates along the wall; RC's tangential
    error after tc + 0.5 s is the position loop's own (measured 0.14 mm RMS; 1.22 mm with the
    tendon wall's tangential leak, 0.10 mm in an exact-spring simulation of the same loop)."""
    res = evaluate(ReactionCompensation, {"task": "tracking", **ENV_KWARGS}, [0])[0]
    after = res.record["time"] > res.metrics["contact_time_s"] + 0.5
    assert np.sqrt(np.mean(res.record["tangential_error"][after] ** 2)) < 0.3e-3


def test_tilted_wall_rc_regulates_the_true_normal_force_from_the_geometry():
    """On a wall tilted 0.4 rad, RC's normal force settles within 1 % of fd, computed from
    the tip's penetration along the true normal, and the tip stays on the wall, sliding along it.

    Its motion along the wall lags the reference: the paper's switch σ is per world axis, so once
    the force has a y component the force damping kfv K̂e ẋ (750 N s/m) acts on the tangent too,
    and the tip covers less than half of the reference's travel along the wall (measured 19 %)."""
    from rcforce_gym.tasks import NOMINAL_WALL_POINT

    angle = 0.4
    res = evaluate(ReactionCompensation, {"task": "tracking", "wall_normal_angle": angle, **ENV_KWARGS}, [0])[0]
    rec, m = res.record, res.metrics
    n = np.array([np.cos(angle), np.sin(angle)])
    t = np.array([-n[1], n[0]])
    depth = (rec["position"] - NOMINAL_WALL_POINT) @ n
    np.testing.assert_allclose(rec["force"], 150.0 * np.maximum(depth, 0.0), atol=1e-9)  # the spring along the true n
    settled = rec["time"] > rec["time"][-1] - 0.2
    assert np.max(np.abs(rec["force"][settled] - rec["force_desired"][settled])) < 0.01 * 20.0 * 1.25
    assert m["contact_losses"] == 0
    along = (rec["position"] - NOMINAL_WALL_POINT) @ t
    reference = (rec["position_desired"] - NOMINAL_WALL_POINT) @ t
    after = rec["time"] > m["contact_time_s"] + 0.1  # past the impact
    assert np.all(depth[after] > 0.05)  # on the wall throughout, pressing
    assert 0.05 < np.ptp(along[after]) < 0.5 * np.ptp(reference[after])  # it slides, but lags the reference


@pytest.mark.integration
def test_hybrid_told_the_wrong_normal_degrades_on_a_tilted_wall():
    from rcforce_gym.agents import Hybrid
    from rcforce_gym.running.rollout import BatchMember, evaluate_batch

    rms = {}
    for angle in (0.0, 0.4):
        results = evaluate_batch(
            {"task": "tracking", "wall_normal_angle": angle, **ENV_KWARGS},
            [BatchMember(Hybrid, [0]), BatchMember(ReactionCompensation, [0])],
        )
        rms[angle] = [r[0].metrics["rms_force_error_N"] for r in results]
    assert rms[0.4][0] > 1.3 * rms[0.0][0]  # hybrid (told the normal is x) loses force tracking
    assert rms[0.4][1] < 1.05 * rms[0.0][1]  # RC does not


def test_at_angle_zero_the_walls_frame_is_x_and_y():
    res = evaluate(ReactionCompensation, {"task": "tracking", **ENV_KWARGS}, [0])[0]
    env = gym.make("ContactForce-v0", task="tracking", **ENV_KWARGS)
    pol = ReactionCompensation(env)
    obs, info = env.reset(seed=0)
    forces, tangential, done = [info["force_true"][0]], [info["position_desired"][1] - info["position"][1]], False
    while not done:
        obs, _, te, tr, info = env.step(pol.predict(obs)[0])
        forces.append(info["force_true"][0])
        tangential.append(info["position_desired"][1] - info["position"][1])
        done = te or tr
    # exact: evaluate's rollout and this loop are the same episode, replayed
    assert np.array_equal(res.record["force"], forces) and np.array_equal(res.record["tangential_error"], tangential)


class _ConstantGains:
    """One gains-mode action at every step (a fixed law of the poles box)."""

    action_mode = "gains"

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.action.copy(), None


@pytest.mark.integration
def test_the_fast_clean_loop_law_fails_the_sensor_loop():
    """Why the gains agents observe the loop (README, observe_loop): the fixed law of poles
    (500 rad/s, ζ 1.0, p 1.5 1/s) beats RC on the clean 1 kHz loop, and on the 500 Hz sensor loop
    (delay, filter, bias) never touches the wall: no fixed law serves both."""
    from rcforce_gym.protocol.distributions import REALISTIC_SENSOR

    fast = _ConstantGains((1.0, 0.59, -0.3))
    for task in ("regulation", "tracking"):
        law = evaluate(fast, {"action_mode": "gains", "frame_skip": 5, "task": task}, [0])[0].metrics
        rc = evaluate(ReactionCompensation, {"task": task, **ENV_KWARGS}, [0])[0].metrics
        assert law["rms_force_error_N"] < 0.92 * rc["rms_force_error_N"], task  # 0.725 vs 0.820 N, 0.504 vs 0.570 N
        sensor = evaluate(fast, {"action_mode": "gains", "frame_skip": 2, "task": task, **REALISTIC_SENSOR}, [0])[
            0
        ].metrics
        assert sensor["contact_time_s"] is None and sensor["rms_tangential_error_m"] > 0.1, task


def test_bumpless_gains_integral_keeps_the_force_through_a_gain_change():
    """gains_integral="bumpless" integrates kfi ef: with constant gains it is the paper's law (to
    the float32 observation's rounding of ∫ef); when kfi grows tenfold on a settled contact the
    paper's kfi ∫ef jumps v by the held integral and the force leaves fd (0.86 N), the bumpless
    law's barely moves (0.015 N, from kfp and kfv, which the slow pole also sets)."""
    settle, after = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])  # p from 3 to 30 1/s: kfi × 10
    runs = {}
    for law in ("paper", "bumpless"):
        env = gym.make("ContactForce-v0", action_mode="gains", gains_integral=law)
        env.reset(seed=0)
        forces = []
        for k in range(1600):  # contact at 0.14 s; kfi changes at 1.5 s, the slow pole (3 1/s) settled
            _, _, te, tr, info = env.step(settle if k < 1500 else after)
            assert not (te or tr)
            forces.append(float(np.dot(info["force_true"], info["wall_normal"])))
        runs[law] = np.array(forces)
    np.testing.assert_allclose(runs["paper"][:1500], runs["bumpless"][:1500], rtol=1e-5, atol=1e-5)
    assert abs(runs["paper"][1499] - 20.0) < 0.05  # settled on fd before the change
    jump = {law: np.max(np.abs(f[1500:1550] - 20.0)) for law, f in runs.items()}
    assert jump["paper"] > 0.5 and jump["bumpless"] < 0.05 * jump["paper"], jump
    with pytest.raises(ValueError, match="gains_integral"):
        gym.make("ContactForce-v0", gains_integral="smooth")
