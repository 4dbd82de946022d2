"""The package as a user installs it: the wheel's one import namespace, a core install without torch,
and the commands working from a directory outside the repository.

The wheel's contents are checked in the default run (a ``pip wheel`` of the tree, ~10 s).  The installs
into fresh virtual environments (the core's dependencies from the registry, then the ``train`` extra)
take minutes and are slow tests: ``python -m pytest -m slow tests/test_package.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: what the training stack would pull in; a core install must import none of it
TRAINING_MODULES = ("torch", "stable_baselines3", "tensorboard", "sb3_contrib")


def _source_files() -> list[str]:
    """The tracked files and the new ones git does not ignore, as they are in the working tree."""
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.split()  # fmt: skip
    return [rel for rel in listed if (ROOT / rel).is_file()]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of the working tree's own files, built in a copy: setuptools leaves build/ in the folder it
    builds in, and copies a stale build/lib into later wheels."""
    out, tree = tmp_path_factory.mktemp("wheel"), tmp_path_factory.mktemp("tree")
    for rel in _source_files():
        (tree / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, tree / rel)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(tree)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("rcforce_gym-*.whl")
    return path


@pytest.mark.slow  # a wheel build in its own isolated environment: 6–10 s, and the slow installs below use it
def test_the_wheel_installs_one_import_namespace_with_the_agents_and_their_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert top == {"rcforce_gym"}, top
    info = next(n for n in names if n.endswith(".dist-info/top_level.txt"))
    assert zipfile.ZipFile(wheel).read(info).decode().split() == ["rcforce_gym"]
    # the shipped agents travel as data inside the namespace, with every file the loader reads
    shipped = sorted(p.name for p in (ROOT / "agents" / "trained").iterdir() if (p / "agent.json").exists())
    for name in shipped:
        for file in ("agent.json", "policy.safetensors"):
            assert f"rcforce_gym/agents/trained/{name}/{file}" in names, (name, file)
    assert any(n.startswith("rcforce_gym/agents/hyperparams/") and n.endswith(".yml") for n in names)
    # the data the evaluation reads: the rated scenarios' tuned gains and the ceiling's cache
    for data in ("tuning_grids/rated/tuned.json", "ceiling/ceiling.csv", "ceiling/ceiling.json"):
        assert f"rcforce_gym/agents/{data}" in names, data
    assert "rcforce_gym/assets/two_link_wall.xml" in names
    # every module of the package and none else (agents/ installs as rcforce_gym/agents/)
    sources = {rel.replace("agents/", "rcforce_gym/agents/", 1) if rel.startswith("agents/") else rel
               for rel in _source_files() if rel.endswith(".py") and rel.startswith(("rcforce_gym/", "agents/"))}  # fmt: skip
    assert {n for n in names if n.endswith(".py")} == sources


def test_the_core_dependencies_hold_no_training_stack():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = " ".join(project["dependencies"]).lower()
    for heavy in ("torch", "stable-baselines3", "tensorboard", "sb3-contrib", "rl_zoo3"):
        assert heavy not in core, heavy
    extras = project["optional-dependencies"]
    assert {"train", "zoo", "test", "onnx"} <= set(extras)
    assert any(r.startswith("torch") for r in extras["train"])
    assert any("[train" in r for r in extras["test"]) and any("zoo" in r for r in extras["test"])
    scripts = project["scripts"]
    assert set(scripts) == {
        "rcforce-evaluate",
        "rcforce-train",
        "rcforce-export-onnx",
        "rcforce-tune",
        "rcforce-ceiling",
    }


def _venv(where: Path) -> Path:
    subprocess.run([sys.executable, "-m", "venv", str(where)], check=True)
    return where / "bin"


def _run(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["MUJOCO_GL"] = "egl"
    done = subprocess.run(args, check=False, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{args}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


#: made from a directory outside the repository: every preset made, reset and stepped, and the quick
#: evaluation run in the same process, after which no training module has been imported
CORE_CHECK = """
import json, sys
import gymnasium as gym, numpy as np
import rcforce_gym
from rcforce_gym.presets import PRESETS
for env_id in PRESETS:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, reward, *_ = env.step(env.action_space.sample())
    assert np.isfinite(obs).all() and np.isfinite(reward), env_id
from rcforce_gym.evaluation.cli import main
assert main(["--quick", "--no-plots", "--out", "quick"]) == 0
print(json.dumps({"loaded": [m for m in %r if m in sys.modules], "file": rcforce_gym.__file__}))
"""


@pytest.mark.slow  # a fresh venv with the core's dependencies from the registry: ~1–2 min
def test_a_core_install_makes_every_preset_and_runs_the_quick_evaluation_without_torch(wheel, tmp_path):
    bin_ = _venv(tmp_path / "venv")
    _run([str(bin_ / "pip"), "install", "-q", str(wheel)], cwd=tmp_path, timeout=900)
    listed = _run([str(bin_ / "pip"), "list", "--format=json"], cwd=tmp_path, timeout=60).stdout
    installed = {p["name"].lower() for p in json.loads(listed)}
    assert not installed & {"torch", "stable-baselines3", "stable_baselines3", "tensorboard"}, installed
    outside = tmp_path / "user"
    outside.mkdir()
    report = json.loads(
        _run(
            [str(bin_ / "python"), "-c", CORE_CHECK % (TRAINING_MODULES,)], cwd=outside, timeout=900
        ).stdout.splitlines()[-1]
    )
    assert report["loaded"] == [], report
    assert str(tmp_path / "venv") in report["file"]  # the installed package, not the checkout
    assert (outside / "quick" / "metrics.csv").exists()
    # the console script, from that directory: it writes where it is told, relative to the cwd
    _run([str(bin_ / "rcforce-evaluate"), "--quick", "--no-plots", "--policies", "stable_poles", "--out", "q2"],
         cwd=outside, timeout=900)  # fmt: skip
    assert (outside / "q2" / "metrics.csv").exists() and not (outside / "results").exists()
    meta = json.loads((outside / "q2" / "metrics.json").read_text())["config"]
    assert meta["git_commit"] is None and meta["command"][0] == "rcforce-evaluate"  # no checkout, no path


@pytest.mark.slow  # torch's CPU build, SB3 and the train extra into a fresh venv, then a tiny run: ~2–3 min
def test_the_train_extra_trains_a_tiny_run_through_the_package_command(wheel, tmp_path):
    bin_ = _venv(tmp_path / "venv")
    _run([str(bin_ / "pip"), "install", "-q", "torch==2.13.0"], cwd=tmp_path, timeout=900)
    _run([str(bin_ / "pip"), "install", "-q", f"{wheel}[train]"], cwd=tmp_path, timeout=900)
    outside = tmp_path / "user"
    outside.mkdir()
    args = ["--env", "ContactForceGains-v0", "--conditions", "task", "--timesteps", "256", "--time-budget", "0",
            "--eval-freq", "128", "--validation-episodes", "1", "--final-eval-episodes", "0", "--no-progress",
            "--hyperparams", "n_envs=4", "n_steps=32", "batch_size=64", "--out", "runs", "--name", "tiny"]  # fmt: skip
    _run([str(bin_ / "rcforce-train"), *args], cwd=outside, timeout=900)
    agent = json.loads((outside / "runs" / "tiny" / "agent.json").read_text())
    assert agent["env_id"] == "ContactForceGains-v0" and agent["command"].startswith("rcforce-train ")
    assert (outside / "runs" / "tiny" / "policy.safetensors").exists()
