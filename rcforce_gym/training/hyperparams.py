"""A training run's hyperparameters: the YAML's (rl-baselines3-zoo's layout), what each may be, and the
initial action they may set (:func:`load_hyperparams`, :func:`check_hyperparams`, :func:`initial_action`)."""

from __future__ import annotations

import copy
import math
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rcforce_gym.agents.agent_data import BASE_POLICIES
from rcforce_gym.presets import Preset, preset

#: keys of a hyperparameter block that are not arguments of the SB3 algorithm
NON_ALGO_KEYS = (
    "n_timesteps",
    "policy",
    "normalize",
    "n_envs",
    "env_kwargs",
    "noise_type",
    "noise_std",
    "initial_action",
    "frame_stack",
    "conditions",
    "base_policy",
    "base_scale",
    "privileged_critic",
)
#: the YAML block of train.py's own options, which rl_zoo3 (it reads the env id's block) ignores
TRAIN_PY_BLOCK = "train_py"


def _hyperparams_path(algo: str, env: Preset) -> Path:
    """``agents/hyperparams/{algo}_{name}.yml`` of the preset (rl-baselines3-zoo layout, keyed by the id)."""
    return Path(str(resources.files("rcforce_gym.agents") / "hyperparams" / f"{algo}_{env.name}.yml"))


def load_hyperparams(algo: str, env: Preset | str) -> dict[str, Any]:
    """The YAML's ``default`` block updated by the preset's block (``env``: the preset or its id), then by its
    ``train_py`` block (train.py's own options: ``initial_action``, ``condition_env_kwargs``)."""
    env = env if isinstance(env, Preset) else preset(env)
    path = _hyperparams_path(algo, env)
    if not path.exists():
        raise FileNotFoundError(f"no hyperparameter file {path} for algo={algo!r}, env_id={env.id!r}")
    data = yaml.safe_load(path.read_text())
    merged = copy.deepcopy(data.get("default", {}))
    merged.update(copy.deepcopy(data.get(env.id, {})))
    merged.update(copy.deepcopy(data.get(TRAIN_PY_BLOCK, {})))
    return merged


def check_initial_action(action, n_actions: int) -> np.ndarray:
    """``action`` as an (n_actions,) array of finite values in [−1, 1], or ValueError saying what was given."""
    try:
        a = np.asarray(action, dtype=float) if isinstance(action, (list, tuple, np.ndarray)) else np.array(np.nan)
    except (TypeError, ValueError):
        a = np.array(np.nan)
    if a.shape != (n_actions,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > 1):
        raise ValueError(f"initial_action must be {n_actions} numbers in [-1, 1], got {action!r}")
    return a


def _int(low: int):
    return (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= low), f"an integer >= {low}"


def _real(low: float, high: float = math.inf, low_open: bool = True):
    def ok(v) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        return (v > low if low_open else v >= low) and v <= high

    return ok, f"a finite number in {'(' if low_open else '['}{low:g}, {high:g}]"


def _net_arch(v) -> bool:
    widths = lambda x: isinstance(x, list) and all(isinstance(w, int) and not isinstance(w, bool) and w > 0 for w in x)
    return widths(v) or (isinstance(v, dict) and set(v) <= {"pi", "vf", "qf"} and all(widths(x) for x in v.values()))


def _policy_kwargs(v) -> bool:
    if not isinstance(v, dict) or not set(v) <= {"net_arch", "log_std_init", "ortho_init"}:
        return False
    return (_net_arch(v.get("net_arch", [64, 64])) and _real(-math.inf)[0](v.get("log_std_init", 0.0))
            and isinstance(v.get("ortho_init", True), bool))  # fmt: skip


#: what each hyperparameter a YAML or --hyperparams may set must be (rl-baselines3-zoo's keys)
HYPERPARAMETERS: dict[str, tuple] = {
    "policy": (lambda v: v == "MlpPolicy", "'MlpPolicy'"),
    "normalize": (lambda v: isinstance(v, bool), "true or false"),
    "n_timesteps": _int(1),
    "n_envs": _int(1),
    "frame_stack": _int(1),
    "n_steps": _int(2),
    "batch_size": _int(2),
    "n_epochs": _int(1),
    "buffer_size": _int(1),
    "learning_starts": _int(0),
    "train_freq": _int(1),
    "gradient_steps": _int(1),
    "policy_delay": _int(1),
    "learning_rate": _real(0.0),
    "gamma": _real(0.0, 1.0),
    "gae_lambda": _real(0.0, 1.0),
    "tau": _real(0.0, 1.0),
    "clip_range": _real(0.0),
    "max_grad_norm": _real(0.0),
    "vf_coef": _real(0.0, low_open=False),
    "target_policy_noise": _real(0.0, low_open=False),
    "target_noise_clip": _real(0.0, low_open=False),
    "ent_coef": (
        lambda v: _real(0.0, low_open=False)[0](v) or (isinstance(v, str) and v.startswith("auto")),
        "a number >= 0 or 'auto'",
    ),
    "noise_type": (lambda v: v == "normal", "'normal'"),
    "noise_std": _real(0.0, low_open=False),
    "policy_kwargs": (_policy_kwargs, "a dict of net_arch (widths, or pi/vf/qf widths), log_std_init, ortho_init"),
    "initial_action": (lambda v: True, "checked against the action space"),
    "base_policy": (lambda v: v in BASE_POLICIES, f"one of {sorted(BASE_POLICIES)}"),
    "base_scale": _real(0.0, 1.0),
    "privileged_critic": (lambda v: isinstance(v, bool), "true or false (PPO's critic told the episode's draws)"),
}
#: the algorithms' own arguments among them (the rest are train.py's or rl_zoo3's)
ALGORITHM_ARGUMENTS = {
    "ppo": {"learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef",
            "vf_coef", "max_grad_norm", "policy_kwargs"},
    "sac": {"learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
            "gradient_steps", "ent_coef", "policy_kwargs"},
    "td3": {"learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
            "gradient_steps", "policy_delay", "target_policy_noise", "target_noise_clip", "policy_kwargs"},
}  # fmt: skip


def check_hyperparams(algo: str, hp: dict[str, Any]) -> None:
    """ValueError naming the first hyperparameter that is not one of ``algo``'s or train.py's, or not valid."""
    own = set(NON_ALGO_KEYS) | {"condition_env_kwargs"}
    for key, value in hp.items():
        if key not in ALGORITHM_ARGUMENTS[algo] and key not in own:
            valid = sorted(ALGORITHM_ARGUMENTS[algo] | set(NON_ALGO_KEYS))
            raise ValueError(
                f"hyperparameter {key!r} is not one of {algo}'s nor train.py's (valid: {', '.join(valid)})"
            )
        if key == "condition_env_kwargs":
            continue
        ok, what = HYPERPARAMETERS[key]
        if not ok(value):
            raise ValueError(f"hyperparameter {key} must be {what}, got {value!r}")


def initial_action(algo: str, hp: dict[str, Any], n_actions: int) -> tuple[float, ...] | None:
    """The YAML's ``initial_action`` (PPO's only), checked against the action space."""
    initial = hp.get("initial_action")
    if initial is None:
        return None
    if algo != "ppo":
        raise ValueError(f"initial_action (the YAML's train_py block) needs PPO's Gaussian actor, not {algo}")
    return tuple(float(a) for a in check_initial_action(initial, n_actions))
