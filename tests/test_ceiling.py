"""The benchmark's ceiling (rcforce_gym.ceiling): the cached bound holds on every covered episode, the
open-loop replay reproduces a policy's episode exactly, the optimizer improves a poor warm start, and the rows
the evaluation reads have its keys and no NaN."""

import json
import math

import numpy as np
import pytest
from conftest import shipped_agents, within_ulps

from rcforce_gym.ceiling.bound import evaluated_specs, policy_runs
from rcforce_gym.ceiling.cache import (
    CACHE,
    CEILING,
    CEILING_KEYS,
    TORQUES_FILE,
    ceiling_rows,
    headroom,
    kwargs_text,
    read_csv,
)
from rcforce_gym.ceiling.command import main
from rcforce_gym.ceiling.episodes import RANDOMIZED_EPISODES, REPLAY_INTERFACE, Episode, covered_scenarios
from rcforce_gym.ceiling.replay import EpisodeReplay, contact_time_of, full_length
from rcforce_gym.ceiling.search import IMPACT_OFFSETS, knot_basis, optimize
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


def test_the_cached_ceiling_bounds_every_policy_on_every_covered_episode(cache):
    rows, policies, provenance = cache
    ceiling = {(r["scenario"], r["seed"]): r[HEADLINE] for r in rows}
    assert len(ceiling) == len(rows) == sum(len(v) for v in provenance["episodes"].values())
    assert provenance["replay_max_deviation_N"] <= BOUND_TOLERANCE
    checked = 0
    for p in policies:
        key = (p["scenario"], p["seed"])
        assert key in ceiling, f"{key}: a policy's episode the ceiling does not cover"
        headline = math.inf if p[HEADLINE] is None else p[HEADLINE]
        assert ceiling[key] <= headline + BOUND_TOLERANCE, (p["policy"], key, ceiling[key], headline)
        checked += 1
    # every evaluated policy ran every covered episode
    assert checked == len(rows) * len(provenance["policies"])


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


def test_ceiling_rows_have_the_evaluation_keys_and_no_nan(cache, short_runs):
    rows = ceiling_rows(covered_scenarios(RANDOMIZED_EPISODES))
    assert len(rows) == len(cache[0])
    evaluation_keys = set(short_runs[0]) - {"torques"}  # a run_benchmark row's keys
    assert [k for k in short_runs[0] if k != "torques"] == list(ROW_KEYS)  # the one row schema, in its order
    with open(CACHE / "ceiling.csv") as fh:
        assert fh.readline().rstrip("\n").split(",") == [*ROW_KEYS, *CEILING_KEYS]
    for r in rows:
        assert evaluation_keys <= set(r)
        assert r["policy"] == CEILING and r["warm_start"] in cache[2]["policies"]
        for k, v in r.items():
            assert v is None or isinstance(v, str) or math.isfinite(v), (k, v)
        assert r[HEADLINE] is not None
    # matched by name and seed: a scenario with other seeds than the cache's gets only the covered ones
    wider = [s for s in benchmark_scenarios("headline", 12) if s.name == "rated_hardware"]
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
    headlines, _ = replay.scores(rollouts)
    for k, r in enumerate(short_runs):
        metrics = replay.metrics(rollouts, k)
        assert metrics[HEADLINE] == r[HEADLINE], r["policy"]  # bit for bit
        # the other metrics too, but for the flag of a clipped command (the policy's own command)
        for name in METRIC_NAMES:
            if name != "clipped_fraction":
                assert metrics[name] == r[name], (r["policy"], name)
        assert headlines[k] == pytest.approx(r[HEADLINE], rel=1e-12)  # the optimizer's vectorized score
        np.testing.assert_array_equal(rollouts.data[k, 1 : replay.steps + 1, 11:13], r["torques"][: replay.steps])


def test_the_scores_count_a_terminated_replays_lost_steps_as_the_benchmark_does():
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    # full torque on the elbow: past the rated speed, the episode ends terminated
    push = np.tile(replay.rest_torque, (1, replay.steps, 1))
    push[0, :, 1] -= 40.0
    rollouts = replay.run(push)
    assert rollouts.terminated[0]
    assert replay.scores(rollouts)[0][0] == pytest.approx(replay.metrics(rollouts, 0)[HEADLINE], rel=1e-12)


def test_the_scores_of_replays_that_never_sense_contact_are_their_target_as_the_benchmark_scores_them():
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    hold = np.tile(replay.rest_torque, (2, replay.steps, 1))  # the drives hold the arm off the wall
    hold[1, :, 0] += 0.5  # the shoulder pushes it away, past the rated speed: terminated, never touching
    rollouts = replay.run(hold)
    headlines, residuals = replay.scores(rollouts)
    for k in range(2):
        metrics = replay.metrics(rollouts, k)
        assert metrics["contact_time_s"] is None
        assert headlines[k] == metrics[HEADLINE] == replay.force_target
    assert np.all(residuals == replay.force_target)


def test_the_optimizer_improves_a_poor_warm_start(short_runs):
    replay = EpisodeReplay(Episode(_scenario(SHORT), 0))
    warm = full_length(short_runs[0]["torques"], replay.steps)
    poor = warm.copy()
    poor[400:] += (0.0, 1.0)  # from 0.8 s the elbow pushes 1 N m more: the hold's force drifts off
    before = replay.metrics(replay.run(poor[None]), 0)[HEADLINE]
    tc = contact_time_of(replay, poor)
    knots = [tc + o for o in (-0.05, 0.0, 0.05, 0.15, 0.3, 0.5, 0.7)]
    result = optimize(replay, poor, budget=60, knots=knots)
    assert result.start_headline == pytest.approx(before, rel=1e-12)
    # it undoes the bump's damage and more: below the policy's own episode, in two iterations
    assert before > short_runs[0][HEADLINE]
    assert result.headline < short_runs[0][HEADLINE] < before
    assert replay.metrics(replay.run(result.torques[None]), 0)[HEADLINE] == pytest.approx(result.headline, rel=1e-9)
    # deterministic: one run, one result
    again = optimize(replay, poor, budget=60, knots=knots)
    np.testing.assert_array_equal(again.torques, result.torques)


def test_the_knot_basis_is_a_partition_of_unity_after_its_first_knot():
    knots = [0.15 + o for o in IMPACT_OFFSETS]
    basis = knot_basis(2000, 0.001, knots)
    first = int(np.argmax(basis[:, 0] == 1.0))
    np.testing.assert_allclose(basis[first:].sum(axis=1), 1.0, atol=1e-12)
    assert np.all(basis >= 0.0) and np.all(basis <= 1.0)
    assert np.all(basis[0] == 0.0)  # the first control step keeps the warm start's torque
    # from a start on: nothing moves up to it (the hold's stage leaves the impact as it is)
    hold = knot_basis(2000, 0.001, np.linspace(0.3, 1.999, 40), start=0.27)
    assert np.all(hold[:271] == 0.0) and np.all(hold[272:].sum(axis=1) > 0.0)
    with pytest.raises(ValueError, match="knots"):
        knot_basis(2000, 0.001, [0.5], start=2.5)


@pytest.mark.slow
def test_the_command_writes_a_cache_that_bounds_its_policies(tmp_path):
    assert main(["--episodes", "1", "--budget", "60", "--scenarios", SHORT, "--out", str(tmp_path),
                   "--no-progress", "--workers", "1"]) == 0  # fmt: skip
    rows, policies = read_csv(tmp_path / "ceiling.csv"), read_csv(tmp_path / "policies.csv")
    assert len(rows) == 1
    assert all(rows[0][HEADLINE] <= p[HEADLINE] + BOUND_TOLERANCE for p in policies if p[HEADLINE] is not None)
    provenance = json.loads((tmp_path / "ceiling.json").read_text())
    assert provenance["episodes"] == {SHORT: list(_scenario(SHORT).seeds)}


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


def test_the_cached_best_sequence_replays_to_its_headline(cache):
    """The ceiling is reached by a real sequence: the cached torques of the short episode, replayed in it, give
    the cached headline exactly, within the drives' torque rating."""
    rows, _, _ = cache
    row = next(r for r in rows if r["scenario"] == SHORT)
    torques = np.load(CACHE / TORQUES_FILE)[f"{SHORT}/{row['seed']}"]
    replay = EpisodeReplay(Episode(_scenario(SHORT), row["seed"]))
    metrics = replay.metrics(replay.run(torques[None]), 0)
    # the cache's headline was written by the ceiling's run, maybe on another CPU: to a few ulps
    assert within_ulps(metrics[HEADLINE], row[HEADLINE]) and not metrics["terminated"]
    assert np.abs(torques).max() <= 87.0 + 1e-9  # the rated drives' limit
