"""The benchmark's ceiling (rcforce_gym.ceiling): the cached bound holds on every covered episode and replays to its
headline with torques the drives can give, the open-loop replay reproduces a policy's episode exactly, the told law
finishes the nominal regulation and its search is deterministic, the refinements improve a poor start, and the rows
the evaluation reads have its keys and no NaN."""

import json
import math

import numpy as np
import pytest
from conftest import shipped_agents, within_ulps

from rcforce_gym.actuator import FRANKA_RESEARCH_3
from rcforce_gym.ceiling.bound import Budgets, evaluated_specs, policy_runs
from rcforce_gym.ceiling.cache import (
    CACHE,
    CEILING,
    CEILING_KEYS,
    TOLD,
    TOLD_PREFIX,
    TORQUES_FILE,
    ceiling_rows,
    headroom,
    kwargs_text,
    read_csv,
    told_rows,
)
from rcforce_gym.ceiling.command import main
from rcforce_gym.ceiling.episodes import RANDOMIZED_EPISODES, REPLAY_INTERFACE, Episode, covered_scenarios
from rcforce_gym.ceiling.replay import EpisodeReplay, contact_step_of, full_length
from rcforce_gym.ceiling.search import IMPACT_OFFSETS, knot_basis, knot_steps, optimize
from rcforce_gym.ceiling.told import NAMES, START, refine_told, run_told, search_told
from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES, ROW_KEYS
from rcforce_gym.policies.specs import PolicySpec, learned_spec
from rcforce_gym.protocol.scenarios import benchmark_scenarios

#: the bound's tolerance (N): a warm start's replay reproduces its policy's headline bit for bit (the cache's
#: provenance records the measured deviation, 0 N), so the ceiling, the lowest of those replays and of the
#: optimizer's candidates, is at most every policy's; 1e-9 N leaves room for nothing but a reordered float sum
BOUND_TOLERANCE = 1e-9
#: the short episode of the exactness checks: the realistic sensor loop (noise, delay, filter, drift) at 500 Hz,
#: one second of regulation (1000 control steps)
SHORT = "rated_sensor_regulation"
#: the drives' limits every stored torque keeps (N m, and N m per control step at the scenario's rate), to
#: rounding: a realized motor torque is a clamp's output
LIMIT, RATE = FRANKA_RESEARCH_3.torque_limit[0], FRANKA_RESEARCH_3.torque_rate_limit


def _scenario(name):
    return next(s for s in covered_scenarios(1) if s.name == name)


@pytest.fixture(scope="module")
def cache():
    rows = read_csv(CACHE / "ceiling.csv")
    policies = read_csv(CACHE / "policies.csv")
    provenance = json.loads((CACHE / "ceiling.json").read_text())
    return rows, policies, provenance


@pytest.fixture(scope="module")
def short_runs():
    """hybrid (the paper's interface, every control step) and one shipped agent (its own interface and frame skip)
    on the short episode, with their realized torques."""
    specs = [PolicySpec("hybrid", "hybrid", tuned=True)]
    specs.append(learned_spec(shipped_agents()["ppo_gains_s0"]))  # checked: every shipped agent is there
    return policy_runs(specs, [_scenario(SHORT)], workers=1, progress=False)


def test_the_ceiling_covers_every_fixed_test_scenario_and_ten_episodes_of_each_randomized_split():
    names = {s.name: s for s in covered_scenarios()}
    full = [s for s in benchmark_scenarios("full", RANDOMIZED_EPISODES) if s.split == "test"]
    assert set(names) == {s.name for s in full}
    assert {"rated_tilted_regulation_+0.2", "rated_tilted_tracking_-0.2", "rated_sensor_tracking"} <= set(names)
    for split in ("rated_randomized", "rated_randomized_ood", "rated_hardware"):
        assert len(names[split].seeds) >= 10
    assert not any(s.split == "paper" for s in names.values())


def test_the_cached_ceiling_bounds_every_policy_on_every_covered_episode(cache):
    rows, policies, provenance = cache
    ceiling = {(r["scenario"], r["seed"]): r[HEADLINE] for r in rows}
    assert len(ceiling) == len(rows) == sum(len(v) for v in provenance["episodes"].values())
    assert provenance["replay_max_deviation_N"] <= BOUND_TOLERANCE
    checked = 0
    for p in [*policies, *read_csv(CACHE / "told.csv")]:
        key = (p["scenario"], p["seed"])
        assert key in ceiling, f"{key}: a policy's episode the ceiling does not cover"
        headline = math.inf if p[HEADLINE] is None else p[HEADLINE]
        assert ceiling[key] <= headline + BOUND_TOLERANCE, (p["policy"], key, ceiling[key], headline)
        checked += 1
    # every evaluated policy and the told law ran every covered episode
    assert checked == len(rows) * (len(provenance["policies"]) + 1)


def test_the_cached_stages_are_in_order_and_the_ceiling_is_their_lowest(cache):
    rows, _, _ = cache
    for r in rows:
        assert r[HEADLINE] <= r["told_headline_N"] + BOUND_TOLERANCE
        assert r["told_refined_headline_N"] <= r["told_headline_N"]  # the refinement keeps its start if no better
        for stage in ("impact_headline_N", "hold_headline_N"):
            if r[stage] is not None:
                assert r[HEADLINE] <= r[stage] <= r["warm_start_headline_N"]
        assert r["warm_start_headline_N"] == min(r["best_policy_headline_N"], r["told_refined_headline_N"])


def test_the_ceiling_beats_the_per_episode_best_policy_on_most_hardware_episodes(cache):
    rows, policies, _ = cache
    hardware = [r for r in rows if r["group"] == "rated_hardware"]
    assert hardware
    best = {}
    for p in policies:
        if p["group"] == "rated_hardware" and p[HEADLINE] is not None:
            key = (p["scenario"], p["seed"])
            best[key] = min(best.get(key, math.inf), p[HEADLINE])
    better = [r[HEADLINE] < best[(r["scenario"], r["seed"])] for r in hardware]
    assert sum(better) > 0.5 * len(hardware)
    assert [bool(r["improved"]) for r in hardware] == better


def test_ceiling_and_told_rows_have_the_evaluation_keys_and_no_nan(cache, short_runs):
    rows = ceiling_rows(covered_scenarios(RANDOMIZED_EPISODES))
    assert len(rows) == len(cache[0])
    evaluation_keys = set(short_runs[0]) - {"torques"}  # a run_benchmark row's keys
    assert [k for k in short_runs[0] if k != "torques"] == list(ROW_KEYS)  # the one row schema, in its order
    with open(CACHE / "ceiling.csv") as fh:
        assert fh.readline().rstrip("\n").split(",") == [*ROW_KEYS, *CEILING_KEYS]
    told = told_rows(covered_scenarios(RANDOMIZED_EPISODES))
    assert [(r["scenario"], r["seed"]) for r in told] == [(r["scenario"], r["seed"]) for r in rows]
    with open(CACHE / "told.csv") as fh:
        assert fh.readline().rstrip("\n").split(",") == [*ROW_KEYS, *(TOLD_PREFIX + n for n in NAMES)]
    for r in [*rows, *told]:
        assert evaluation_keys <= set(r)
        for k, v in r.items():
            assert v is None or isinstance(v, str) or math.isfinite(v), (k, v)
        assert r[HEADLINE] is not None
    assert all(r["policy"] == CEILING and r["warm_start"] in [*cache[2]["policies"], TOLD, TOLD + "_refined"]
               for r in rows)  # fmt: skip
    assert all(r["policy"] == TOLD and not r["terminated"] for r in told)
    # matched by name and seed: a scenario with other seeds than the cache's gets only the covered ones
    wider = [s for s in benchmark_scenarios("full", 12) if s.name == "rated_hardware"]
    assert {r["seed"] for r in ceiling_rows(wider)} == {r["seed"] for r in rows if r["scenario"] == "rated_hardware"}
    assert ceiling_rows(wider, path=CACHE / "no_such_file.csv") == []


def test_the_headroom_per_group_from_evaluation_rows(cache):
    rows, policies, _ = cache
    table = headroom([*policies, *rows])
    groups = {r["group"] for r in rows}
    assert {e["group"] for e in table} == groups
    for e in table:
        assert e["episodes"] == sum(r["group"] == e["group"] for r in rows)
        assert e["ceiling_mean_N"] <= e["per_episode_best_mean_N"] + BOUND_TOLERANCE
        assert e["per_episode_best_mean_N"] <= e["best_policy_mean_N"]
        assert e["headroom_N"] == pytest.approx(e["best_policy_mean_N"] - e["ceiling_mean_N"])
        assert e["headroom_pct"] == pytest.approx(100 * e["headroom_N"] / e["best_policy_mean_N"])
    # only the covered episodes count: a policy row of an uncovered episode changes nothing
    extra = dict(policies[0], seed=-1, **{HEADLINE: 1e6})
    assert headroom([*policies, extra, *rows]) == table


def test_the_replay_of_a_policys_torques_reproduces_its_episode(short_runs):
    episode = Episode(_scenario(SHORT), _scenario(SHORT).seeds[0])
    replay = EpisodeReplay(episode)
    assert replay.steps == 1000  # one control step per step at the scenario's 500 Hz
    rollouts = replay.run(np.array([full_length(r["torques"], replay.steps) for r in short_runs]))
    for k, r in enumerate(short_runs):
        metrics = replay.metrics(rollouts, k)
        assert metrics[HEADLINE] == r[HEADLINE] == replay.headlines(rollouts)[k], r["policy"]  # bit for bit
        # the other metrics too, but for the flag of a clipped command (the policy's own command)
        for name in METRIC_NAMES:
            if name != "clipped_fraction":
                assert metrics[name] == r[name], (r["policy"], name)
        np.testing.assert_array_equal(replay.realized(rollouts, k), r["torques"][: replay.steps])


def test_the_residuals_count_a_terminated_replays_lost_steps_at_the_target():
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    # full torque on the elbow: past the rated speed, the episode ends terminated
    push = np.tile(replay.rest_torque, (1, replay.steps, 1))
    push[0, :, 1] -= 40.0
    rollouts = replay.run(push)
    assert rollouts.terminated[0]
    ran = int(rollouts.length[0]) - 1
    residual = replay.residuals(rollouts)[0]
    assert ran < replay.steps and np.all(residual[ran:] == replay.force_target)
    # a terminated run's padded score is the benchmark's own (the metric counts the lost steps)
    assert replay.prefix_headlines(rollouts)[0] == replay.headlines(rollouts)[0]


def test_the_scores_of_replays_that_never_sense_contact_are_their_target_as_the_benchmark_scores_them():
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    hold = np.tile(replay.rest_torque, (2, replay.steps, 1))  # the drives hold the arm off the wall
    hold[1, :, 0] += 0.5  # the shoulder pushes it away, past the rated speed: terminated, never touching
    rollouts = replay.run(hold)
    for k in range(2):
        assert replay.metrics(rollouts, k)["contact_time_s"] is None
        assert replay.headlines(rollouts)[k] == replay.force_target
    assert contact_step_of(replay, hold[0]) is None


def test_the_told_law_finishes_the_nominal_regulation_and_its_torques_replay_its_episode():
    replay = EpisodeReplay(Episode(_scenario("rated_regulation"), _scenario("rated_regulation").seeds[0]))
    start = np.array([[START[n] for n in NAMES]])
    run = run_told(replay, start)
    metrics = replay.metrics(run, 0)
    assert not run.terminated[0] and metrics["contact_time_s"] is not None
    # it presses to the target and holds it: the last 0.2 s within 1 % of 20 N
    assert abs(metrics["steady_state_error_N"]) < 0.01 * replay.force_target
    assert metrics["peak_joint_speed_rad_s"] < FRANKA_RESEARCH_3.rated_speed[0]
    torques = replay.realized(run, 0)
    assert np.abs(torques).max() <= LIMIT
    again = replay.run(torques[None])
    assert replay.headlines(again)[0] == replay.headlines(run)[0]  # open loop, the same episode bit for bit


def test_the_told_search_is_deterministic_and_no_worse_than_its_start_on_a_tiny_budget():
    replay = EpisodeReplay(Episode(_scenario(SHORT), _scenario(SHORT).seeds[0]))
    start = replay.headlines(run_told(replay, np.array([[START[n] for n in NAMES]])))[0]
    first = search_told(replay, budget=50)
    assert first.headline <= start and first.runs <= 50
    assert first.headline == replay.headlines(replay.run(first.torques[None]))[0]
    again = search_told(replay, budget=50)
    np.testing.assert_array_equal(again.params, first.params)
    np.testing.assert_array_equal(again.torques, first.torques)
    refined = refine_told(replay, first, budget=30)
    assert refined.headline <= first.headline
    assert refined.headline == replay.headlines(replay.run(refined.torques[None]))[0]


def test_the_optimizer_improves_a_poor_warm_start(short_runs):
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    warm = full_length(short_runs[0]["torques"], replay.steps)
    poor = warm.copy()
    poor[400:] += (0.0, 1.0)  # from 0.8 s the elbow pushes 1 N m more: the hold's force drifts off
    before = replay.headlines(replay.run(poor[None]))[0]
    c = contact_step_of(replay, poor)
    knots = knot_steps(replay.steps, [(c + o) * replay.period for o in (-25, 0, 25, 75, 150, 250, 350)], replay.period)
    result = optimize(replay, poor, budget=60, knots=knots)
    assert result.start_headline == before
    # it undoes the bump's damage and more: below the policy's own episode
    assert before > short_runs[0][HEADLINE]
    assert result.headline < short_runs[0][HEADLINE] < before
    assert replay.headlines(replay.run(result.torques[None]))[0] == result.headline  # its realized torques
    # deterministic: one run, one result
    again = optimize(replay, poor, budget=60, knots=knots)
    np.testing.assert_array_equal(again.torques, result.torques)


def test_the_knot_basis_is_a_partition_of_unity_after_its_first_knot():
    knots = knot_steps(2000, [0.15 + o for o in IMPACT_OFFSETS], 0.001)
    basis = knot_basis(2000, knots)
    first = int(np.argmax(basis[:, 0] == 1.0))
    np.testing.assert_allclose(basis[first:].sum(axis=1), 1.0, atol=1e-12)
    assert np.all(basis >= 0.0) and np.all(basis <= 1.0)
    assert np.all(basis[0] == 0.0)  # the first control step keeps the warm start's torque
    # from a start on: nothing moves up to it (the hold's stage leaves the impact as it is)
    hold = knot_basis(2000, np.unique(np.round(np.linspace(300, 1999, 20)).astype(int)), start=270)
    assert np.all(hold[:271] == 0.0) and np.all(hold[271:].sum(axis=1) > 0.0)
    with pytest.raises(ValueError, match="knots"):
        knot_basis(2000, [500, 400])


def test_an_early_contact_keeps_every_impact_knot_each_on_its_own_step():
    # contact at 0.07 s: 10 of the 24 offsets fall before the episode's first step
    times = [0.07 + o for o in IMPACT_OFFSETS]
    knots = knot_steps(2000, times, 0.001)
    assert len(knots) == len(IMPACT_OFFSETS) and len(set(knots)) == len(knots)
    assert knots == sorted(knots) and knots[0] >= 1 and knots[-1] <= 1999
    # the knots inside the episode stay where they were
    assert {round(t / 0.001) for t in times if t >= 0.001} <= set(knots)
    assert knot_steps(2000, [-1.0, -0.5, 0.5], 0.001) == [1, 250, 500]
    with pytest.raises(ValueError, match="steps"):
        knot_steps(1, [0.1], 0.001)


def test_budgets_name_the_bad_one():
    with pytest.raises(ValueError, match=r"budgets\.told must be in"):
        Budgets(told=3).check()
    with pytest.raises(ValueError, match=r"budgets\.replays must be in"):
        Budgets(replays=-1).check()


@pytest.mark.slow
def test_the_command_writes_a_cache_that_bounds_its_policies(tmp_path):
    assert main(["--episodes", "1", "--told-budget", "40", "--closed-budget", "30", "--budget", "60", "--scenarios",
                 SHORT, "--out", str(tmp_path), "--no-progress", "--workers", "1"]) == 0  # fmt: skip
    rows, policies = read_csv(tmp_path / "ceiling.csv"), read_csv(tmp_path / "policies.csv")
    assert len(rows) == 1
    assert all(rows[0][HEADLINE] <= p[HEADLINE] + BOUND_TOLERANCE for p in policies if p[HEADLINE] is not None)
    provenance = json.loads((tmp_path / "ceiling.json").read_text())
    assert provenance["episodes"] == {SHORT: list(_scenario(SHORT).seeds)}
    assert provenance["budgets"]["replays_per_episode"] == 60


def test_the_cores_raw_torques_need_the_raw_torque_interface():
    from rcforce_gym.config import make_config
    from rcforce_gym.core import ContactForceCore
    from rcforce_gym.protocol.scenarios import RATED_ARM

    core = ContactForceCore(make_config(**RATED_ARM), 2)
    core.reset(seeds=[0, 1])
    with pytest.raises(ValueError, match="torque_base='none'"):
        core.step(np.zeros((2, 2)), torques=np.zeros((2, 2)))
    raw = ContactForceCore(make_config(**RATED_ARM, **REPLAY_INTERFACE), 2)
    raw.reset(seeds=[0, 1])
    with pytest.raises(ValueError, match="shape"):
        raw.step(np.zeros((2, 2)), torques=np.zeros((3, 2)))
    raw.step(np.zeros((2, 2)), torques=np.tile(raw.ep["motor"][0], (2, 1)))
    assert raw.ep["step_count"].tolist() == [1, 1]


def test_the_cache_is_of_todays_policies_and_scenarios(cache):
    """A cache written for other policies or other scenario arguments bounds nothing here: the evaluated set is the
    default evaluation's, each covered scenario's arguments are today's (ceiling_rows drops any that are not)."""
    from rcforce_gym.policies.specs import default_policy_specs

    _, _, provenance = cache
    assert provenance["policies"] == [s.name for s in evaluated_specs()]
    assert [s.name for s in evaluated_specs()] == [s.name for s in default_policy_specs()]
    today = {s.name: kwargs_text(s.env_kwargs) for s in covered_scenarios(1)}
    assert provenance["scenario_kwargs"] == {name: today[name] for name in provenance["scenario_kwargs"]}
    assert set(provenance["scenario_kwargs"]) == set(today)


def test_the_cached_torques_are_realized_motor_torques_within_the_drives_limits(cache):
    """Every stored sequence is what the actuator stage gives (after its clamps): within the torque limit, and
    each step within the rate limit of the step before (the first of the drives' holding torque at the reset)."""
    rows, _, _ = cache
    stored = np.load(CACHE / TORQUES_FILE)
    assert set(stored.files) == {f"{r['scenario']}/{r['seed']}" for r in rows}
    for r in rows:
        torques = stored[f"{r['scenario']}/{r['seed']}"]
        scenario = _scenario(r["scenario"])
        period = 1.0 / scenario.env_kwargs.get("control_frequency", 1000.0)
        assert np.isfinite(torques).all() and np.abs(torques).max() <= LIMIT, r["scenario"]
        assert np.abs(np.diff(torques, axis=0)).max() <= RATE * period * (1 + 1e-9), r["scenario"]


def test_the_cached_best_sequence_replays_to_its_headline(cache):
    """The ceiling is reached by a real sequence: the cached torques of the short episode, replayed in it, give
    the cached headline, and its told row's headline is its told law's closed-loop run's."""
    rows, _, provenance = cache
    row = next(r for r in rows if r["scenario"] == SHORT)
    torques = np.load(CACHE / TORQUES_FILE)[f"{SHORT}/{row['seed']}"]
    replay = EpisodeReplay(Episode(_scenario(SHORT), row["seed"]))
    metrics = replay.metrics(replay.run(torques[None]), 0)
    # the cache's headline was written by the ceiling's run, maybe on another CPU: to a few ulps
    assert within_ulps(metrics[HEADLINE], row[HEADLINE]) and not metrics["terminated"]
    told = next(r for r in read_csv(CACHE / "told.csv") if r["scenario"] == SHORT)
    params = np.array([[provenance["told_parameters"][f"{SHORT}/{row['seed']}"][n] for n in NAMES]])
    np.testing.assert_array_equal(params[0], [told[TOLD_PREFIX + n] for n in NAMES])
    assert within_ulps(replay.headlines(run_told(replay, params))[0], told[HEADLINE])
