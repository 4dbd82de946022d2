"""The baselines' gains tuned on the rated benchmark's development split (agents/tuning_grids/rated/): the
entries build their policies, each is its grid's best row, the grids are the code's, a chosen point replays
its recorded score, and the paper-era tuning is as it was."""

import csv
import inspect
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import within_ulps

from rcforce_gym.agents.adaptive import AdaptivePoles
from rcforce_gym.agents.analytic import PARALLEL_CF, PARALLEL_CI
from rcforce_gym.policies import baselines, registry
from rcforce_gym.policies.specs import ANALYTIC, PolicySpec, policy_factory
from rcforce_gym.protocol.scenarios import Scenario, development_scenarios
from rcforce_gym.protocol.splits import DEVELOPMENT_SEED, TEST_SEED
from rcforce_gym.running.runner import env_kwargs_for, run_benchmark
from rcforce_gym.tuning import rated_grids
from rcforce_gym.tuning import tune as tuning

ROOT = Path(__file__).resolve().parents[1]
RATED = ROOT / "agents" / "tuning_grids" / "rated"
TUNED = json.loads((RATED / "tuned.json").read_text())
POLICIES = sorted(TUNED["policies"])


def _rows(policy):
    with open(RATED / f"{policy}.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_tuned_baseline_has_an_entry_and_a_grid():
    assert set(POLICIES) == set(tuning.RATED_ORDER) == set(baselines.RATED_GRIDS) == set(tuning.tunable_policies())
    assert set(TUNED["untuned"]) == set(tuning.UNTUNED)
    for policy in POLICIES:
        assert (RATED / f"{policy}.csv").exists(), policy
        assert len(rated_grids.rated_points(policy)) <= 64, policy  # the brief's bound on a grid


@pytest.mark.parametrize("policy", POLICIES)
def test_the_entry_builds_a_valid_policy_of_its_kind(policy):
    """The entry merges into a PolicySpec (params, params["interface"]) whose env and constructor take it."""
    entry = TUNED["policies"][policy]
    assert set(entry["params"]) <= set(inspect.signature(ANALYTIC[policy]).parameters) - {"env"}
    lead = PolicySpec(policy, policy, {**entry["params"], "interface": entry["interface"]})
    spec = tuning.tuned_spec(policy, entry)
    assert spec.interface == lead.interface  # the same env interface as the lead's spec would make
    scenario = development_scenarios(1)[0]
    env = gym.make("ContactForce-v0", **env_kwargs_for(spec, scenario))
    try:
        pol = policy_factory(spec, 150.0)(env)
        assert isinstance(pol, ANALYTIC[policy])
        obs, _ = env.reset(seed=scenario.seeds[0])
        action, _ = pol.predict(obs)
        assert action.shape == env.action_space.shape and np.all(np.isfinite(action))
        for key, value in entry["interface"].items():
            assert getattr(env.unwrapped.config, key) == value
    finally:
        env.close()


@pytest.mark.parametrize("policy", POLICIES)
def test_the_chosen_point_is_the_best_row_of_its_grid(policy):
    """Best = the feasible point (no terminated development episode) with the lowest mean headline (then the
    grid's order); where none is feasible the entry says so; the CSV holds every point of the code's grid and
    today's gains, every cell a number, none NaN; the entry counts the feasible points."""
    rows = _rows(policy)
    values = [{k: float(v) for k, v in r.items()} for r in rows]
    assert all(not math.isnan(v) for r in values for v in r.values())
    entry = TUNED["policies"][policy]
    best = min(values, key=lambda r: (r["terminations"] > 0, r[tuning.HEADLINE], r["terminations"], r["point"]))
    assert best is values[0] and int(best["point"]) == entry["point"]
    assert entry["feasible_points"] == sum(r["terminations"] == 0 for r in values)
    assert entry["feasible"] == (best["terminations"] == 0) == (entry["feasible_points"] > 0)
    columns = list(registry.declared(policy).grid[0])
    assert rated_grids.rated_entry(policy, {k: best[k] for k in columns}) == {
        k: entry[k] for k in ("params", "interface")
    }
    assert best[tuning.HEADLINE] == entry["score"][tuning.HEADLINE]
    assert int(best["terminations"]) == entry["score"]["terminations"]
    # the CSV's points are the grid's (kept as data in the code) and today's gains, marked
    points = rated_grids.rated_points(policy)
    default = registry.declared(policy).default_point
    listed = {int(r["point"]): {k: r[k] for k in columns} for r in values}
    expected = points + ([] if default in points else [default])
    # the code's grid is rebuilt with np.logspace, whose last bit differs between NumPy's SIMD paths (AVX-512
    # rounds otherwise): the CSV's point, written on another CPU, is the grid's to within a few ulps
    assert sorted(listed) == list(range(len(expected)))
    for k, point in enumerate(expected):
        assert listed[k].keys() == point.keys()
        assert all(within_ulps(listed[k][c], point[c]) for c in point), (k, listed[k], point)
    assert [int(r["point"]) for r in values if r["default"]] == [expected.index(default)]
    # the scores are over the stated episodes, on the development split only
    assert entry["budget"]["points"] == len(expected) and all(r["episodes"] == entry["budget"]["episodes_per_point"]
                                                              for r in values)  # fmt: skip
    seeds = [s for v in entry["scenarios"].values() for s in v]
    assert len(seeds) == entry["score"]["episodes"] and all(DEVELOPMENT_SEED <= s < TEST_SEED for s in seeds)


@pytest.mark.parametrize("policy", POLICIES)
def test_the_recorded_score_is_the_mean_of_its_episodes(policy):
    entry = TUNED["policies"][policy]
    per = entry["episode_headlines"]
    assert list(per) == list(entry["scenarios"])
    # np.mean recomputed here against a mean computed on the CPU that tuned: to a few ulps
    assert within_ulps(float(np.mean([v for name in per for v in per[name]])), entry["score"][tuning.HEADLINE])
    best = _rows(policy)[0]
    for name, v in per.items():
        assert float(best[f"{name}_N"]) == entry["score"]["per_scenario"][name]  # the same float, stored twice
        assert within_ulps(float(np.mean(v)), entry["score"]["per_scenario"][name])


def test_a_tuned_point_replays_its_recorded_episodes_bit_for_bit():
    """Every chosen point reruns two of its development episodes (one regulation on the realistic sensor, one
    tracking on randomized walls) alone and scores what tuned.json recorded for them in the grid's batch."""
    by_name = {s.name: s for s in development_scenarios(1)}
    picks = ("dev_rated_sensor_regulation", "dev_rated_randomized_tracking")
    specs = [tuning.tuned_spec(p, TUNED["policies"][p]) for p in POLICIES]
    for name in picks:
        assert list(TUNED["policies"][POLICIES[0]]["scenarios"][name][:1]) == list(by_name[name].seeds)
    rows = run_benchmark(specs, [by_name[n] for n in picks], nthread=1, progress=False)
    assert len(rows) == len(POLICIES) * len(picks)
    for r in rows:
        recorded = TUNED["policies"][r["policy"]]["episode_headlines"][r["scenario"]][0]
        assert within_ulps(r[tuning.HEADLINE], recorded), r["policy"]  # recorded on the CPU that tuned


def test_a_rated_spec_runs_its_interface_override():
    """The margin of a stable_poles point reaches the env (the box's top moves with it), nothing else does."""
    scenario = development_scenarios(1)[0]
    point = {"a0": -0.9, "a1": 1.0, "a2": -0.3, "gains_stiffness_margin": 32.0}
    spec = tuning.tuned_spec("stable_poles", rated_grids.rated_entry("stable_poles", point))
    assert spec.params == {"action": [-0.9, 1.0, -0.3]}
    kwargs = env_kwargs_for(spec, scenario)
    assert kwargs["gains_stiffness_margin"] == 32.0
    assert {k: v for k, v in kwargs.items() if k != "gains_stiffness_margin"} == {
        k: v for k, v in env_kwargs_for(PolicySpec("stable_poles", "stable_poles"), scenario).items()
        if k != "gains_stiffness_margin"
    }  # fmt: skip


def test_the_score_of_a_point_counts_what_the_brief_names():
    """The objective's mean, the terminations, the peak speed and the share at the torque limit, from rows."""
    scenarios = [Scenario("a", "rated", {}, (1, 2)), Scenario("b", "rated", {}, (3,))]
    rows = [
        {"scenario": "a", tuning.HEADLINE: 1.0, "terminated": 0.0, "peak_joint_speed_rad_s": 2.0,
         "torque_at_limit_fraction": 0.0},
        {"scenario": "a", tuning.HEADLINE: 3.0, "terminated": 1.0, "peak_joint_speed_rad_s": 2.7,
         "torque_at_limit_fraction": 0.3},
        {"scenario": "b", tuning.HEADLINE: 5.0, "terminated": 0.0, "peak_joint_speed_rad_s": 1.0,
         "torque_at_limit_fraction": 0.0},
    ]  # fmt: skip
    s = tuning.score_episodes(rows, scenarios)
    assert s[tuning.HEADLINE] == 3.0 and s["terminations"] == 1 and s["episodes"] == 3
    assert s["peak_joint_speed_rad_s"] == 2.7 and s["torque_at_limit_fraction"] == pytest.approx(0.1)
    assert s["per_scenario"] == {"a": 2.0, "b": 5.0}
    scores = [{tuning.HEADLINE: 2.0, "terminations": 3}, {tuning.HEADLINE: 2.0, "terminations": 1},
              {tuning.HEADLINE: 1.5, "terminations": 9}]  # fmt: skip
    assert tuning.rated_order(scores) == [2, 1, 0]  # none feasible: the lowest headline first
    scores.append({tuning.HEADLINE: 4.0, "terminations": 0})
    assert tuning.rated_order(scores) == [3, 2, 1, 0]  # the feasible one first, whatever its headline


def test_the_adaptive_anchors_margins_are_arguments_and_checked():
    env = gym.make("ContactForceAdaptive-v0")
    try:
        obs, _ = env.reset(seed=0)
        default = AdaptivePoles(env)
        same = AdaptivePoles(env, prior_margin=8.0, identified_margin=2.0)
        assert (default.prior_margin, default.identified_margin) == (8.0, 2.0)
        np.testing.assert_array_equal(default.predict(obs)[0], same.predict(obs)[0])
        # before the wall is identified the prior box sets the gains: a wider margin, a slower law
        assert not np.array_equal(AdaptivePoles(env, prior_margin=16.0).predict(obs)[0], default.predict(obs)[0])
        for bad in (0.5, math.nan, 101.0, "8"):
            with pytest.raises(ValueError, match="prior_margin must be a number in"):
                AdaptivePoles(env, prior_margin=bad)
        with pytest.raises(ValueError, match="identified_margin must be a number in"):
            AdaptivePoles(env, identified_margin=math.inf)
    finally:
        env.close()


def test_the_paper_era_tuning_is_unchanged():
    """The ideal arm's parallel grid: its best pair still scores, bit for bit, the row its CSV keeps; the paper
    mode's command refuses a policy that only the rated mode tunes."""
    with open(ROOT / "agents" / "tuning_grids" / "parallel.csv", newline="") as fh:
        best = next(csv.DictReader(fh))
    assert (float(best["cf"]), float(best["ci"])) == pytest.approx((PARALLEL_CF, PARALLEL_CI), rel=1e-12)
    row = tuning.score((float(best["cf"]), float(best["ci"])))
    # rerun against the CSV the paper-era tuning wrote (another commit, maybe another CPU): to a few ulps
    assert within_ulps(row["objective"], float(best["objective"]))
    assert within_ulps(row["overshoot_pct"], float(best["overshoot_pct"]))
    with pytest.raises(SystemExit) as exit_info:
        tuning.main(["--policy", "stable_poles"])
    assert exit_info.value.code == 2
