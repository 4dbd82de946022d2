"""evaluate.py end to end: files, schema, no NaN, determinism (one quick run in a process of its own;
the other command-line cases run evaluate.main in this process)."""

import csv
import io
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rcforce_gym.measurement.metrics import HEADLINE, METRIC_NAMES
from rcforce_gym.measurement.statistics import PAIRED_BASELINES, paired_comparisons
from rcforce_gym.outputs.console import print_summary
from rcforce_gym.outputs.text import format_number
from rcforce_gym.policies import registry
from rcforce_gym.policies.specs import (
    PolicySpec,
    baseline_specs,
    default_policy_specs,
    learned_spec,
    shipped_agent_dirs,
)
from rcforce_gym.protocol.scenarios import benchmark_scenarios, default_scenarios
from rcforce_gym.running.rollout import BUDGET
from rcforce_gym.running.runner import _batches, jobs_for, run_benchmark

ROOT = Path(__file__).resolve().parents[1]
from rcforce_gym.evaluation import cli as evaluate

#: the quick run's figures (sensitivity.png needs the full run's sweep; the training curves, the same in
#: every run, and the force figures' every-configuration twins are left to the default and full runs; gap.png is
#: drawn where stable_poles and the oracle differ, which on the rated arm, both ending at the rated speed, they do
#: not)
FIGURES = (
    "path.png",
    "regulation_force.png",
    "tracking_force.png",
    "rated_regulation_force.png",
    "rated_tracking_force.png",
    "randomized.png",
    "rated_tilted.png",
    "paired.png",
)


pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "tmp"
    cmd = [sys.executable, "evaluate.py", "--quick", "--out", str(out)]
    first = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0, first.stderr[-3000:]
    return out, (out / "metrics.json").read_text(), first.stdout


def test_quick_run_writes_every_file(quick_run):
    out, _, stdout = quick_run
    for name in ("metrics.json", "metrics.csv", *FIGURES):
        assert (out / name).stat().st_size > 1000, name
    budget = json.loads((out / "budget.json").read_text())
    assert budget["mujoco_s"] > 0 and 0 < budget["mujoco_share_of_rollouts"] < 1 and budget["control_steps"] > 0
    assert "Where the time went" in stdout
    assert "paper's claims" in stdout.lower() or "claims" in stdout


def test_metrics_json_schema_and_no_nan(quick_run):
    _out, text, _ = quick_run
    assert "NaN" not in text and "Infinity" not in text
    doc = json.loads(text)
    assert set(doc) >= {"config", "episodes", "aggregates", "paper_claims", "metric_names", "paired_comparisons",
                        "gap_closed"}  # fmt: skip
    assert "versions" in doc["config"] and doc["config"]["quick"] is True
    policies = {e["policy"] for e in doc["episodes"]}
    assert {"position_only", "parallel", "reaction_compensation", "adaptive_poles", "hindsight_best"} <= policies
    assert not any(p.startswith("hindsight_best[") for p in policies)  # the grid's laws are scored as one
    groups = {e["group"] for e in doc["episodes"]}
    assert groups == {  # the quick run: one episode of every headline group
        "regulation",
        "tracking",
        "rated",
        "rated_randomized",
        "rated_randomized_ood",
        "rated_hardware",
        "rated_sensor",
        "rated_tilted",
    }
    for e in doc["episodes"]:
        assert set(METRIC_NAMES) <= set(e)
        assert isinstance(e["seed"], int)
    for a in doc["aggregates"]:
        assert set(a["metrics"]) == set(METRIC_NAMES)
    claims = {c["section"] for c in doc["paper_claims"]}
    assert claims == {"3", "3.2", "3.3"}  # §3.4 needs the full run's sensitivity sweep
    for c in doc["paper_claims"]:
        # a claim holds, fails, or (None) could not be measured, and then has no measured value
        assert c["holds"] in (True, False, None) and (c["measured"] is None or isinstance(c["measured"], float))
        assert c["holds"] is not None or c["measured"] is None
    # configurations: every policy, with a mean, an interval where there are several samples, a median
    configs = {c["configuration"] for c in doc["configurations"]}
    assert {"parallel", "reaction_compensation", "impedance", "admittance", "hybrid"} <= configs
    randomized = next(
        c for c in doc["configurations"] if c["scenario"] == "rated_randomized" and c["configuration"] == "ppo_gains"
    )
    # the smoke run runs each learned configuration's first seed, one episode: no interval (the default run's three
    # seeds give one over seeds: tests/test_metrics.py's bootstrap tests)
    assert randomized["seeds"] == ["ppo_gains_s0"] and randomized["interval_over"] == "episodes"
    rms = randomized["metrics"]["rms_force_error_N"]
    assert rms["ci_low"] is None and rms["ci_high"] is None and rms["mean"] == rms["median"] is not None
    assert str(ROOT) not in text  # no absolute machine paths


def test_the_printed_summary_fits_100_columns_and_says_what_matters(quick_run):
    """The run's summary at rich's width 100: no line wider, and the headline table (every configuration), the
    claims' count, the files and the time are there."""
    from rich.console import Console

    out, text, stdout = quick_run
    doc = json.loads(text)
    budget = json.loads((out / "budget.json").read_text())
    console = Console(width=100, file=io.StringIO(), record=True)
    print_summary(doc, budget, out, [out / "metrics.csv", out / "summary.md", out / "paired.png"], console)
    printed = console.export_text()
    assert max(len(line) for line in printed.splitlines()) <= 100
    for c in doc["configurations"]:
        if c["configuration"] != "ceiling":
            assert c["configuration"] in printed
    held = sum(c["holds"] is True for c in doc["paper_claims"])
    assert f"claims (§3): {held} hold" in printed and str(out) in printed and "summary.md" in printed
    assert "Where the time went" in printed and f"{budget['total_s']:.1f} s in all" in printed
    assert len(stdout.splitlines()) < 120  # the command's own print: a summary, the full tables in summary.md


def _rows_by_episode(specs, scenarios, share):
    rows = run_benchmark(specs, scenarios, progress=False, share=share)
    return {(r["policy"], r["scenario"], r["seed"]): r for r in rows}, rows


#: what a row says of its run (the rest names the policy that ran: its name, interface id and K̂e)
RUN_COLUMNS = ("episode_return", *METRIC_NAMES)


def _sharing_fixture():
    """The pairs the runner shares, as the default evaluation's specs, on a paper scenario and three rated ones."""
    by_name = {s.name: s for s in default_policy_specs()}
    member = PolicySpec("hindsight_best", "hindsight_best").expand()[3]  # the grid's untold law: the tuned poles
    specs = [by_name[n] for n in ("stable_poles", "ppo_torque_poles_base", "ppo_memory_base", "position_only",
                                  "ppo_torque_base")] + [PolicySpec("grid_law", member.kind, member.params)]  # fmt: skip
    names = ("regulation", "rated_regulation", "rated_randomized", "rated_hardware")
    return specs, [s for s in benchmark_scenarios("quick", 1) if s.name in names]


def test_the_runs_shared_are_equal_run_apart_and_the_rest_are_not_shared():
    """Run apart (share=False), the pairs the runner shares give the same run on every episode, bit for bit: the
    hindsight-best grid's untold law beside the stable-poles law (one poles action, in one env); the two poles
    corrections' base laws are not shared (the v1 one governs its law on rated drives: the same runs on the paper's
    ideal arm only), ppo_torque's base law is not position_only (another interface's reward: its return differs)."""
    specs, scenarios = _sharing_fixture()
    rows, _ = _rows_by_episode(specs, scenarios, share=False)

    def differing(a, b, where=None):
        return {k for (p, s, seed), r in rows.items() if p == a and (where is None or s in where) for k in RUN_COLUMNS
                if repr(r[k]) != repr(rows[b, s, seed][k])}  # fmt: skip

    rated = [s.name for s in scenarios if s.split != "paper"]
    paper = [s.name for s in scenarios if s.split == "paper"]
    # the v1 correction's base law (rated_authority) is the v0 memory agents' on ideal drives, not on rated ones
    assert differing("ppo_torque_poles_base", "ppo_memory_base", paper) == set()
    assert {"rms_error_after_contact_N"} <= differing("ppo_torque_poles_base", "ppo_memory_base", rated)
    assert differing("stable_poles", "grid_law") == set()  # the paper's untold law is stable_poles' own too
    assert differing("position_only", "ppo_torque_base", rated) == {"episode_return"}
    assert {"rms_error_after_contact_N"} <= differing("stable_poles", "ppo_torque_poles_base", rated)
    jobs = jobs_for([s for spec in specs for s in spec.expand()], scenarios)
    _, same_as = _batches(jobs, (), share=True)
    shared = {(jobs[j][0].name, jobs[s][0].name) for j, s in same_as.items()}
    assert shared == {("grid_law", "stable_poles")}


def test_a_shared_run_gives_every_row_as_separate_runs_do():
    specs, scenarios = _sharing_fixture()
    apart, apart_rows = _rows_by_episode(specs, scenarios, share=False)
    shared, shared_rows = _rows_by_episode(specs, scenarios, share=True)
    order = [[(r["policy"], r["scenario"], r["seed"]) for r in rows] for rows in (apart_rows, shared_rows)]
    assert order[0] == order[1]  # the same rows in the same order
    for key, row in apart.items():
        assert {k: v for k, v in row.items() if k != "record"}.keys() == {k for k in shared[key] if k != "record"}
        assert all(repr(shared[key][k]) == repr(v) for k, v in row.items() if k != "record"), key


def test_stable_poles_runs_the_sensitivity_study_with_its_estimate_in_the_env():
    """The stable-poles law places its poles on the env's K̂e, so the sensitivity scenarios must reach
    the env (reset options), not only the recorded row: its error moves with the estimate."""
    specs = [s for s in baseline_specs() if s.name == "stable_poles"]
    scenarios = [s for s in default_scenarios(1, quick=True) if s.group == "sensitivity"]
    rows = run_benchmark(specs, scenarios, progress=False)
    by_estimate = {round(e["stiffness_estimate"]): e["rms_force_error_N"] for e in rows}
    assert set(by_estimate) == {90, 135, 165, 210}  # the quick study's −40, −10, +10, +40 %
    assert by_estimate[90] < by_estimate[135] < by_estimate[165] < by_estimate[210]


def test_metrics_csv_matches_json(quick_run):
    out, text, _ = quick_run
    doc = json.loads(text)
    with open(out / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    episodes = [r for r in rows if r["row"] == "episode"]
    assert len(episodes) == len(doc["episodes"])
    assert {r["row"] for r in rows} == {
        "episode",
        "seed_mean",
        "configuration_mean",
        "configuration_ci_low",
        "configuration_ci_high",
        "configuration_median",
    }
    assert "nan" not in (out / "metrics.csv").read_text().lower()


def rows_header(header: str) -> list[str]:
    return [cell.strip() for cell in header.split("|")[2:-1]]


def test_summary_md_has_every_configuration_on_every_scenario(quick_run):
    out, text, _ = quick_run
    doc = json.loads(text)
    lines = (out / "summary.md").read_text().splitlines()
    header = next(line for line in lines if line.startswith("| scenario |"))
    # every configuration but the ceiling (its own table compares it on the episodes it covers)
    assert header.count("|") == len({c["configuration"] for c in doc["configurations"]} - {"ceiling"}) + 2
    scenarios = {c["scenario"] for c in doc["configurations"]}
    assert {line.split("|")[1].strip() for line in lines if line.startswith("| ") and line != header} >= scenarios
    # the tangential table: the same layout, each cell the configuration's RMS tangential error in mm
    start = next(i for i, line in enumerate(lines) if line.startswith("RMS tangential error (mm)"))
    names = rows_header(header)
    assert lines[start + 2] == header
    rows = {}
    for line in lines[start + 4 :]:
        if not line.startswith("|"):
            break
        rows[line.split("|")[1].strip()] = [cell.strip() for cell in line.split("|")[2:-1]]
    assert set(rows) == scenarios
    for c in doc["configurations"]:
        if c["configuration"] == "ceiling":
            continue
        mean = c["metrics"]["rms_tangential_error_m"]["mean"]
        assert rows[c["scenario"]][names.index(c["configuration"])].split(" ")[0] == format_number(1000.0 * mean, 3)
    claim_rows = [line for line in lines if line.startswith("| 3")]
    assert len(claim_rows) == len(doc["paper_claims"])
    assert all(len(re.findall(r"(?<!\\)\|", row)) == 7 for row in claim_rows)  # six cells each, | escaped inside


def test_summary_md_says_what_each_learned_configuration_acts_on(quick_run):
    """A reader of the table can tell the agents that tune or correct a law from those that replace it."""
    out, _, _ = quick_run
    text = (out / "summary.md").read_text()  # the console's summary leaves the legend to it
    lines = {line.split("`")[1]: line for line in text.splitlines() if line.startswith("- `")}
    assert set(lines) == {"ppo_gains", "ppo_torque_poles", "ppo_torque", "ppo_memory"}
    assert "tunes the force law" in lines["ppo_gains"] and "corrects" in lines["ppo_memory"]
    assert "corrects" in lines["ppo_torque_poles"]
    assert "from scratch: τ = τ_servo(v = 0) + 50 N·m · a" in lines["ppo_torque"] and "per 10 ms" in lines["ppo_torque"]


def test_paired_comparisons_pair_by_episode_and_count_wins():
    """Two seeds of "x" against RC on three episodes: a wall where RC sensed no contact leaves the pairs,
    a terminated learned episode is no win, and the estimate is the ratio of the paired means."""

    def episode(policy, seed, rms, terminated=0.0):
        return {
            "policy": policy,
            "scenario": "randomized",
            "seed": seed,
            "rms_force_error_N": rms,
            "terminated": terminated,
        }

    episodes = [
        episode("reaction_compensation", 1, 1.0),
        episode("reaction_compensation", 2, 2.0),
        episode("reaction_compensation", 3, None),
        episode("x_s0", 1, 0.5),
        episode("x_s0", 2, 2.5),
        episode("x_s0", 3, 0.1),
        episode("x_s1", 1, 0.9, terminated=1.0),
        episode("x_s1", 2, 1.9),
        episode("x_s1", 3, 0.1),
    ]
    (entry,) = paired_comparisons(episodes, ["x"], baselines=("reaction_compensation",))
    assert entry["seeds"] == ["x_s0", "x_s1"] and entry["n_episodes"] == 2 and entry["pairs"] == 4
    assert entry["terminated"] == 1 and entry["wins"] == 2  # x_s0 on wall 1 and x_s1 on wall 2
    assert entry["relative_difference"] == pytest.approx((0.5 + 2.5 + 0.9 + 1.9) / 4 / 1.5 - 1.0)
    assert entry["ci_low"] <= entry["relative_difference"] <= entry["ci_high"]
    none = [episode("reaction_compensation", 1, None), episode("x_s0", 1, 0.5)]
    (entry,) = paired_comparisons(none, ["x"], baselines=("reaction_compensation",))
    assert entry["relative_difference"] is None and entry["pairs"] == 0


def test_paired_comparisons_agree_with_the_configuration_means(quick_run):
    """Where every episode is defined on both sides, the paired estimate (on the rated benchmark's headline)
    is the ratio of the two configurations' means in the main table; the best classical role names the classical
    baseline with the lowest mean there, the base-law role the configuration's own base law; summary.md has a
    paired table per role."""
    out, text, _ = quick_run
    doc = json.loads(text)
    means = {(c["configuration"], c["scenario"]): c for c in doc["configurations"]}
    learned = {"ppo_gains", "ppo_torque_poles", "ppo_torque", "ppo_memory"}
    checked = 0
    for p in doc["paired_comparisons"]:
        assert p["configuration"] in learned and p["role"] in PAIRED_BASELINES
        mine, theirs = means[p["configuration"], p["scenario"]], means[p["baseline"], p["scenario"]]
        if p["role"] == "base law":
            assert p["baseline"] == p["configuration"] + "_base"
        else:
            classical = [means[c, p["scenario"]]["metrics"][HEADLINE]["mean"] for c in registry.names("classical")
                         if (c, p["scenario"]) in means]  # fmt: skip
            assert theirs["metrics"][HEADLINE]["mean"] == min(classical)
        if p["n_episodes"] == theirs["n_episodes"] == mine["n_episodes"] // mine["n_seeds"]:
            ratio = mine["metrics"][HEADLINE]["mean"] / theirs["metrics"][HEADLINE]["mean"]
            assert p["relative_difference"] == pytest.approx(ratio - 1.0, rel=1e-9, abs=1e-12)
            checked += 1
    assert checked >= 40
    summary_md = (out / "summary.md").read_text()
    assert "against the best classical baseline of each scenario" in summary_md
    assert "against its own base law" in summary_md


def test_two_runs_give_identical_records_bit_for_bit():
    """One seed makes one result: the same specs and scenarios, run twice, give identical rows (every
    metric, the per-step records of the plotted scenarios), analytic and learned, noisy and randomized;
    the second run on two worker processes, the first on this one."""
    specs = [*(s for s in baseline_specs() if s.name in ("reaction_compensation", "stable_poles")),
             learned_spec(shipped_agent_dirs()[0])]  # fmt: skip
    scenarios = [
        s for s in default_scenarios(2, quick=True) if s.name in ("rated_randomized", "rated_sensor_regulation")
    ]
    scenarios.append(default_scenarios(1)[0])  # regulation, with its per-step record
    steps = BUDGET.control_steps
    first = run_benchmark(specs, scenarios, progress=False, workers=1)
    serial = BUDGET.control_steps - steps
    second = run_benchmark(specs, scenarios, progress=False, workers=2)
    assert serial > 0 and BUDGET.control_steps - steps == 2 * serial  # the workers' budgets came back
    assert len(first) == len(second) == 3 * (2 + 1 + 1)
    for a, b in zip(first, second):
        record_a, record_b = a.pop("record", {}), b.pop("record", {})
        assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)
        assert record_a.keys() == record_b.keys()
        assert all(np.array_equal(record_a[k], record_b[k]) for k in record_a)


def test_bad_model_path_is_a_clear_error(tmp_path, capsys):
    assert evaluate.main(["--quick", "--model", str(tmp_path / "nope.zip"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.zip" in capsys.readouterr().err


def test_an_agent_loads_once_per_process_and_again_when_its_files_change(tmp_path, monkeypatch):
    import os
    import shutil

    import rcforce_gym.agents.learned
    import rcforce_gym.policies.specs
    from rcforce_gym.policies.specs import learned_spec, shipped_agent_dirs
    from rcforce_gym.protocol.scenarios import Scenario
    from rcforce_gym.running.runner import run_benchmark

    folder = tmp_path / "agent"
    shutil.copytree(shipped_agent_dirs()[0], folder)
    loads = []
    real = rcforce_gym.agents.learned.load_agent
    monkeypatch.setattr(rcforce_gym.policies.specs, "load_agent", lambda *a, **k: loads.append(a) or real(*a, **k))
    spec = learned_spec(folder)  # as evaluate.py makes it
    rows = run_benchmark([spec], [Scenario("regulation", "regulation", {"task": "regulation"}, (0,))], progress=False)
    assert len(rows) == 1 and len(loads) == 1  # the spec's check and the rollout share one load
    assert learned_spec(folder, name="copy").name == "copy" and len(loads) == 1  # another label, the same model
    model = folder / "policy.safetensors"
    os.utime(model, ns=(model.stat().st_atime_ns, model.stat().st_mtime_ns + 1_000_000_000))
    learned_spec(folder)
    assert len(loads) == 2  # a changed file is read again


def test_policies_takes_a_configuration_name_for_all_its_seeds(tmp_path, capsys):
    """`--policies ppo_gains` runs the three shipped seeds (the tables' name for them); a bad name is still
    an error that lists the configurations."""
    out = tmp_path / "run"
    args = ["--policies", "ppo_gains", "reaction_compensation", "--scenarios", "regulation", "--no-plots"]
    assert evaluate.main([*args, "--out", str(out)]) == 0
    policies = {e["policy"] for e in json.loads((out / "metrics.json").read_text())["episodes"]}
    assert policies == {"ppo_gains_s0", "ppo_gains_s1", "ppo_gains_s3", "reaction_compensation"}
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        evaluate.main(["--policies", "ppo_gain", *args[3:], "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "unknown --policies ['ppo_gain']" in err and "'ppo_gains'" in err


def test_the_paired_figure_draws_what_was_paired_and_nothing_without_pairs(tmp_path):
    from rcforce_gym.outputs.plots import plot_paired

    def entry(config, baseline, scenario, estimate):
        low, high = (None, None) if estimate is None else (estimate - 0.01, estimate + 0.01)
        return {
            "configuration": config,
            "baseline": baseline,
            "scenario": scenario,
            "relative_difference": estimate,
            "ci_low": low,
            "ci_high": high,
        }

    for config in ("a", "b"):  # two learned configurations, as loading their agents declares them
        registry.declare_learned(config)
    paired = [
        entry("a", "reaction_compensation", "regulation", -0.05),
        entry("a", "stable_poles", "regulation", 0.02),
        entry("b", "reaction_compensation", "sensor_regulation", None),
        entry("b", "stable_poles", "tracking", 4.0),
    ]
    path = plot_paired(paired, tmp_path)
    assert path == tmp_path / "paired.png" and path.stat().st_size > 10_000
    assert plot_paired([], tmp_path / "none") is None
    assert plot_paired([entry("a", "stable_poles", "tilted_regulation_+0.2", 0.1)], tmp_path / "none") is None


def test_out_is_replaced_whole_and_a_foreign_folder_is_refused(tmp_path, capsys):
    """A rerun into --out leaves no file of the older run (a figure drawn then, metrics written now);
    a folder that is not an evaluate.py run is never replaced."""
    out = tmp_path / "run"
    args = ["--policies", "reaction_compensation", "--scenarios", "regulation", "--out", str(out)]
    assert evaluate.main(args) == 0
    assert (out / "path.png").exists()
    assert evaluate.main([*args, "--no-plots"]) == 0
    assert not (out / "path.png").exists() and (out / "metrics.json").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no partial folder left
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        evaluate.main([*args[:-1], str(foreign)])
    assert exit_.value.code == 2 and "not an evaluate.py run" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "keep me"


def test_a_broken_agent_folder_is_an_error_that_names_it_before_anything_runs(tmp_path, capsys):
    folder = tmp_path / "agent"
    shutil.copytree(shipped_agent_dirs()[0], folder)
    (folder / "agent.json").write_text("[1, 2]")
    assert evaluate.main(["--model", str(folder), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "agent.json must hold a JSON object" in err and not (tmp_path / "o").exists()
