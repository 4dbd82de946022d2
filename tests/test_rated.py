"""The rated arm: the actuator stage, the plant the servo knows only nominally, the drifting sensor with
its tool load, and what a policy may observe (docs/benchmark.md, "The rated arm")."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from conftest import shipped_agents, within_ulps

from rcforce_gym import arm_model, kinematics
from rcforce_gym.actuator import FRANKA_RESEARCH_3, RATED_ARM, joint_torque_at
from rcforce_gym.agents import PositionOnly, ReactionCompensation
from rcforce_gym.measurement.metrics import record_from_infos
from rcforce_gym.presets import PRESETS
from rcforce_gym.protocol.distributions import RATED_HARDWARE_RANDOMIZATION

RATING = FRANKA_RESEARCH_3


def _rc_episode(seed=0, policy_class=ReactionCompensation, **kwargs):
    """RC (or ``policy_class``, through the paper's interface) on the rated arm; per-control-step infos and the env."""
    env = gym.make("ContactForcePaper-v0", **{**RATED_ARM, **kwargs})
    policy = policy_class(env)
    obs, info = env.reset(seed=seed)
    infos, done = [info], False
    while not done:
        obs, _, te, tr, info = env.step(policy.predict(obs)[0])
        infos.append(info)
        done = te or tr
    return infos, env


def test_the_motor_torque_stays_within_the_rating_and_its_rate():
    infos, env = _rc_episode()
    record = record_from_infos(infos)  # the single env's info carries what the headline needs
    assert record["duration"] == 2.0 and tuple(record["torque_limit"]) == RATING.torque_limit
    tau = np.array([i["torque"] for i in infos[1:]])
    limit = np.array(RATING.torque_limit)
    step = RATING.torque_rate_limit * env.unwrapped.control_period
    assert np.all(np.abs(tau) <= limit + 1e-12)
    assert np.all(np.abs(np.diff(tau, axis=0)) <= step + 1e-9)
    assert np.any(np.abs(np.diff(tau, axis=0)) > 0.99 * step)  # the rate limit binds at the impact
    # the first command moves from the nominal gravity torques the drives held at rest
    q0 = env.unwrapped.core.start[0]
    gravity = arm_model.arm_dynamics(kinematics.inverse_kinematics(q0)[None], np.zeros((1, 2)),
                                   env.unwrapped.core.nominal_arm)[1][0]  # fmt: skip
    assert np.all(np.abs(tau[0] - gravity) <= step + 1e-9)
    assert any(i["contact"] for i in infos)


def test_the_joints_apply_the_motor_torque_less_friction():
    """MuJoCo's applied controls are kt τm − fc tanh(q̇/vc) − b q̇, with the episode's friction and torque constant."""
    env = gym.make("ContactForcePaper-v0", **RATED_ARM, friction_scale=2.0, viscous_friction=0.05,
                   torque_constant_scale=0.9)  # fmt: skip
    core = env.unwrapped.core
    obs, _ = env.reset(seed=0)
    policy = ReactionCompensation(env)
    for _ in range(40):
        qdot = core.now["qdot"][0].copy()
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        ctrl = core.physics.batch.bind("ctrl")[0, :2]
        for k in range(2):
            fc = 2.0 * RATING.coulomb_friction[k]
            expected = 0.9 * info["torque"][k] - fc * np.tanh(qdot[k] / RATING.coulomb_velocity[k]) - 0.05 * qdot[k]
            assert ctrl[k] == pytest.approx(expected, abs=1e-12)
    assert joint_torque_at(10.0, 0.0, 1.0, 0.5, 0.2, 0.1) == 10.0  # no friction at rest


def test_a_joint_past_its_rated_speed_ends_the_episode_as_unsafe():
    env = gym.make("ContactForce-v0", action_mode="torque", torque_base="none", **RATED_ARM)
    env.reset(seed=0)
    for k in range(2000):
        _, _, terminated, truncated, info = env.step(np.array([1.0, -1.0]))
        if terminated or truncated:
            break
    assert terminated and info["unsafe_speed"] and not info["unsafe_force"] and not info["sim_unstable"]
    assert np.max(np.abs(info["joint_velocity"])) > min(RATING.rated_speed)
    assert np.max(np.abs(info["joint_velocity"])) < 1.2 * max(RATING.rated_speed)  # ended at the crossing


def test_the_plant_is_drawn_per_episode_while_the_servo_keeps_the_nominal_arm():
    env = gym.make("ContactForcePaper-v0", **RATED_ARM, task="regulation", randomize=RATED_HARDWARE_RANDOMIZATION)
    core = env.unwrapped.core
    nominal = arm_model.lumped_links(1.0, RATED_ARM["tool_mass"])
    masses, drives = [], []
    for seed in range(5):
        env.reset(seed=1_100_000 + seed)
        plant = core.physics.link_inertia()
        p = core.params
        expected = arm_model.lumped_links(p["link_mass_scale"][0], RATED_ARM["tool_mass"] + p["payload"][0])
        assert plant.m2[0] == pytest.approx(expected.m2, rel=1e-12)
        masses.append((float(plant.m1[0]), float(plant.m2[0])))
        # the drives' friction and torque constant are the episode's too, and the servo never reads them
        e = core.ep[0]
        assert e["coulomb"] == pytest.approx(np.array(RATING.coulomb_friction) * p["friction_scale"][0], rel=1e-15)
        assert e["viscous"] == pytest.approx(p["viscous_friction"][0], abs=1e-15)
        assert e["torque_constant"] == p["torque_constant_scale"][0]
        drives.append((float(p["friction_scale"][0]), float(p["torque_constant_scale"][0])))
        # the servo's model: the nominal arm, whatever the plant
        assert tuple(core.nominal_arm) == pytest.approx(tuple(nominal), rel=1e-15)
        assert core._arm[:6] == pytest.approx(np.array(nominal), rel=1e-15)
        model = core.physics.mj_model(0)
        link2 = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "link2")
        assert model.body_mass[link2] == pytest.approx(expected.m2, rel=1e-12)
        assert model.body_mass[link2] != pytest.approx(nominal.m2, rel=1e-6)
    assert len(set(masses)) == 5 and len(set(drives)) == 5  # every episode its own arm and drives


def test_an_ideal_arm_refuses_plant_draws_naming_the_actuator():
    with pytest.raises(ValueError, match="actuator"):
        gym.make("ContactForce-v0", payload=0.2)
    with pytest.raises(ValueError, match="actuator"):
        gym.make("ContactForce-v0", randomize={"link_mass_scale": (0.9, 1.1)})
    with pytest.raises(ValueError, match="tool_mass"):
        gym.make("ContactForce-v0", tool_mass=0.1)
    env = gym.make("ContactForce-v0")
    with pytest.raises(ValueError, match="actuator"):
        env.reset(seed=0, options={"friction_scale": 2.0})


def test_the_tared_offset_drifts_away_at_the_drift_rate():
    """With a drifting offset b0 + r t the tare (the mean of the readings until contact) leaves a residual
    r (t − t̄) that grows after contact, t̄ the mean time of the tared readings.  The same episode with no
    drift is the reference (position control holds the contact; the paper's laws overrun the rated speed
    at the impact): no noise, no filter.  The servo's reaction compensation reads the drifted force, so
    the two plants part by a little: the difference follows the drift model to 0.1 % of its growth."""
    drift = np.array([0.02, -0.01])
    runs = [_rc_episode(policy_class=PositionOnly, force_bias=(0.3, -0.2), force_drift=d) for d in (drift, (0.0, 0.0))]
    (infos, env), (clean, _) = runs
    assert not infos[-1]["unsafe_speed"] and len(infos) == len(clean) == 2001
    t = np.array([i["time"] for i in infos])
    residual = [np.array([i["force"] for i in run]) - np.array([i["force_true"] for i in run]) for run, _ in runs]
    contact = int(np.argmax([i["contact"] for i in infos]))
    count = int(env.unwrapped.core.ep["tare_count"][0])
    assert abs(count - contact) <= 1  # the readings before contact were tared (the band may leave one out)
    t_bar = np.mean(t[:contact])
    k1 = int(np.searchsorted(t, t[contact] + 1.0 - 1e-9))  # one second after the tare stopped
    grown = residual[0] - residual[1]
    # the mean time of the tared readings is t̄ to within one control period
    assert grown[k1] == pytest.approx(drift * (t[k1] - t_bar), abs=np.abs(drift).max() * env.unwrapped.control_period)
    # after contact the tare is frozen: the residual grows at the drift rate exactly
    after = slice(contact + 1, None)
    growth = grown[after] - grown[contact + 1]
    model = drift * (t[after, None] - t[contact + 1])
    assert np.abs(growth - model).max() < 1e-3 * np.abs(model).max()
    assert abs(grown[k1, 0]) > 0.02  # it did drift: 0.02 N/s over 1.08 s


def test_in_free_motion_the_sensor_reads_the_tool_load():
    """The raw reading (what the pipeline compensates, put back) is the tool's m (a − g), a the tip's
    acceleration that MuJoCo gives for the torque the joints held."""
    env = gym.make("ContactForcePaper-v0", **{**RATED_ARM, "tare_force": False, "tool_mass": 0.5})
    core = env.unwrapped.core
    obs, _ = env.reset(seed=0)
    policy = ReactionCompensation(env)
    period = env.unwrapped.control_period
    model = core.physics.mj_model(0)
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    checked = 0
    for _ in range(60):
        v_before = core.now["velocity"][0].copy()
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        assert not info["contact"]
        raw = info["force"] + 0.5 * ((core.now["velocity"][0] - v_before) / period + np.array([0.0, arm_model.GRAVITY]))
        # MuJoCo's own acceleration at this state under the held controls
        core.physics.mj_data(0, data, model)
        data.ctrl[:2] = core.physics.batch.bind("ctrl")[0, :2]
        mujoco.mj_forward(model, data)
        jac = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jac, None, site)
        jdot = np.zeros((3, model.nv))
        mujoco.mj_jacDot(model, data, jdot, None, data.site_xpos[site], model.site_bodyid[site])
        accel = jac[:2] @ data.qacc + jdot[:2] @ data.qvel
        assert raw == pytest.approx(0.5 * (accel + np.array([0.0, arm_model.GRAVITY])), abs=1e-6)
        checked += 1
    assert checked == 60 and np.max(np.abs(accel)) > 0.1


def _hidden_draws():
    """Per-episode draws a policy must not be told, each changed from the nominal."""
    return [
        {"wall_stiffness": 400.0},
        {"wall_position": 1.22},
        {"force_bias": (0.04, -0.03)},
        {"force_drift": (0.02, 0.01)},
        {"force_noise_std": 0.03},
        {"payload": 0.4},
        {"link_mass_scale": 1.08},
        {"friction_scale": 1.7},
        {"viscous_friction": 0.08},
        {"torque_constant_scale": 0.92},
    ]


@pytest.mark.parametrize("env_id", sorted(PRESETS))
def test_no_hidden_draw_reaches_the_observation_before_the_plant_responds(env_id):
    """Every preset on the rated arm: the first observation and the contact level are the same whatever the
    episode's hidden draws (its wall, sensor offset, drift and noise, payload, masses, friction, torque
    constant); the wall's draws change nothing until the tip touches it."""
    env = gym.make(env_id, **RATED_ARM)
    core = env.unwrapped.core
    reference, _ = env.reset(seed=3)
    level, band = core.ep["contact_level"].copy(), core.ep["tare_band"].copy()
    zero = np.zeros(env.action_space.shape)
    free = [env.step(zero) for _ in range(20)]
    for draw in _hidden_draws():
        obs, _ = env.reset(seed=3, options=draw)
        assert np.array_equal(obs, reference), draw
        assert np.array_equal(core.ep["contact_level"], level) and np.array_equal(core.ep["tare_band"], band), draw
        if set(draw) <= {"wall_stiffness", "wall_position"}:
            for k in range(20):
                obs, _, _, _, info = env.step(zero)
                if np.any(info["force_true"]) or np.any(free[k][4]["force_true"]):
                    break  # the tip touched one of the walls
                assert np.array_equal(obs, free[k][0]), (draw, k)


def test_every_policy_of_a_scenario_reads_its_sensor_through_the_same_pipeline():
    """Over the scenario definitions: each policy's env arguments in a scenario (its interface on the
    scenario's arguments) agree on everything the sensor and its pipeline are, whatever the policy."""
    from rcforce_gym.policies.specs import baseline_specs, learned_spec
    from rcforce_gym.protocol.scenarios import SENSOR_PIPELINE, benchmark_scenarios
    from rcforce_gym.running.runner import env_kwargs_for, jobs_for

    sensor_keys = (*SENSOR_PIPELINE, "force_noise_std", "force_bias", "force_drift", "sensor_delay", "force_filter_hz",
                   "force_noise_rating", "tool_mass", "contact_threshold", "control_frequency")  # fmt: skip
    specs = [s for spec in baseline_specs() for s in spec.expand()] + [
        learned_spec(p) for p in shipped_agents().values()
    ]
    scenarios = benchmark_scenarios("full", episodes=1)
    for scenario in scenarios:
        pipelines = {
            spec.name: {k: env_kwargs_for(spec, scenario).get(k) for k in sensor_keys}
            for spec, _ in jobs_for(specs, [scenario])
        }
        assert len({json_key(p) for p in pipelines.values()}) == 1, (scenario.name, pipelines)
        assert all(p["tare_force"] is True for p in pipelines.values()), scenario.name  # every scenario tares
    assert len(specs) > 20 and any(s.group == "rated_hardware" for s in scenarios)


def json_key(d):
    import json

    return json.dumps(d, sort_keys=True)


def test_no_rated_episode_exceeds_the_torque_limit_or_runs_past_the_rated_speed_unended():
    """On every rated scenario of the quick benchmark, every policy: the peak joint torque within the drive's
    limit, and an episode whose joint ran past the rated speed ended unsafe there."""
    from rcforce_gym.policies.specs import baseline_specs, learned_spec
    from rcforce_gym.protocol.scenarios import PAPER_GROUPS, benchmark_scenarios
    from rcforce_gym.running.runner import run_benchmark

    scenarios = [s for s in benchmark_scenarios("quick") if s.group not in PAPER_GROUPS]
    specs = [*baseline_specs(), *(learned_spec(p) for p in list(shipped_agents().values())[::3])]
    rows = run_benchmark(specs, scenarios, progress=False)
    assert len(rows) >= len(scenarios) * 10
    for r in rows:
        assert r["peak_torque_Nm"] <= max(RATING.torque_limit) + 1e-9, (r["policy"], r["scenario"])
        if r["peak_joint_speed_rad_s"] > min(RATING.rated_speed):
            assert r["terminated"], (r["policy"], r["scenario"])


def _servo_torque(x, arm, gains, links):
    """What the inverse-dynamics servo commands (N m) with v = 0 from the state ``x`` (a ``now`` record) and
    the arm model ``arm`` (a LinkInertia): eq. 4's acceleration through M J⁻¹ plus the bias and Jᵀ f."""
    from rcforce_gym import control

    u0, u1 = control.commanded_acceleration_at(x["position"], x["velocity"], x["xd"], x["xd_dot"], x["xd_ddot"],
                                               np.zeros(2), gains.ka, gains.kv, gains.kp)  # fmt: skip
    mass, bias = arm_model.arm_dynamics(x["q"][None], x["qdot"][None], arm)
    jac = kinematics.tip_jacobian_at(x["q"][0], x["q"][1], x["qdot"][0], x["qdot"][1], *links)
    return np.array(control.servo_at(mass[0, 0, 0], mass[0, 0, 1], mass[0, 1, 1], *bias[0], *jac, u0, u1,
                                     *x["sensed"]))  # fmt: skip


def test_the_servo_commands_with_the_nominal_arm_whatever_the_plant_carries():
    """On a plant with a 0.5 kg payload and links 10 % heavier, position control's torques (where no limit
    binds) are the nominal arm's servo to 1e-9 N m, and the plant's own model would have commanded others."""
    env = gym.make("ContactForcePaper-v0", **RATED_ARM, payload=0.5, link_mass_scale=1.1)
    core = env.unwrapped.core
    obs, _ = env.reset(seed=0)
    policy = PositionOnly(env)
    step = RATING.torque_rate_limit * env.unwrapped.control_period
    gains, links = core.config.position_gains, core.physics.link_lengths
    compared, apart = 0, 0.0
    for _ in range(300):
        x, before = core.now[0].copy(), core.ep["motor"][0].copy()
        nominal = _servo_torque(x, core.nominal_arm, gains, links)
        plant = _servo_torque(x, _plant_links(core), gains, links)
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        if np.all(np.abs(info["torque"] - before) < step - 1e-9) and not info["clipped"]:
            assert info["torque"] == pytest.approx(nominal, abs=1e-9)
            compared += 1
            apart = max(apart, float(np.max(np.abs(plant - nominal))))
        assert not terminated
    assert compared > 100 and apart > 1.0  # the plant's model would differ by over 1 N m


def _plant_links(core):
    """The plant's links of env 0 as a LinkInertia of floats."""
    return arm_model.LinkInertia(*(float(np.asarray(v).ravel()[0]) for v in core.physics.link_inertia()))


@pytest.mark.parametrize("sensor", ["hardware", "realistic"])
def test_no_contact_is_sensed_before_the_tip_touches_the_wall(sensor):
    """The tool's load, compensated through the sensor's filter and delay with the reading it corrects, never
    reads as contact in free motion: over drawn hardware episodes and the realistic 500 Hz sensor (with its
    noise), position control senses contact only once the true wall force is there."""
    from rcforce_gym.protocol.distributions import REALISTIC_SENSOR

    if sensor == "hardware":
        kwargs, seeds = {"randomize": RATED_HARDWARE_RANDOMIZATION}, range(1_100_000, 1_100_012)
    else:
        kwargs, seeds = dict(REALISTIC_SENSOR), range(3)
    env = gym.make("ContactForcePaper-v0", **RATED_ARM, **kwargs)
    policy = PositionOnly(env)
    sensed = 0
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        touched = False
        for _ in range(400):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            touched = touched or np.any(info["force_true"] != 0.0)
            if info["contact"]:
                assert touched, (sensor, seed, info["time"])
                sensed += 1
                break
            assert not (terminated or truncated)
    assert sensed == len(seeds), (sensor, sensed)  # every episode reached the wall: the check above ran in each


def test_friction_that_a_control_period_could_reverse_is_refused_naming_the_arguments():
    """Friction held over a control period must only slow a joint: a slow loop, or friction and light links
    at the ends of their ranges, are refused at make and at reset."""
    with pytest.raises(ValueError, match="control_frequency"):
        gym.make("ContactForce-v0", **RATED_ARM, control_frequency=10.0)
    with pytest.raises(ValueError, match="friction_scale"):
        gym.make("ContactForce-v0", **RATED_ARM, control_frequency=250.0,
                 randomize={"friction_scale": (1.0, 10.0), "link_mass_scale": (0.5, 1.0)})  # fmt: skip
    env = gym.make("ContactForce-v0", **RATED_ARM, control_frequency=250.0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="viscous_friction"):
        env.reset(seed=0, options={"viscous_friction": 10.0, "friction_scale": 10.0})
    gym.make("ContactForce-v0", **RATED_ARM, randomize=RATED_HARDWARE_RANDOMIZATION)  # the benchmark's ranges pass


def test_the_papers_reproduction_is_the_one_before_the_rated_arm_bit_for_bit():
    """Every analytic baseline on the paper's scenarios (regulation, tracking, the whole §3.4 sweep, the ideal
    arm) gives exactly the values it gave before the rated arm existed: tests/golden/paper_baselines.csv is
    their episode rows of the --full run at e0efcb3 (every metric of that time, the return)."""
    import csv
    from pathlib import Path

    from rcforce_gym.policies.specs import baseline_specs
    from rcforce_gym.protocol.scenarios import PAPER_GROUPS, benchmark_scenarios
    from rcforce_gym.running.runner import run_benchmark

    with open(Path(__file__).parent / "golden" / "paper_baselines.csv", newline="") as fh:
        golden = list(csv.DictReader(fh))
    scenarios = [s for s in benchmark_scenarios("full") if s.group in PAPER_GROUPS]
    rows = {
        (r["policy"], r["scenario"], r["seed"]): r for r in run_benchmark(baseline_specs(), scenarios, progress=False)
    }
    assert len(golden) == len(rows) == 34
    for g in golden:
        # the run of that time named the hindsight-best law "oracle"
        row = rows[{"oracle": "hindsight_best"}.get(g["policy"], g["policy"]), g["scenario"], int(g["seed"])]
        for key, text in g.items():
            if key in ("policy", "scenario", "seed"):
                continue
            value = row[key]
            assert (value is None) == (text == ""), (g["policy"], g["scenario"], key)
            if value is not None:
                # written by another commit's run, maybe on another CPU: to a few ulps (a changed trajectory is
                # many ulps off in an error metric; a last bit of a reduction or a libm call is not)
                assert within_ulps(float(value), float(text)), (g["policy"], g["scenario"], key, value, text)


def test_the_vector_env_reports_the_same_episode_facts_as_the_single_env():
    """episode_duration (s) and the per-joint torque_limit (N m; masked off for ideal drives) in the vector
    env's infos, as the single env's info gives them."""
    envs = gym.make_vec("ContactForceRated-v0", num_envs=2, vectorization_mode="vector_entry_point", task="tracking")
    _, info = envs.reset(seed=0)
    single = gym.make("ContactForceRated-v0", task="tracking").reset(seed=0)[1]
    assert info["episode_duration"].tolist() == [single["episode_duration"]] * 2 == [4.0, 4.0]
    assert info["_torque_limit"].all() and info["torque_limit"].tolist() == [list(single["torque_limit"])] * 2
    ideal = gym.make_vec("ContactForce-v0", num_envs=2, vectorization_mode="vector_entry_point")
    _, info = ideal.reset(seed=0)
    assert not info["_torque_limit"].any() and "torque_limit" not in gym.make("ContactForce-v0").reset(seed=0)[1]
