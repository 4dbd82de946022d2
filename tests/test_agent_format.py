"""Agents as data: no file of an agent folder or zip runs code without the opt-in, the conversion
kept every weight, the numpy actor is SB3's within 1e-6, and evaluate.py needs neither torch nor SB3."""

import base64
import json
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import shipped_agents

from rcforce_gym.agents.agent_data import INCOMPLETE_FILE
from rcforce_gym.agents.learned import load_agent
from rcforce_gym.config import make_config

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = shipped_agents()  # every agent the repository ships, checked: an empty loop would test nothing
pytestmark = pytest.mark.integration


class Payload:
    """What a planted pickle does when it is unpickled: it touches a marker file (the test's proof)."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _plant_in_zip(src: Path, dst: Path, marker: Path, key: str) -> None:
    """A copy of an SB3 zip whose ``data`` entry ``key`` unpickles the payload (SB3's ``:serialized:``)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.namelist():
            content = zin.read(item)
            if item == "data":
                data = json.loads(content)
                data[key] = {":type:": "<class 'object'>",
                             ":serialized:": base64.b64encode(pickle.dumps(Payload(marker))).decode()}  # fmt: skip
                content = json.dumps(data).encode()
            zout.writestr(item, content)


@pytest.fixture
def agent_copy(tmp_path):
    folder = tmp_path / "agent"
    shutil.copytree(SHIPPED["ppo_gains_s0"], folder)
    return folder


@pytest.mark.parametrize("target", ["agent.json", "policy.safetensors", "normalization.json", "model.zip",
                                    "config.yml", "curve.csv", "vecnormalize.pkl", "best_vecnormalize.pkl"])  # fmt: skip
def test_a_payload_planted_in_any_file_of_an_agent_folder_runs_no_code(agent_copy, tmp_path, target):
    marker = tmp_path / "payload-ran"
    path = agent_copy / target
    payload = pickle.dumps(Payload(marker))
    if target == "model.zip":
        _plant_in_zip(SHIPPED["ppo_gains_s0"] / "model.zip", path, marker, "lr_schedule")
    else:  # in front of the file's real bytes (or as the file, where the format has none)
        path.write_bytes(payload + (path.read_bytes() if path.exists() else b""))
    try:
        load_agent(agent_copy)
    except (ValueError, FileNotFoundError):
        pass  # a corrupted data file is an error, never code
    assert not marker.exists(), f"loading ran code planted in {target}"


@pytest.mark.parametrize("key", ["lr_schedule", "clip_range", "observation_space", "policy_class", "never_written"])
def test_a_planted_sb3_zip_runs_nothing_without_the_opt_in(tmp_path, key):
    marker = tmp_path / "payload-ran"
    zip_path = tmp_path / "model.zip"
    _plant_in_zip(SHIPPED["ppo_gains_s0"] / "model.zip", zip_path, marker, key)
    with pytest.raises(ValueError, match="trust_pickle"):
        load_agent(zip_path)
    # weights only, from a given architecture: set_parameters reads the .pth files alone
    shipped = load_agent(SHIPPED["ppo_gains_s0"])
    agent = load_agent(zip_path, env_kwargs=shipped.env_kwargs(), architecture=shipped.actor.architecture, algo="ppo")
    assert not marker.exists()
    obs = np.random.default_rng(0).normal(0.0, 1.0, (8, 28)).astype(np.float32)
    assert np.array_equal(agent.actor(obs), shipped.actor(obs))  # the zip's weights are the folder's
    with pytest.raises(ValueError, match="trust_pickle"):  # evaluate.py refuses it too, before it runs anything
        from rcforce_gym.policies.specs import learned_spec

        learned_spec(zip_path)
    assert not marker.exists()


def test_every_shipped_agent_converted_without_losing_a_weight_and_acts_as_sb3_within_1e_6():
    """The data format's actor equals the SB3 zip's weights bit for bit (loaded weights only), and the numpy
    forward pass gives SB3's deterministic predict within 1e-6 on the observations of an evaluation episode."""
    import gymnasium as gym

    from rcforce_gym.agents import sb3_models
    from rcforce_gym.running.rollout import run_episode

    for name, folder in SHIPPED.items():
        agent = load_agent(folder)
        model = sb3_models.build_model("ppo", agent.actor.architecture, agent.env_id, agent.env_kwargs(), 1)
        model.set_parameters(str(folder / "model.zip"), exact_match=True, device="cpu")
        actor, _ = sb3_models.actor_of(model)
        ours, sb3s = agent.actor.weights(), actor.weights()
        assert list(ours) == list(sb3s), name  # the same layers, in order
        # exact: the same stored weights, loaded twice (no arithmetic between)
        assert all(np.array_equal(a, b) for a, b in zip(sb3s.values(), ours.values(), strict=True)), name
        env = gym.make(agent.env_id, **{k: v for k, v in agent.env_kwargs().items()})
        seen = []

        class Recorder:  # the agent, recording what it is asked
            def __init__(self, agent, seen):
                self.agent, self.seen = agent, seen

            def predict(self, obs, state=None, episode_start=None, deterministic=True):
                self.seen.append(np.asarray(obs, dtype=np.float32))
                return self.agent.predict(obs, state, episode_start, deterministic)

        run_episode(env, Recorder(agent, seen), seed=1_000_000)
        obs = np.stack(seen[::5])
        normalized = agent.normalizer.normalize(obs).astype(np.float32)
        expected, _ = model.predict(normalized, deterministic=True)
        assert np.abs(agent.predict(obs)[0] - expected).max() < 1e-6, name
        make_config(**agent.env_kwargs())  # a valid interface


def test_evaluate_imports_neither_torch_nor_sb3():
    code = (
        "import sys; import rcforce_gym.evaluation.cli\n"
        "from rcforce_gym.policies.specs import learned_spec, shipped_agent_dirs\n"
        "from rcforce_gym.running.runner import run_benchmark\n"
        "from rcforce_gym.protocol.scenarios import Scenario\n"
        "specs = [learned_spec(p) for p in shipped_agent_dirs()]\n"
        "run_benchmark(specs[:2], [Scenario('regulation', 'regulation', {'task': 'regulation'}, (0,))], progress=False)\n"
        "bad = [m for m in ('torch', 'stable_baselines3') if m in sys.modules]\n"
        "assert not bad, bad\n"
    )
    res = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, check=False, capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr[-2000:]


def test_an_incomplete_or_mismatched_folder_is_refused_with_a_message(agent_copy):
    (agent_copy / INCOMPLETE_FILE).write_text("")
    with pytest.raises(ValueError, match="unfinished run"):
        load_agent(agent_copy)
    (agent_copy / INCOMPLETE_FILE).unlink()
    meta = json.loads((agent_copy / "agent.json").read_text())
    for broken, message in (
        ([1, 2], "JSON object"),
        ({**meta, "format": "sb3"}, "format"),
        ({**meta, "env_id": "ContactForceTorque-v0", "env_kwargs": {}}, "2 actions"),  # a gains actor, torque id
        ({**meta, "env_kwargs": {**meta["env_kwargs"], "observe_loop": False}}, "inputs"),
        ({**meta, "policy": {**meta["policy"], "weights": "../../elsewhere.safetensors"}}, "file name inside"),
        ({k: v for k, v in meta.items() if k != "policy"}, "lacks 'policy'"),
    ):
        (agent_copy / "agent.json").write_text(json.dumps(broken))
        with pytest.raises(ValueError, match=message):
            load_agent(agent_copy)
