"""The benchmark's ceiling (rcforce_gym.ceiling.search): the cached bound holds on every covered episode, the
open-loop replay reproduces a policy's episode exactly, the optimizer improves a poor warm start, and the rows
the evaluation reads have its keys and no NaN."""

import json
import math

import numpy as np
import pytest

from rcforce_gym.ceiling import search as C
from rcforce_gym.measurement.metrics import METRIC_NAMES
from rcforce_gym.policies.specs import PolicySpec, learned_spec, shipped_agent_dirs
from rcforce_gym.protocol.scenarios import benchmark_scenarios

#: the bound's tolerance (N): a warm start's replay reproduces its policy's headline bit for bit (the cache's
#: provenance records the measured deviation, 0 N), so the ceiling, the lowest of those replays and of the
#: optimizer's candidates, is at most every policy's; 1e-9 N leaves room for nothing but a reordered float sum
BOUND_TOLERANCE = 1e-9
#: the short episode of the exactness checks: the realistic sensor loop (noise, delay, filter, drift) at 500 Hz,
#: one second of regulation (1000 control steps)
SHORT = "rated_sensor_regulation"


def _scenario(name):
    return next(s for s in C.covered_scenarios(1) if s.name == name)


@pytest.fixture(scope="module")
def cache():
    rows = C.read_csv(C.CACHE / "ceiling.csv")
    policies = C.read_csv(C.CACHE / "policies.csv")
    provenance = json.loads((C.CACHE / "ceiling.json").read_text())
    return rows, policies, provenance


@pytest.fixture(scope="module")
def short_runs():
    """hybrid (the paper's interface, every control step) and one shipped agent (its own interface and frame skip)
    on the short episode, with their realized torques."""
    specs = [PolicySpec("hybrid", "hybrid", tuned=True)]
    agents = shipped_agent_dirs()
    if agents:
        specs.append(learned_spec(agents[0]))
    return C.policy_runs(specs, [_scenario(SHORT)], workers=1, progress=False)


def test_the_cached_ceiling_bounds_every_policy_on_every_covered_episode(cache):
    rows, policies, provenance = cache
    ceiling = {(r["scenario"], r["seed"]): r[C.HEADLINE] for r in rows}
    assert len(ceiling) == len(rows) == sum(len(v) for v in provenance["episodes"].values())
    assert provenance["replay_max_deviation_N"] <= BOUND_TOLERANCE
    checked = 0
    for p in policies:
        key = (p["scenario"], p["seed"])
        assert key in ceiling, f"{key}: a policy's episode the ceiling does not cover"
        headline = math.inf if p[C.HEADLINE] is None else p[C.HEADLINE]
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
        if p["group"] == "rated_hardware" and p[C.HEADLINE] is not None:
            key = (p["scenario"], p["seed"])
            best[key] = min(best.get(key, math.inf), p[C.HEADLINE])
    better = [r[C.HEADLINE] < best[(r["scenario"], r["seed"])] for r in hardware]
    assert sum(better) > 0.5 * len(hardware)
    assert [bool(r["improved"]) for r in hardware] == better


def test_ceiling_rows_have_the_evaluation_keys_and_no_nan(cache, short_runs):
    rows = C.ceiling_rows(C.covered_scenarios(C.RANDOMIZED_EPISODES))
    assert len(rows) == len(cache[0])
    evaluation_keys = set(short_runs[0]) - {"torques"}  # a run_benchmark row's keys
    for r in rows:
        assert evaluation_keys <= set(r)
        assert r["policy"] == C.CEILING and r["warm_start"] in cache[2]["policies"]
        for k, v in r.items():
            assert v is None or isinstance(v, str) or math.isfinite(v), (k, v)
        assert r[C.HEADLINE] is not None
    # matched by name and seed: a scenario with other seeds than the cache's gets only the covered ones
    wider = [s for s in benchmark_scenarios("headline", 12) if s.name == "rated_hardware"]
    assert {r["seed"] for r in C.ceiling_rows(wider)} == {r["seed"] for r in rows if r["scenario"] == "rated_hardware"}
    assert C.ceiling_rows(wider, path=C.CACHE / "no_such_file.csv") == []


def test_the_headroom_per_group_from_evaluation_rows(cache):
    rows, policies, _ = cache
    table = C.headroom([*policies, *rows])
    groups = {r["group"] for r in rows}
    assert {e["group"] for e in table} == groups
    for e in table:
        assert e["episodes"] == sum(r["group"] == e["group"] for r in rows)
        assert e["ceiling_mean_N"] <= e["per_episode_best_mean_N"] + BOUND_TOLERANCE
        assert e["per_episode_best_mean_N"] <= e["best_policy_mean_N"]
        assert e["headroom_N"] == pytest.approx(e["best_policy_mean_N"] - e["ceiling_mean_N"])
        assert e["headroom_pct"] == pytest.approx(100 * e["headroom_N"] / e["best_policy_mean_N"])
    # only the covered episodes count: a policy row of an uncovered episode changes nothing
    extra = dict(policies[0], seed=-1, **{C.HEADLINE: 1e6})
    assert C.headroom([*policies, extra, *rows]) == table


def test_the_replay_of_a_policys_torques_reproduces_its_episode(short_runs):
    episode = C.Episode(_scenario(SHORT), _scenario(SHORT).seeds[0])
    replay = C.EpisodeReplay(episode)
    assert replay.steps == 1000  # one control step per step at the scenario's 500 Hz
    rollouts = replay.run(np.array([C._full_length(r["torques"], replay.steps) for r in short_runs]))
    headlines, _ = replay.scores(rollouts)
    for k, r in enumerate(short_runs):
        metrics = replay.metrics(rollouts, k)
        assert metrics[C.HEADLINE] == r[C.HEADLINE], r["policy"]  # bit for bit
        # the other metrics too, but for the flag of a clipped command (the policy's own command)
        for name in METRIC_NAMES:
            if name != "clipped_fraction":
                assert metrics[name] == r[name], (r["policy"], name)
        assert headlines[k] == pytest.approx(r[C.HEADLINE], rel=1e-12)  # the optimizer's vectorized score
        np.testing.assert_array_equal(rollouts.data[k, 1 : replay.steps + 1, 11:13], r["torques"][: replay.steps])


def test_the_scores_count_a_terminated_replays_lost_steps_as_the_benchmark_does():
    replay = C.EpisodeReplay(C.Episode(_scenario(SHORT), 0))
    # full torque on the elbow: past the rated speed, the episode ends terminated
    push = np.tile(replay.rest_torque, (1, replay.steps, 1))
    push[0, :, 1] -= 40.0
    rollouts = replay.run(push)
    assert rollouts.terminated[0]
    assert replay.scores(rollouts)[0][0] == pytest.approx(replay.metrics(rollouts, 0)[C.HEADLINE], rel=1e-12)


def test_the_optimizer_improves_a_poor_warm_start(short_runs):
    replay = C.EpisodeReplay(C.Episode(_scenario(SHORT), 0))
    warm = C._full_length(short_runs[0]["torques"], replay.steps)
    poor = warm.copy()
    poor[400:] += (0.0, 1.0)  # from 0.8 s the elbow pushes 1 N m more: the hold's force drifts off
    before = replay.metrics(replay.run(poor[None]), 0)[C.HEADLINE]
    tc = C.contact_time_of(replay, poor)
    knots = [tc + o for o in (-0.05, 0.0, 0.05, 0.15, 0.3, 0.5, 0.7)]
    result = C.optimize(replay, poor, budget=60, knots=knots)
    assert result.start_headline == pytest.approx(before, rel=1e-12)
    # it undoes the bump's damage and more: below the policy's own episode, in two iterations
    assert before > short_runs[0][C.HEADLINE]
    assert result.headline < short_runs[0][C.HEADLINE] < before
    assert replay.metrics(replay.run(result.torques[None]), 0)[C.HEADLINE] == pytest.approx(result.headline, rel=1e-9)
    # deterministic: one run, one result
    again = C.optimize(replay, poor, budget=60, knots=knots)
    np.testing.assert_array_equal(again.torques, result.torques)


def test_the_knot_basis_is_a_partition_of_unity_after_its_first_knot():
    knots = [0.15 + o for o in C.IMPACT_OFFSETS]
    basis = C.knot_basis(2000, 0.001, knots)
    first = int(np.argmax(basis[:, 0] == 1.0))
    np.testing.assert_allclose(basis[first:].sum(axis=1), 1.0, atol=1e-12)
    assert np.all(basis >= 0.0) and np.all(basis <= 1.0)
    assert np.all(basis[0] == 0.0)  # the first control step keeps the warm start's torque
    # from a start on: nothing moves up to it (the hold's stage leaves the impact as it is)
    hold = C.knot_basis(2000, 0.001, np.linspace(0.3, 1.999, 40), start=0.27)
    assert np.all(hold[:271] == 0.0) and np.all(hold[272:].sum(axis=1) > 0.0)
    with pytest.raises(ValueError, match="knots"):
        C.knot_basis(2000, 0.001, [0.5], start=2.5)


@pytest.mark.slow
def test_the_command_writes_a_cache_that_bounds_its_policies(tmp_path):
    assert C.main(["--episodes", "1", "--budget", "60", "--scenarios", SHORT, "--out", str(tmp_path),
                   "--no-progress", "--workers", "1"]) == 0  # fmt: skip
    rows, policies = C.read_csv(tmp_path / "ceiling.csv"), C.read_csv(tmp_path / "policies.csv")
    assert len(rows) == 1
    assert all(rows[0][C.HEADLINE] <= p[C.HEADLINE] + BOUND_TOLERANCE for p in policies if p[C.HEADLINE] is not None)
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
    raw = ContactForceCore(make_config(**RATED_ARM, **C.REPLAY_INTERFACE), 2)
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
    assert provenance["policies"] == [s.name for s in C.evaluated_specs()]
    assert [s.name for s in C.evaluated_specs()] == [s.name for s in default_policy_specs()]
    today = {s.name: C._kwargs_text(s.env_kwargs) for s in C.covered_scenarios(1)}
    assert provenance["scenario_kwargs"] == {name: today[name] for name in provenance["scenario_kwargs"]}
    assert set(provenance["scenario_kwargs"]) == set(today)


def test_the_cached_best_sequence_replays_to_its_headline(cache):
    """The ceiling is reached by a real sequence: the cached torques of the short episode, replayed in it, give
    the cached headline exactly, within the drives' torque rating."""
    rows, _, _ = cache
    row = next(r for r in rows if r["scenario"] == SHORT)
    torques = np.load(C.CACHE / C.TORQUES_FILE)[f"{SHORT}/{row['seed']}"]
    replay = C.EpisodeReplay(C.Episode(_scenario(SHORT), row["seed"]))
    metrics = replay.metrics(replay.run(torques[None]), 0)
    assert metrics[C.HEADLINE] == row[C.HEADLINE] and not metrics["terminated"]
    assert np.abs(torques).max() <= 87.0 + 1e-9  # the rated drives' limit
