"""The ONNX export: on every step of an episode of every shipped agent, onnxruntime's action is the
numpy actor's within 1e-5; the frame stack, the relu and tanh actors and a base law's correction as
documented; the metadata round-trips; the command's errors name their argument."""

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from conftest import shipped_agents

import rcforce_gym  # noqa: F401  (registers the ids)
from rcforce_gym.agents import onnx_export
from rcforce_gym.agents.agent_data import Architecture, LearnedPolicy, MlpActor
from rcforce_gym.agents.learned import load_agent
from rcforce_gym.observation import observation_names
from rcforce_gym.presets import ADAPTIVE_ID, preset
from rcforce_gym.running.rollout import run_episode

onnx = pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = shipped_agents()  # every agent the repository ships, checked: else every case would skip
TOLERANCE = 1e-5


class _RecordingActor:
    """The agent's actor, keeping what it was given (the normalized, stacked rows) and what it gave."""

    def __init__(self, actor: MlpActor):
        self.actor, self.inputs, self.outputs = actor, [], []

    def __call__(self, obs):
        out = self.actor(obs)
        self.inputs.append(obs.copy())
        self.outputs.append(out.copy())
        return out


class _Recording:
    """A learned policy whose actor is recorded, and the raw observations it was given."""

    def __init__(self, agent: LearnedPolicy):
        self.actor = _RecordingActor(agent.actor)
        self.policy = LearnedPolicy(self.actor, agent.normalizer, agent.env_kwargs(), agent.name, agent.frame_stack,
                                    agent.env_id, agent.algo, agent.base)  # fmt: skip
        self.raw, self.starts = [], []

    def reset(self):
        self.policy.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.raw.append(np.asarray(observation, dtype=np.float32).copy())
        self.starts.append(bool(np.asarray(episode_start).reshape(-1)[0]) if episode_start is not None else False)
        return self.policy.predict(observation, state, episode_start, deterministic)


def _caller_stack(raw: np.ndarray, starts: list[bool], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The graph's inputs as docs/training.md tells a caller to build them: each step's last k raw
    observations concatenated, oldest first, and which of them belong to the step's episode."""
    stacks, valid, episode = [], [], []
    for obs, start in zip(raw, starts):
        episode = [obs] if start else [*episode, obs]
        frames = episode[-k:]
        pad = k - len(frames)
        stacks.append(np.concatenate([np.zeros_like(obs)] * pad + frames))
        valid.append([False] * pad + [True] * len(frames))
    return np.array(stacks, dtype=np.float32), np.array(valid, dtype=bool)


def _onnx_actions(model, raw: np.ndarray, starts: list[bool], k: int) -> np.ndarray:
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    stacks, valid = _caller_stack(raw, starts, k)
    feed = {"observation": stacks, **({"frame_valid": valid} if k > 1 else {})}
    return session.run(["action"], feed)[0]  # every step in one batch: the batch dimension is dynamic


def _episode(agent: LearnedPolicy, seed: int = 0) -> _Recording:
    """One regulation episode of ``agent`` in its own interface, recorded."""
    rec = _Recording(agent)
    env = gym.make(agent.env_id, **agent.env_kwargs())
    try:
        run_episode(env, rec, seed)
    finally:
        env.close()
    return rec


def _max_difference(agent: LearnedPolicy, rec: _Recording, model) -> float:
    expected = np.concatenate(rec.actor.outputs)
    got = _onnx_actions(model, np.array(rec.raw), rec.starts, agent.frame_stack)
    assert got.dtype == np.float32 and got.shape == expected.shape
    return float(np.abs(got - expected).max())


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_onnx_gives_the_numpy_actors_action_on_every_step_of_an_episode(name, tmp_path):
    agent = load_agent(SHIPPED[name])
    path = onnx_export.export_onnx(SHIPPED[name], tmp_path / f"{name}.onnx")
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    rec = _episode(agent)
    assert len(rec.raw) >= 200 and len(rec.actor.outputs) == len(rec.raw), name  # a whole episode, every step
    # the actions vary over the episode: no constant to agree on
    assert np.ptp(np.concatenate(rec.actor.outputs), axis=0).max() > 1e-2, name
    assert _max_difference(agent, rec, model) <= TOLERANCE, name


def _synthetic(activation: str, output: str, frame_stack: int, normalized: bool = True, base=None) -> LearnedPolicy:
    """A random actor on the gains agents' statistics (SAC's and TD3's relu and tanh actors, a frame
    stack, a base law: none of which ships), on their interface or, with a base law, the adaptive
    anchor's (the law's own, of the same 28 observation entries)."""
    shipped = load_agent(SHIPPED["ppo_gains_s0"])
    env_id = shipped.env_id if base is None else ADAPTIVE_ID
    env_kwargs = shipped.env_kwargs() if base is None else preset(ADAPTIVE_ID).interface()
    n_obs, act_dim = shipped.actor.architecture.obs_dim, shipped.actor.architecture.act_dim
    arch = Architecture(n_obs * frame_stack, act_dim, (32, 16), activation, output)
    rng = np.random.default_rng(7)
    weights = {}
    for k, (n_out, n_in) in enumerate(arch.layer_shapes()):
        weights[f"layer{k}.weight"] = (rng.normal(size=(n_out, n_in)) * 1.5 / np.sqrt(n_in)).astype(np.float32)
        weights[f"layer{k}.bias"] = (rng.normal(size=n_out) * 0.1).astype(np.float32)
    return LearnedPolicy(MlpActor(arch, weights), shipped.normalizer if normalized else None, env_kwargs,
                         f"synthetic_{activation}_{output}", frame_stack, env_id, "sac", base)  # fmt: skip


@pytest.fixture(scope="module")
def gains_episode():
    """The raw observations of two episodes of the shipped gains agent (the second from its own reset)."""
    rec0, rec1 = _episode(load_agent(SHIPPED["ppo_gains_s0"]), 0), _episode(load_agent(SHIPPED["ppo_gains_s0"]), 1)
    return np.array(rec0.raw[:150] + rec1.raw[:150])


@pytest.mark.parametrize(("activation", "output", "frame_stack", "normalized"),
                         [("relu", "tanh", 1, True), ("tanh", "tanh", 3, True), ("relu", "clip", 4, False),
                          ("tanh", "clip", 2, True)])  # fmt: skip
def test_onnx_stacks_and_maps_as_the_learned_policy_does(gains_episode, activation, output, frame_stack, normalized):
    agent = _synthetic(activation, output, frame_stack, normalized)
    rec = _Recording(agent)
    state = None
    for t, obs in enumerate(gains_episode):  # two episodes through predict's state, as the rollout does
        _, state = rec.predict(obs, state, np.array([t in (0, 150)]))
    model = onnx_export.build_model(agent)
    assert [i.name for i in model.graph.input] == ["observation", *(["frame_valid"] if frame_stack > 1 else [])]
    assert _max_difference(agent, rec, model) <= TOLERANCE
    # the frames before an episode's first are the zeros VecFrameStack puts after the normalization
    if frame_stack > 1:
        assert not rec.actor.inputs[150][0, : -(agent.actor.architecture.obs_dim // frame_stack)].any()


def test_metadata_round_trips_and_a_correction_agent_exports_its_network_only(tmp_path, gains_episode):
    shipped = load_agent(SHIPPED["ppo_memory_s0"])
    props = {
        p.key: p.value for p in onnx.load(str(onnx_export.export_onnx(shipped, tmp_path / "m.onnx"))).metadata_props
    }
    kwargs = json.loads(props["env_kwargs"])
    assert props["format"] == onnx_export.FORMAT and props["name"] == "ppo_memory_s0"
    assert props["env_id"] == "ContactForceMemory-v0" and kwargs == shipped.env_kwargs()
    assert props["frame_stack"] == "1" and json.loads(props["base"]) is None and props["action_mode"] == "torque"
    assert json.loads(props["observation_names"]) == list(observation_names(True, 10))
    assert len(json.loads(props["observation_names"])) == 88

    corrected = _synthetic("tanh", "clip", 2, base=("adaptive_poles", 0.5))
    model = onnx_export.build_model(corrected)
    props = {p.key: p.value for p in model.metadata_props}
    assert json.loads(props["base"]) == {"policy": "adaptive_poles", "scale": 0.5} and props["frame_stack"] == "2"
    assert "adaptive_poles" in model.doc_string
    rec = _Recording(corrected)
    state = None
    for t, obs in enumerate(gains_episode[:50]):
        action, state = rec.predict(obs, state, np.array([t == 0]))
    graph = _onnx_actions(model, np.array(rec.raw), rec.starts, 2)
    assert np.abs(graph - np.concatenate(rec.actor.outputs)).max() <= TOLERANCE  # the network's correction
    assert np.abs(graph[-1] - action).max() > 1e-3  # not the agent's action: the law is outside the graph


def test_the_docs_snippet_runs_and_acts_as_the_agent(tmp_path, monkeypatch):
    text = (ROOT / "docs" / "training.md").read_text()
    section = text[text.index("## Exporting an agent to ONNX") :]
    snippet = section[section.index("```python\n") + 10 : section.index("```\n\n", section.index("```python"))]
    assert len([line for line in snippet.splitlines() if line.strip()]) == 6, snippet  # short enough to read
    onnx_export.export_onnx(SHIPPED["ppo_gains_s0"], tmp_path / "ppo_gains_s0.onnx")
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(snippet, scope)  # noqa: S102  (the documentation's own snippet)
    expected, _ = load_agent(SHIPPED["ppo_gains_s0"]).predict(scope["obs"])
    assert np.abs(scope["action"] - expected).max() <= TOLERANCE
    scope["env"].step(scope["action"])
    scope["env"].close()


def test_the_command_exports_by_name_and_every_shipped_agent(tmp_path, capsys):
    assert onnx_export.main(["ppo_torque_s0", "--out", str(tmp_path / "one" / "t.onnx")]) == 0
    assert onnx.load(str(tmp_path / "one" / "t.onnx")).graph.input[0].name == "observation"
    assert onnx_export.main(["--all", "--out", str(tmp_path / "all")]) == 0
    assert sorted(p.stem for p in (tmp_path / "all").glob("*.onnx")) == sorted(SHIPPED)
    assert not list(tmp_path.rglob("*.partial*"))
    # a folder not made yet, named with a trailing separator, gets NAME.onnx in it (not a file of its name)
    assert onnx_export.main(["ppo_torque_s0", "--out", str(tmp_path / "new") + "/"]) == 0
    assert (tmp_path / "new" / "ppo_torque_s0.onnx").is_file()


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["no_such_agent", "--out", "x.onnx"], "'no_such_agent'"),
        (["ppo_gains_s0", "--out", "/proc/nowhere/x.onnx"], "--out"),
        (["ppo_gains_s0", "--out", "x.onnx", "--opset", "5"], "--opset"),
        (["ppo_gains_s0", "--all", "--out", "x"], "AGENT"),
    ],
)
def test_the_commands_errors_exit_2_with_one_line_naming_the_argument(argv, named, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        onnx_export.main(argv)
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert exit_.value.code == 2 and len(errors) == 1 and named in errors[0], errors
    assert not list(tmp_path.iterdir())


def test_the_module_imports_without_onnx_and_the_command_says_what_to_install(tmp_path):
    # an import of onnx fails there, as where it is not installed
    code = ("import sys; sys.modules['onnx'] = None; import rcforce_gym.agents.onnx_export as m; "
            "sys.exit(m.main(['ppo_gains_s0', '--out', 'x.onnx']))")  # fmt: skip
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         check=False)  # fmt: skip
    assert res.returncode == 2 and 'pip install "rcforce_gym[onnx]"' in res.stderr and "Traceback" not in res.stderr
    assert not list(tmp_path.iterdir())


def test_python_m_runs_the_command(tmp_path):
    res = subprocess.run([sys.executable, "-m", "rcforce_gym.agents.onnx_export", "no_such_agent", "--out", "x.onnx"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
    assert res.returncode == 2 and "no_such_agent" in res.stderr and "Traceback" not in res.stderr, res.stderr
