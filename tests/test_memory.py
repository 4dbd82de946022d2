"""The realistic hardware and what adapts to it: the sensor tare, the observation history, a torque
limit drawn per episode, the adaptive anchor's wall fit, the oracle told the wall, the metric of an
episode that never touches the wall and the gap-closed statistic."""

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym.agents.adaptive import MIN_SAMPLES, ORACLE_GRID, AdaptivePoles
from rcforce_gym.measurement.metrics import episode_metrics, make_record
from rcforce_gym.measurement.statistics import gap_closed, paired_gap_closed
from rcforce_gym.observation import HISTORY_ENTRIES, OBS_F, OBS_X, OBS_X_DOT, history_names
from rcforce_gym.policies.specs import ORACLE, PolicySpec, baseline_specs
from rcforce_gym.presets import ADAPTIVE_ID, PRESETS

# the ideal arm's randomized hardware (the split before the rated arm), which the memory agents trained on
from rcforce_gym.protocol.distributions import IDEAL_ARM_HARDWARE_RANDOMIZATION
from rcforce_gym.protocol.scenarios import Scenario, benchmark_scenarios, drawn_parameters
from rcforce_gym.running.runner import run_benchmark

BIAS = (0.04, -0.03)


def _run(env, steps, action=None):
    obs, info = env.reset(seed=3)
    out = [(obs, info)]
    for _ in range(steps):
        a = np.zeros(env.action_space.shape) if action is None else action
        obs, _, terminated, truncated, info = env.step(a)
        out.append((obs, info))
        if terminated or truncated:
            break
    return out


def test_the_tare_removes_a_constant_offset_before_contact_and_keeps_it_after():
    """No noise: the first reading is the offset, so every tared reading in free space is exactly 0; the
    untared env reads the offset; the true force is the same in both, and once in contact the tared
    reading is the untared one minus the offset the tare froze at contact."""
    kw = dict(force_bias=BIAS, residual_base="none")
    raw = _run(gym.make("ContactForce-v0", **kw), 300)
    tared_env = gym.make("ContactForce-v0", tare_force=True, **kw)
    tared = _run(tared_env, 300)
    free = [i for i, (_, info) in enumerate(raw) if not info["contact"]][:50]
    assert len(free) == 50  # the loop below checks 50 steps in free space
    for i in free:
        assert np.array_equal(tared[i][0][OBS_F : OBS_F + 2], np.zeros(2, dtype=np.float32))
        np.testing.assert_allclose(raw[i][0][OBS_F : OBS_F + 2], BIAS, atol=1e-6)
        assert np.array_equal(tared[i][1]["force_true"], raw[i][1]["force_true"])
    tare = tared_env.unwrapped.core.ep["tare"][0]
    contact = [i for i, (_, info) in enumerate(tared) if info["contact"]]
    assert contact, "the residual v = 0 on the paper's law reaches the wall"
    # no noise: every reading before the touch is the offset itself, and the touch's readings are loads
    np.testing.assert_allclose(tare, BIAS, atol=1e-12)


def test_the_tare_averages_the_readings_that_read_no_load_and_is_nothing_on_a_clean_sensor():
    """On a noisy, offset sensor under zero raw torques (the same motion and the same noise draws with
    and without the tare: the tip drifts into the wall after 0.4 s), the tare is the running mean of the
    untared readings until contact, each taken only where it lies within 3 noise deviations of the mean
    so far along the normal, and every tared reading is the untared one minus the tare at that step.  On
    a sensor with no offset and no noise the tared env is the untared one bit for bit, through the
    contact and to the episode's end."""
    noise = 0.05
    kw = dict(action_mode="torque", torque_base="none", force_bias=BIAS, force_noise_std=noise)
    raw = _run(gym.make("ContactForce-v0", **kw), 1000)
    tared_env = gym.make("ContactForce-v0", tare_force=True, **kw)
    tared = _run(tared_env, 1000)
    contact = next(k for k, (_, info) in enumerate(tared) if info["contact"])
    assert contact > 300 and all(
        np.array_equal(a[1]["force_true"], b[1]["force_true"]) for a, b in zip(raw, tared, strict=True)
    )
    readings = np.array([obs[OBS_F : OBS_F + 2] for obs, _ in raw], dtype=np.float64)
    mean, count, left_out = np.zeros(2), 0, 0
    for k, reading in enumerate(readings[: contact + 1]):
        if count == 0 or reading[0] - mean[0] <= 3.0 * noise:  # the wall's normal is x
            count += 1
            mean += (reading - mean) / count
        else:
            left_out += 1
        np.testing.assert_allclose(tared[k][0][OBS_F : OBS_F + 2], reading - mean, atol=1e-6)  # float32
    assert readings[contact][0] - mean[0] > 3.0 * noise  # the reading that reads contact is a load: left out
    assert 1 <= left_out < 10  # the contact's reading, and the noise's upper 0.13 % tail
    assert tared_env.unwrapped.core.ep["tare_count"][0] == count
    np.testing.assert_allclose(tared_env.unwrapped.core.ep["tare"][0], mean, atol=1e-6)
    np.testing.assert_allclose(mean, BIAS, atol=4 * noise / np.sqrt(count))
    clean = dict(residual_base="none", task="tracking")
    plain, with_tare = (_run(gym.make("ContactForce-v0", tare_force=t, **clean), 4000) for t in (False, True))
    assert len(plain) == len(with_tare) and any(info["contact"] for _, info in plain)
    for (o1, i1), (o2, i2) in zip(plain, with_tare, strict=True):
        assert np.array_equal(o1, o2) and np.array_equal(i1["force"], i2["force"])


def test_the_history_holds_the_previous_control_steps_measurements_newest_first():
    env = gym.make("ContactForce-v0", observe_history=4, observe_loop=True)
    assert env.observation_space.shape == (25 + 3 + 4 * len(HISTORY_ENTRIES),)
    assert env.unwrapped.core.observation_names[-1] == "y_dot_lag4" == history_names(4)[-1]
    steps = _run(env, 30)
    first = steps[0][0]
    lags = first[28:].reshape(4, 6)
    now = np.r_[first[OBS_F : OBS_F + 2], first[OBS_X : OBS_X + 2], first[OBS_X_DOT : OBS_X_DOT + 2]]
    assert np.array_equal(lags, np.tile(now, (4, 1)))  # at a reset every lag holds the first measurement
    for k in range(5, len(steps)):
        lags = steps[k][0][28:].reshape(4, 6)
        for j in range(4):
            o = steps[k - 1 - j][0]
            past = np.r_[o[OBS_F : OBS_F + 2], o[OBS_X : OBS_X + 2], o[OBS_X_DOT : OBS_X_DOT + 2]]
            assert np.array_equal(lags[j], past)
        assert env.observation_space.contains(steps[k][0])


def test_the_vector_env_keeps_each_envs_own_history_and_tare():
    kw = dict(observe_history=3, tare_force=True, force_bias=BIAS, force_noise_std=0.02)
    single = gym.make("ContactForce-v0", **kw)
    envs = gym.make_vec("ContactForce-v0", num_envs=2, vectorization_mode="vector_entry_point", **kw)
    obs, _ = envs.reset(seed=[5, 6])
    o1, _ = single.reset(seed=6)
    assert np.array_equal(obs[1], o1)
    for _ in range(40):
        obs, *_ = envs.step(np.zeros((2, 2)))
        o1, *_ = single.step(np.zeros(2))
    assert np.array_equal(obs[1], o1)


def test_a_drawn_torque_limit_bounds_every_torque_and_survives_a_batch_with_a_fixed_one():
    """The hardware split draws its torque limit per episode; batched beside the torque-limited scenario
    (a fixed 100 N m option), its episodes keep their own draws."""
    seeds = (11, 12, 13)
    hardware = Scenario(
        "hw", "randomized_hardware", {"task": "regulation", "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION}, seeds
    )
    limited = Scenario("tl", "torque_limited", {"task": "regulation", "torque_limit": 100.0}, (0,))
    rows = run_benchmark([PolicySpec("stable_poles", "stable_poles")], [hardware, limited], progress=False)
    for r in rows:
        limit = 100.0 if r["scenario"] == "tl" else drawn_parameters(hardware.env_kwargs, r["seed"])["torque_limit"]
        assert 100.0 <= limit <= 400.0
        assert r["peak_torque_Nm"] <= limit + 1e-9
    # at least one drawn limit binds, and it is not the fixed scenario's 100 N m
    peaks = [r["peak_torque_Nm"] for r in rows if r["scenario"] == "hw"]
    assert max(peaks) > 100.0 + 1e-6


def test_drawn_parameters_are_the_envs_own_draw():
    kw = {"task": "regulation", "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION}
    env = gym.make("ContactForce-v0", **kw)
    for seed in (0, 7, 1_100_001):
        _, info = env.reset(seed=seed)
        drawn = drawn_parameters(kw, seed)
        p = env.unwrapped.core.params
        assert drawn["wall_stiffness"] == info["wall_stiffness"] and drawn["torque_limit"] == p["torque_limit"][0]
        assert drawn["sensor_delay"] == p["sensor_delay"][0] and tuple(drawn["force_bias"]) == tuple(p["force_bias"][0])


def test_an_episode_that_never_touches_the_wall_counts_its_target_as_its_error():
    n = 100
    t = np.arange(n) * 1e-3
    zeros2 = np.zeros((n, 2))
    tau = np.tile([3.0, 4.0], (n, 1))
    record = make_record(t, zeros2, zeros2, zeros2, zeros2, tau, np.zeros(n, bool), np.zeros(n, bool), False,
                         force_target=17.5)  # fmt: skip
    m = episode_metrics(record)
    # exact on any CPU: 17.5² = 306.25 and every partial sum of it are exact doubles, as is the square root
    assert m["rms_force_error_N"] == 17.5 and m["contact_time_s"] is None and m["overshoot_pct"] is None
    assert m["rms_torque_Nm"] == pytest.approx(5.0) and m["peak_torque_Nm"] == 4.0  # ‖(3, 4)‖ = 5


@pytest.mark.parametrize("stiffness", [100.0, 450.0])
def test_the_adaptive_anchor_fits_the_wall_it_touches(stiffness):
    """On a clean 1 kHz loop the least-squares slope of force against depth is the wall's stiffness
    (the fit starts above 1 N, well inside the linear spring); within 5 %."""
    env = gym.make(ADAPTIVE_ID, wall_stiffness=stiffness)
    policy = AdaptivePoles(env)
    obs, _ = env.reset(seed=0)
    start = np.ones(1, dtype=bool)
    for _ in range(400):
        action, _ = policy.predict(obs[None], episode_start=start)
        start[:] = False
        obs, _, terminated, _truncated, _ = env.step(action[0])
        assert not terminated
    fitted = policy.estimates()[0]
    assert policy._sums[0, 0] >= MIN_SAMPLES
    assert fitted == pytest.approx(stiffness, rel=0.05)


def test_the_hindsight_best_law_is_each_episodes_best_grid_law_told_its_wall():
    seeds = (21, 22, 23)
    scenario = Scenario("hw", "randomized_hardware", {"task": "regulation", "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION},
                        seeds)  # fmt: skip
    oracle = next(s for s in baseline_specs() if s.kind == ORACLE)
    rows = run_benchmark([oracle], [scenario], progress=False)
    assert [r["policy"] for r in rows] == ["hindsight_best"] * len(seeds)
    members = oracle.expand()
    assert len(members) == len(ORACLE_GRID) and any(m.told_the_wall for m in members)
    grid = run_benchmark(members, [scenario], progress=False)
    for r in rows:
        mine = [g["rms_force_error_N"] for g in grid if g["seed"] == r["seed"]]
        assert r["rms_force_error_N"] == min(mine)  # exact: the oracle's row is its grid member's episode, replayed
    # a told law's env runs with K̂e = the episode's true wall
    told = next(m for m in members if m.told_the_wall)
    env_kwargs = {**scenario.env_kwargs, **told.interface}
    ke = drawn_parameters(scenario.env_kwargs, 21)["wall_stiffness"]
    env = gym.make("ContactForce-v0", **env_kwargs)
    env.reset(seed=21, options={"stiffness_estimate": ke})
    assert env.unwrapped.core.ep["stiffness_estimate"][0] == ke == env.unwrapped.core.params["wall_stiffness"][0]


def test_the_headroom_closed_is_the_fraction_of_the_way_from_the_best_classical_baseline_to_the_ceiling():
    ref, top = np.array([2.0, 4.0]), np.array([1.0, 2.0])  # means 3 and 1.5: a gap of 1.5
    halfway = np.array([[1.5, 3.0]])  # mean 2.25: half the gap
    assert paired_gap_closed(halfway, ref, top)[0] == pytest.approx(0.5)
    assert paired_gap_closed(top[None], ref, top)[0] == pytest.approx(1.0)
    assert paired_gap_closed(ref[None] * 1.1, ref, top)[0] == pytest.approx(-0.2)
    assert paired_gap_closed(halfway, top, ref) == (None, None, None)  # no gap to close
    episodes = [
        {"scenario": "s", "policy": p, "seed": k, "rms_force_error_N": v}
        for p, values in (
            ("stable_poles", ref),
            ("hybrid", ref + 0.5),
            ("ceiling", top),
            ("adaptive_poles", halfway[0]),
        )
        for k, v in enumerate(values)
    ]
    [entry] = gap_closed(episodes, learned=[])
    # the reference is the best classical baseline on the ceiling's episodes: the anchor itself (2.25 N) here
    assert entry["reference"] == "adaptive_poles" and entry["fraction"] == pytest.approx(0.0)
    [entry] = gap_closed(episodes, learned=[], reference="stable_poles")
    assert entry["configuration"] == "adaptive_poles" and entry["fraction"] == pytest.approx(0.5)
    assert entry["reference_mean"] == 3.0 and entry["ceiling_mean"] == 1.5
    # no ceiling row, no headroom
    assert gap_closed([e for e in episodes if e["policy"] != "ceiling"], learned=[]) == []


def test_the_hardware_split_is_in_every_content_and_the_memory_preset_observes_its_history():
    for content in ("full", "headline", "quick"):
        assert any(s.group == "rated_hardware" for s in benchmark_scenarios(content))
    held_out = next(s for s in benchmark_scenarios("headline") if s.group == "rated_hardware")
    assert len(held_out.seeds) >= 50 and min(held_out.seeds) >= 1_000_000
    env = gym.make("ContactForceMemory-v0")
    assert PRESETS["ContactForceMemory-v0"].kwargs["observe_history"] == 10
    assert env.observation_space.shape == (25 + 3 + 10 * 6,)


def test_the_memory_recipe_trains_on_the_rated_conditions_and_the_hardware_by_default(tmp_path):
    from rcforce_gym.protocol.distributions import RATED_HARDWARE_RANDOMIZATION
    from rcforce_gym.training.config import TrainConfig, check_run

    conf = check_run(TrainConfig(env_id="ContactForceMemory-v0", out=str(tmp_path)))
    names = [c["name"] for c in conf["conditions"]]
    assert names[-1] == "rated_hardware" and {"rated_regulation", "rated_sensor_tracking"} <= set(names)
    assert sum(c["share"] for c in conf["conditions"]) == pytest.approx(1.0)
    hardware = conf["conditions"][-1]["env_kwargs"]["randomize"]
    assert hardware == RATED_HARDWARE_RANDOMIZATION  # the rated benchmark's hardware ranges, on training seeds
    assert all(c["env_kwargs"]["actuator"] == "franka_research_3" for c in conf["conditions"])
    # the command line still chooses: --conditions hardware is the ideal arm's set with its hardware split
    conf = check_run(TrainConfig(env_id="ContactForceMemory-v0", out=str(tmp_path), conditions="hardware"))
    assert [c["name"] for c in conf["conditions"]][-1] == "randomized_hardware"
    assert conf["conditions"][-1]["env_kwargs"]["randomize"] == IDEAL_ARM_HARDWARE_RANDOMIZATION


def test_an_agent_on_a_base_law_acts_as_the_law_plus_its_scaled_correction_and_saves_it(tmp_path):
    """A learned agent that corrects the adaptive anchor: with a zero actor it is the anchor exactly; its
    action is clip(law + scale · actor); agent.json names the law and the scale, and loading rebuilds both."""
    from rcforce_gym.agents.agent_data import Architecture, LearnedPolicy, MlpActor, save_agent
    from rcforce_gym.agents.learned import load_agent

    env_id = "ContactForceAnchored-v0"
    kwargs = PRESETS[env_id].interface()
    env = gym.make(env_id)
    n_obs = env.observation_space.shape[0]
    arch = Architecture(n_obs, 3, (8,), "tanh", "clip")
    zero = {"layer0.weight": np.zeros((8, n_obs)), "layer0.bias": np.zeros(8),
            "layer1.weight": np.zeros((3, 8)), "layer1.bias": np.full(3, 0.5)}  # fmt: skip
    agent = LearnedPolicy(MlpActor(arch, zero, "test"), None, kwargs, "anchored_test", 1, env_id, "ppo",
                          ("adaptive_poles", 0.15))  # fmt: skip
    law = AdaptivePoles(env)
    obs, _ = env.reset(seed=4)
    start = np.ones(1, dtype=bool)
    for _ in range(120):
        a, _ = agent.predict(obs[None], episode_start=start)
        b, _ = law.predict(obs[None], episode_start=start)
        np.testing.assert_allclose(a, np.clip(b + 0.15 * 0.5, -1, 1), atol=1e-6)  # the actor's constant 0.5
        start[:] = False
        obs, *_ = env.step(a[0])
    save_agent(tmp_path, agent, {"name": "anchored_test"})
    loaded = load_agent(tmp_path)
    assert loaded.base == ("adaptive_poles", 0.15)
    import json

    assert json.loads((tmp_path / "agent.json").read_text())["base"] == {"policy": "adaptive_poles", "scale": 0.15}
    with pytest.raises(ValueError, match="base must name"):
        LearnedPolicy(MlpActor(arch, zero, "test"), None, kwargs, "x", 1, env_id, "ppo", ("os.system", 0.1))


def test_a_gap_of_next_to_nothing_reports_no_fraction():
    ref = np.array([1.0, 1.0])
    assert paired_gap_closed(np.array([[0.9, 0.9]]), ref, ref * 0.995) == (None, None, None)  # a 0.5 % gap
    assert paired_gap_closed(np.array([[0.99, 0.99]]), ref, ref * 0.98)[0] == pytest.approx(0.5)


@pytest.mark.integration
def test_the_memory_agents_never_terminate_on_the_hardware_they_trained_for():
    from rcforce_gym.policies.specs import learned_spec, shipped_agent_dirs

    agents = [learned_spec(p) for p in shipped_agent_dirs() if p.name.startswith("ppo_memory_s")]
    assert len(agents) == 3
    # the held-out episodes where the agents trained before the split (and stable_poles) terminate
    seeds = (1_100_009, 1_100_011, 1_100_014, 1_100_023)
    hardware = Scenario("randomized_hardware", "randomized_hardware",
                        {"task": "regulation", "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION}, seeds)  # fmt: skip
    rows = run_benchmark(agents, [hardware], progress=False)
    assert len(rows) == 3 * len(seeds)
    assert not [r["seed"] for r in rows if r["terminated"]]
    assert all(r["contact_time_s"] is not None for r in rows)  # the tare: every episode reaches the wall
