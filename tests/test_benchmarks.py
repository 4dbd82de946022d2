"""The measuring scripts under benchmarks/ run and keep their own checks (small settings)."""

import json
import runpy
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(script: str, args: list[str], monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", [script, *args])
    runpy.run_path(str(ROOT / "benchmarks" / script), run_name="__main__")


@pytest.mark.slow  # 90 s: 40 random-action runs of 20 episodes and 16 clipped-law batches
def test_replacement_ceiling_reproduces_rc_at_full_range_and_writes_its_record(tmp_path, monkeypatch, capsys):
    """The paper's gains at each space's full range every millisecond are RC (the check rows), the
    agent's own space stays above 1.5× RC on the nominal wall, and the record has config, versions,
    survival and bounds."""
    _run("replacement_ceiling.py", ["--episodes", "1", "--laws", "paper", "--out", str(tmp_path)], monkeypatch)
    doc = json.loads((tmp_path / "replacement_ceiling.json").read_text())
    rows = doc["rows"]
    rc = {r["scenario"]: r["rms_force_error_N"] for r in rows if r["policy"] == "reaction_compensation"}
    for space, full in (("residual", 3.0e4), ("torque", 1.0e5)):
        check = {
            r["scenario"]: r["rms_force_error_N"]
            for r in rows
            if r["space"] == space and r["scale"] == full and r["frame_skip"] == 1
        }
        assert check == pytest.approx(rc, abs=1e-3), space
        scale, skip = doc["config"]["spaces"][space]["scales"][0], doc["config"]["spaces"][space]["frame_skips"][0]
        own = [r for r in rows if r["space"] == space and r["scale"] == scale and r["frame_skip"] == skip]
        assert next(r for r in own if r["scenario"] == "regulation")["rms_force_error_N"] > 1.5 * rc["regulation"]
    assert {"python", "mujoco", "numpy"} <= set(doc["versions"])
    assert len(doc["random_action_survival"]) == 2 * (4 * 3 + 4 * 2)  # residual: 3 frame skips, torque: 2
    nominal = [b for b in doc["any_policy_bound"] if b["scenario"] == "regulation" and b["scale"] == 100.0]
    assert nominal[0]["rms_bound_N"] > 1.5 * rc["regulation"]
    assert "no policy below this RMS force error" in capsys.readouterr().out


@pytest.mark.slow  # 15 s: one --quick evaluation and two rate measurements
def test_evaluation_speed_times_the_quick_run_beside_reacher_and_mujoco(monkeypatch, capsys):
    """The benchmark times a --quick run in a process of its own and prints it with the ratios and its target."""
    _run("evaluation_speed.py", ["--runs", "quick", "--seconds", "0.2"], monkeypatch)
    printed = capsys.readouterr().out
    assert "Reacher-v5" in printed and "MuJoCo batch stepping" in printed
    line = next(line for line in printed.splitlines() if line.startswith("quick"))
    assert "target ≤ 8 s" in line and "x Reacher-v5" in line and "x MuJoCo's batch rate" in line
    assert "every target met" in printed or "missed: quick" in printed


@pytest.mark.slow  # 15 s: two rate measurements, one slice of raw stepping and of PPO
def test_training_speed_prints_the_raw_and_training_rates_their_ratio_and_where_the_time_goes(monkeypatch, capsys):
    _run("training_speed.py", ["--slices", "1", "--rollouts", "1", "--hyperparams", "n_envs=8", "n_steps=32",
                               "batch_size=64"], monkeypatch)  # fmt: skip
    printed = capsys.readouterr().out
    assert "Reacher-v5" in printed and "MuJoCo batch stepping" in printed and "raw vector env" in printed
    assert "x the raw env (target ≥ 0.6)" in printed
    for part in ("env step", "policy forward", "rollout, other", "update (train())", "other"):
        assert f"  {part} " in printed, part
