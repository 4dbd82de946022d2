"""The edges a first-time user and a fuzzer hit: malformed arguments and actions, stepping past the end,
rendering and copying, reset options, reward scale, output folders and figures."""

import copy
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import rcforce_gym  # noqa: F401
from rcforce_gym.env import ContactForceEnv

ROOT = Path(__file__).resolve().parents[1]


# both ends of every randomize range are checked like the fixed arguments
@pytest.mark.parametrize(
    "randomize, names",
    [
        ({"wall_stiffness": (100.0, 1e9)}, ["randomize['wall_stiffness'] high", "(0, 100000] N/m"]),
        ({"force_target": (0.05, 0.08)}, ["contact_threshold", "force_target"]),
        ({"force_noise_std": (-1.0, 0.1)}, ["randomize['force_noise_std'] low"]),
        ({"sensor_delay": (0, 500)}, ["randomize['sensor_delay'] high"]),
    ],
)
def test_randomize_ranges_are_checked_at_both_ends(randomize, names):
    with pytest.raises(ValueError) as err:
        ContactForceEnv(randomize=randomize)
    for name in names:
        assert name in str(err.value)


# malformed randomize values raise ValueError naming the key
@pytest.mark.parametrize(
    "randomize, key",
    [
        ({"wall_position": 1.2}, "wall_position"),
        ({"wall_position": None}, "wall_position"),
        ({"wall_position": ("a", "b")}, "wall_position"),
        ({"start_offset": "0.05"}, "start_offset"),
        ({"wall_position": (1.2,)}, "wall_position"),
        ({"wall_position": (1.1, 1.2, 1.3)}, "wall_position"),
        ({"wall_position": (1.2, 1.1)}, "low <= high"),
        ({"task": "regulation"}, "task"),
    ],
)
def test_malformed_randomize_values_name_the_key(randomize, key):
    with pytest.raises(ValueError, match=re.escape(key)):
        ContactForceEnv(randomize=randomize)


# only real numbers and the documented types are taken
@pytest.mark.parametrize(
    "kwargs",
    [
        {"wall_stiffness": "150"},
        {"stiffness_estimate": True},
        {"task": ["regulation"]},
        {"force_target": np.array([20.0])},
        {"torque_limit": "100"},
    ],
)
def test_no_strings_bools_or_lists_for_numbers(kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        ContactForceEnv(**kwargs)


# an error that needs several arguments names the combination and the fix
@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"wall_stiffness": 1e-3}, ["wall_position + force_target / wall_stiffness", "stiffen"]),
        ({"force_limit": 10.0}, ["force_target (20 N) must be below force_limit (10 N)"]),
        ({"force_target": 1e-6}, ["contact_threshold (0.1 N) must be below force_target"]),
    ],
)
def test_combination_errors_name_the_combination(kwargs, words):
    with pytest.raises(ValueError) as err:
        ContactForceEnv(**kwargs)
    for w in words:
        assert w in str(err.value)


# actions that are not real numeric arrays are refused with what was given (see test_env too)
def test_action_messages_say_what_was_given():
    env = ContactForceEnv()
    env.reset(seed=0)
    for action in (None, "0.5", [10**400, 0]):
        with pytest.raises(ValueError, match="action") as err:
            env.step(action)
        assert repr(action)[:4] in str(err.value) or "shape" in str(err.value)


# a raw env refuses step/render before reset and after the end; MuJoCo never prints (test_env, test_physics)
def test_stepping_a_terminated_episode_raises_instead_of_feeding_nan(tmp_path, monkeypatch):
    from gymnasium.error import ResetNeeded

    monkeypatch.chdir(tmp_path)
    env = ContactForceEnv(action_mode="torque", torque_base="none", force_limit=1.0, force_target=0.5)
    env.reset(seed=0)
    done = False
    while not done:
        *_, te, tr, _ = env.step(np.array([1.0, 1.0]))
        done = te or tr
    with pytest.raises(ResetNeeded):
        env.step(np.zeros(2))
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


# a rendered env pickles and deep-copies (the renderer is dropped and made again on demand)
def test_rendered_env_deepcopies_without_noise(capfd):
    env = ContactForceEnv(render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    env.render()
    clone = copy.deepcopy(env)
    assert clone.render().shape == (48, 64, 3)
    assert "Exception ignored" not in capfd.readouterr().err
    env.close()
    clone.close()


# a randomize dict randomizes only the keys it names; a degenerate range is a fixed value
def test_randomize_dict_draws_only_its_keys():
    env = ContactForceEnv(randomize={"wall_position": (1.1, 1.2)}, wall_stiffness=300.0, force_noise_std=0.0)
    positions = set()
    for seed in range(5):
        _, info = env.reset(seed=seed)
        positions.add(info["wall_position"])
        assert info["wall_stiffness"] == 300.0 and info["force_target"] == 20.0
    assert len(positions) == 5
    _, info = ContactForceEnv(randomize={"force_noise_std": (10, 10)}, contact_threshold=0.1, force_limit=1e3).reset(
        seed=0
    )


# reset options override one episode's physical parameters, validated; unknown keys refused
def test_reset_options_override_the_episode():
    env = ContactForceEnv()
    _, info = env.reset(seed=0, options={"wall_stiffness": 300, "wall_position": 1.15, "force_target": 15})
    assert (info["wall_stiffness"], info["wall_position"], info["force_target"]) == (300.0, 1.15, 15.0)
    _, info = env.reset(seed=0)
    assert info["wall_stiffness"] == 150.0  # for that episode only
    before = env.core.now.tobytes()
    for bad, word in (
        ({"gravity": 1}, "unknown"),
        ({"wall_stiffness": -1}, "wall_stiffness"),
        ({"force_target": 150, "wall_stiffness": 50}, "wall_position + force_target"),
    ):
        with pytest.raises(ValueError, match=re.escape(word)):
            env.reset(options=bad)
    assert env.core.now.tobytes() == before


# dt is the control period × frame_skip and render_fps is 1/dt (test_env)
def test_dt_and_render_fps():
    env = gym.make("ContactForce-v0", frame_skip=20, control_frequency=500.0)
    assert env.unwrapped.dt == pytest.approx(0.04) and env.metadata["render_fps"] == 25


# render size, camera and depth as in Reacher-v5
def test_render_arguments():
    env = ContactForceEnv(
        render_mode="rgb_array",
        width=100,
        height=80,
        camera_id=-1,
        default_camera_config={"distance": 4.0, "lookat": np.array([0.8, 0.6, 0.0])},
    )
    env.reset(seed=0)
    assert env.render().shape == (80, 100, 3)
    env.close()
    with pytest.raises(ValueError, match="camera_name 'nope'"):
        ContactForceEnv(render_mode="rgb_array", camera_name="nope")
    with pytest.raises(ValueError, match="camera_id"):
        ContactForceEnv(render_mode="rgb_array", camera_id=5)
    with pytest.raises(ValueError, match="not both"):
        ContactForceEnv(camera_name="side_view", camera_id=0)


# the reward is per control step, the mean over a step's control steps (test_env checks its range)
def test_reward_scale_does_not_grow_with_frame_skip():
    returns = {}
    for frame_skip in (1, 100):
        env = ContactForceEnv(frame_skip=frame_skip)
        env.reset(seed=0)
        rewards, done = [], False
        while not done:
            _, r, te, tr, _ = env.step(np.zeros(2))
            rewards.append(r)
            done = te or tr
        assert max(rewards) <= 0.9
        returns[frame_skip] = np.mean(rewards)
    assert returns[100] == pytest.approx(returns[1], rel=0.05)


@pytest.mark.integration
# evaluate.py checks its output folder before running
def test_evaluate_refuses_an_unwritable_out():
    res = subprocess.run(
        [sys.executable, "evaluate.py", "--out", "/proc/x", "--quick"],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "--out /proc/x" in res.stderr and "Traceback" not in res.stderr


# the tuning command writes its grid into the repository, never into the working directory
def test_tuning_writes_to_the_checkouts_grids_and_needs_out_elsewhere(monkeypatch, capsys):
    from rcforce_gym.tuning import tune as tuning

    assert tuning.default_grid_path("hybrid") == ROOT / "agents" / "tuning_grids" / "hybrid.csv"
    monkeypatch.setattr(tuning, "checkout_root", lambda: None)  # as from an installed wheel
    assert tuning.default_grid_path("hybrid") is None
    with pytest.raises(SystemExit) as exit_info:
        tuning.main(["--policy", "hybrid"])
    assert exit_info.value.code == 2 and "--out is required outside a checkout" in capsys.readouterr().err


# saved records carry no absolute machine paths
def test_portable_policy_specs():
    from rcforce_gym.evaluation.cli import portable

    spec = portable({"name": "a", "kind": "learned", "params": {"path": str(ROOT / "agents/trained/x")}})
    assert spec["params"]["path"] == "agents/trained/x"
    assert portable({"params": {"path": "/somewhere/else/run_7"}})["params"]["path"] == "run_7"


# figures mark terminated episodes, name the sensitivity figure's policy and label fd
def test_figures_mark_terminations_and_label_lines(tmp_path, monkeypatch):
    from rcforce_gym.outputs import plots

    figures = {}
    monkeypatch.setattr(plots.common, "save", lambda fig, out, name: figures.setdefault(name, fig) and out / name)
    t = np.linspace(0, 2, 201)
    rec = {
        "time": t,
        "force": np.minimum(40 * t, 20),
        "force_desired": np.full(t.size, 20.0),
        "position": np.column_stack([1 + 0.1 * t, np.ones(t.size)]),
        "position_desired": np.tile([1.5, 0.886], (t.size, 1)),
        "terminated": True,
    }
    rows = [
        {"policy": "reaction_compensation", "scenario": s, "group": s, "record": rec}
        for s in ("regulation", "tracking")
    ]
    sens = [
        {
            "policy": "reaction_compensation",
            "scenario": "sensitivity_+10",
            "group": "sensitivity",
            "record": rec,
            "stiffness_estimate": 165.0,
            "contact_time_s": 0.1,
        }
    ]
    plots.plot_paths(rows, tmp_path)
    plots.plot_regulation_force(rows, tmp_path)
    plots.plot_sensitivity(rows + sens, tmp_path)
    labels = [t.get_text() for t in figures["path.png"].legends[0].get_texts()]  # the legend beside both panels
    assert any("terminated" in lab for lab in labels)
    assert any("fd = 20 N" in t.get_text() for t in figures["regulation_force.png"].legends[0].get_texts())
    assert "reaction compensation" in figures["sensitivity.png"].axes[0].get_title()
