"""The hyperparameter search (rcforce_gym.training.sweep): two worker processes sharing one Optuna storage."""

from __future__ import annotations

import csv
import json
import math
import os
import shlex
import subprocess
import sys
from collections import Counter
from pathlib import Path

import optuna
import pytest
import yaml

from rcforce_gym.training.config import TrainConfig
from rcforce_gym.training.sweep import CONFIG_ATTR, _flag_value, join_study, main, open_storage

ROOT = Path(__file__).resolve().parents[1]
#: a trial of a few thousand env steps: 8 envs, rollouts of 64 steps, a validation every 1024 steps
TINY = ["--env", "ContactForceTorquePoles-v0", "--timesteps", "2048", "--time-budget", "0", "--n-envs", "8",
        "--eval-freq", "1024", "--validation-episodes", "1", "--hyperparams", "n_steps=64", "batch_size=256"]  # fmt: skip


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def test_a_value_survives_the_command_line_as_yaml():
    for value in (1e-05, 2.0370710428844957e-08, 3e-4, 1e20, 0.5, 7, True, "auto", {"net_arch": [64, 64]}):
        assert yaml.safe_load(_flag_value(value)) == value and type(yaml.safe_load(_flag_value(value))) is type(value)


def test_a_worker_with_another_configuration_is_refused(tmp_path):
    storage = open_storage(str(tmp_path / "s.log"))
    base = TrainConfig(env_id="ContactForceTorquePoles-v0", timesteps=2048)
    study = join_study(storage, "S", base)
    assert study.user_attrs[CONFIG_ATTR]["timesteps"] == 2048
    assert join_study(storage, "S", base).study_name == "S"  # the same command joins
    with pytest.raises(ValueError, match="timesteps"):
        join_study(storage, "S", TrainConfig(env_id="ContactForceTorquePoles-v0", timesteps=4096))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--n-trials", "0"], "--n-trials must be >= 1"),
        (["--time-budget", "nan"], "--time-budget"),
        (["--hyperparams", "gamma=2"], "gamma must be"),
    ],
)
def test_a_bad_argument_exits_2_naming_it(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_:
        main(["--storage", str(tmp_path / "s.log"), "--study-name", "S", "--out", str(tmp_path), *argv])
    assert exit_.value.code == 2 and message in capsys.readouterr().err


@pytest.mark.slow
def test_two_workers_share_one_study(tmp_path):
    """Two processes of the same command on one journal file: 4 complete trials numbered 0..3, 2 from each
    worker, every value finite and the run's own validation score; a trial's command reruns it."""
    storage = tmp_path / "sweep.log"
    argv = [sys.executable, "-m", "rcforce_gym.training.sweep", "--storage", str(storage), "--study-name", "S",
            "--n-trials", "2", "--out", str(tmp_path / "out"), *TINY]  # fmt: skip
    workers = [subprocess.Popen(argv, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True) for _ in range(2)]  # fmt: skip
    logs = [w.communicate(timeout=240)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], logs
    study = optuna.load_study(storage=open_storage(str(storage)), study_name="S")
    trials = study.get_trials(deepcopy=False)
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE] * 4
    assert sorted(t.number for t in trials) == [0, 1, 2, 3]
    pids = Counter(int(t.user_attrs["worker"].rsplit(":", 1)[1]) for t in trials)
    assert pids == {w.pid: 2 for w in workers}
    for t in trials:
        agent = json.loads((Path(t.user_attrs["run"]) / "agent.json").read_text())
        assert math.isfinite(t.value) and t.value == agent["validation"]["score"]
        assert set(t.params) == {"learning_rate", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef"}
    # the trial's recorded command (train.py) replays its run: the same validations, the same computation
    best = study.best_trial
    command = json.loads((Path(best.user_attrs["run"]) / "agent.json").read_text())["command"]
    replay = shlex.split(command)[2:] + ["--out", str(tmp_path / "replay")]
    subprocess.run([sys.executable, str(ROOT / "train.py"), *replay], cwd=tmp_path, env=_env(), check=True,
                   capture_output=True)  # fmt: skip

    def scores(folder: Path) -> list[str]:
        with open(folder / "curve.csv") as fh:
            return [row["score"] for row in csv.DictReader(fh)]

    assert scores(tmp_path / "replay" / f"trial_{best.number:04d}") == scores(Path(best.user_attrs["run"]))
