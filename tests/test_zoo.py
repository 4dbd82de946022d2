"""rl_zoo3 on ContactForce-v0 end to end: train, enjoy, record a video, and an Optuna study on SQLite.

The registered preset carries every env argument, so ``--env ContactForceGains-v0 --conf-file``
is all rl_zoo3 needs: its training, evaluation, ``enjoy`` and ``record_video`` envs all run in the
gains recipe's interface.  These are the docs' commands.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ZOO_ENV = ["--env", "ContactForceGains-v0", "--gym-packages", "rcforce_gym"]
pytestmark = pytest.mark.slow


def _run(args, timeout=900, **env):
    res = subprocess.run(
        [sys.executable, "-m", *args],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "MUJOCO_GL": "egl", **env},
    )
    assert res.returncode == 0, (res.stdout[-2000:], res.stderr[-3000:])
    return res


def test_rl_zoo_trains_with_evaluation_then_enjoys_and_records(tmp_path):
    logs = tmp_path / "logs"
    _run(
        [
            "rl_zoo3.train",
            "--algo",
            "ppo",
            *ZOO_ENV,
            "--conf-file",
            str(ROOT / "agents/hyperparams/ppo_gains.yml"),
            "-n",
            "2048",
            "--eval-freq",
            "256",
            "--eval-episodes",
            "1",
            "--log-folder",
            str(logs),
            "-params",
            "n_envs:2",
            "n_steps:256",
            "batch_size:64",
        ]
    )
    assert list(logs.rglob("ContactForceGains-v0.zip")) and list(logs.rglob("evaluations.npz"))
    from stable_baselines3 import PPO

    # the preset's arguments reached the env: the loop observed (25 + 3 entries)
    assert PPO.load(next(logs.rglob("ContactForceGains-v0.zip"))).observation_space.shape == (28,)
    _run(["rl_zoo3.enjoy", "--algo", "ppo", *ZOO_ENV, "-f", str(logs), "--exp-id", "1", "-n", "50", "--no-render"])
    # record_video has no --gym-packages: rcforce_gym.zoo registers the env and runs it
    _run(
        [
            "rcforce_gym.zoo",
            "record_video",
            "--algo",
            "ppo",
            "--env",
            "ContactForceGains-v0",
            "-f",
            str(logs),
            "--exp-id",
            "1",
            "-n",
            "50",
            "-o",
            str(tmp_path / "video"),
        ]
    )
    assert list((tmp_path / "video").rglob("*.mp4"))


def test_rl_zoo_optuna_study_on_sqlite(tmp_path):
    db = tmp_path / "study.db"
    _run(
        [
            "rl_zoo3.train",
            "--algo",
            "ppo",
            *ZOO_ENV,
            "--conf-file",
            str(ROOT / "agents/hyperparams/ppo_gains.yml"),
            "-optimize",
            "--n-trials",
            "2",
            "--n-jobs",
            "1",
            "-n",
            "512",
            "--eval-episodes",
            "1",
            "--n-evaluations",
            "1",
            "--storage",
            f"sqlite:///{db}",
            "--study-name",
            "contact_force",
            "--log-folder",
            str(tmp_path / "logs"),
            "--sampler",
            "random",
            "--pruner",
            "none",
            "-params",
            "n_envs:2",
        ]
    )
    import optuna

    study = optuna.load_study(study_name="contact_force", storage=f"sqlite:///{db}")
    assert len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]) == 2
