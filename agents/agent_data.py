"""A learned agent as data: the actor, its observation statistics and frame stack, the numpy policy
that runs them, and the writer of an agent folder (:func:`save_agent`).

What both the loader (:mod:`rcforce_gym.agents.learned`) and the SB3 bridge
(:mod:`rcforce_gym.agents.sb3_models`) build on.  It imports neither of them, so the bridge depends on
this module alone and the loader imports the bridge only to open an SB3 zip (no import cycle); it
imports no torch and no SB3.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import save_file

from rcforce_gym.config import make_config
from rcforce_gym.observation import observation_names
from rcforce_gym.presets import DEFAULT_ID, preset

from .base import Policy

ALGORITHMS = ("sac", "td3", "ppo")
FORMAT = "rcforce_gym.agent/1"
AGENT_FILE = "agent.json"
WEIGHTS_FILE, STATS_FILE, SB3_FILE = "policy.safetensors", "normalization.json", "model.zip"
#: a run's last weights, beside the best checkpoint that the folder ships as its policy
FINAL_WEIGHTS_FILE, FINAL_STATS_FILE, FINAL_SB3_FILE = "final_policy.safetensors", "final_normalization.json", "final_model.zip"  # fmt: skip
#: written first into a run folder and removed last: a folder that has it was never finished
INCOMPLETE_FILE = "INCOMPLETE"
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}
#: how the actor's last layer becomes an action in [−1, 1]: clipped (PPO's Gaussian mean), or
#: squashed by tanh (SAC's mean, TD3's actor) and mapped back onto the box as SB3 does
OUTPUTS = ("clip", "tanh")


def check_frame_stack(frame_stack) -> int:
    """``frame_stack`` as a positive int, or ValueError naming it."""
    if isinstance(frame_stack, bool) or not isinstance(frame_stack, (int, np.integer)) or frame_stack < 1:
        raise ValueError(f"frame_stack must be an integer >= 1 (observations stacked; 1 for none), got {frame_stack!r}")
    return int(frame_stack)


@dataclass(frozen=True)
class Architecture:
    """The deterministic actor: an MLP from the (stacked, normalized) observation to the action.

    Attributes:
        obs_dim: inputs (the observation's length times the frame stack).
        act_dim: outputs.
        net_arch: hidden widths.
        activation: "tanh" (PPO's default) or "relu" (SAC's, TD3's).
        output: "clip" or "tanh" (:data:`OUTPUTS`).
    """

    obs_dim: int
    act_dim: int
    net_arch: tuple[int, ...]
    activation: str
    output: str

    def __post_init__(self):
        for name in ("obs_dim", "act_dim"):
            if not _positive_int(getattr(self, name)):
                raise ValueError(f"architecture {name} must be a positive integer, got {getattr(self, name)!r}")
        if not all(_positive_int(w) for w in self.net_arch):
            raise ValueError(f"architecture net_arch must be positive integers, got {list(self.net_arch)!r}")
        if self.activation not in ACTIVATIONS or self.output not in OUTPUTS:
            raise ValueError(f"architecture activation must be one of {list(ACTIVATIONS)} and output one of "
                             f"{list(OUTPUTS)}, got {self.activation!r}, {self.output!r}")  # fmt: skip

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Architecture:
        return cls(data["obs_dim"], data["act_dim"], tuple(data["net_arch"]), data["activation"], data["output"])

    def to_json(self) -> dict[str, Any]:
        return {"obs_dim": self.obs_dim, "act_dim": self.act_dim, "net_arch": list(self.net_arch),
                "activation": self.activation, "output": self.output}  # fmt: skip

    def layer_shapes(self) -> list[tuple[int, int]]:
        """(out, in) of each linear layer, the last one the action's."""
        widths = [self.obs_dim, *self.net_arch, self.act_dim]
        return list(zip(widths[1:], widths[:-1]))


def _positive_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool) and v > 0


@dataclass(frozen=True)
class ObservationNormalizer:
    """SB3's ``VecNormalize`` observation transform with frozen statistics:
    clip((obs − mean) / √(var + ε), −clip, clip), in float64 as SB3 computes it."""

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip: float
    epsilon: float

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        return np.clip((obs - self.mean) / np.sqrt(self.var + self.epsilon), -self.clip, self.clip)

    @classmethod
    def from_json(cls, data: dict[str, Any], where: str) -> ObservationNormalizer:
        try:
            mean, var = np.array(data["mean"], dtype=np.float64), np.array(data["var"], dtype=np.float64)
            count, clip, eps = float(data["count"]), float(data["clip"]), float(data["epsilon"])
        except (KeyError, TypeError, ValueError) as err:
            raise ValueError(
                f"{where}: observation statistics need mean, var, count, clip and epsilon ({err})"
            ) from None
        if mean.ndim != 1 or mean.shape != var.shape or not (np.isfinite(mean).all() and np.isfinite(var).all()):
            raise ValueError(f"{where}: mean and var must be finite vectors of one length")
        if (var < 0).any() or not (clip > 0 and eps >= 0 and math.isfinite(clip)):
            raise ValueError(f"{where}: var must be >= 0, clip > 0 and epsilon >= 0")
        return cls(mean, var, count, clip, eps)

    def to_json(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "var": self.var.tolist(), "count": self.count, "clip": self.clip,
                "epsilon": self.epsilon}  # fmt: skip


class MlpActor:
    """The forward pass of :class:`Architecture` with its weights (float32, as trained)."""

    def __init__(self, architecture: Architecture, weights: dict[str, np.ndarray], where: str = "weights"):
        self.architecture = architecture
        self.layers = []
        for k, (n_out, n_in) in enumerate(architecture.layer_shapes()):
            w, b = weights.get(f"layer{k}.weight"), weights.get(f"layer{k}.bias")
            if w is None or b is None or w.shape != (n_out, n_in) or b.shape != (n_out,):
                got = None if w is None or b is None else (w.shape, b.shape)
                raise ValueError(f"{where}: layer {k} must be a ({n_out}, {n_in}) weight and a ({n_out},) bias "
                                 f"for the recorded architecture, got {got}")  # fmt: skip
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise ValueError(f"{where}: layer {k} holds non-finite weights")
            self.layers.append((np.ascontiguousarray(w.T, dtype=np.float32), b.astype(np.float32)))
        extra = sorted(set(weights) - {f"layer{k}.{p}" for k in range(len(self.layers)) for p in ("weight", "bias")})
        if extra:
            raise ValueError(f"{where}: tensors {extra} are not part of the recorded architecture")
        self._activation = ACTIVATIONS[architecture.activation]
        self._layers64 = [(w.astype(np.float64), b.astype(np.float64)) for w, b in self.layers]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions in [−1, 1] (N, act_dim) for float32 observations (N, obs_dim).

        Each layer accumulates in float64 and rounds to float32, as trained: a row's action then
        does not depend on the other rows of the batch (float32 BLAS kernels sum in an order that
        varies with the batch's size)."""
        h = obs
        for w, b in self._layers64[:-1]:
            h = self._activation((h @ w + b).astype(np.float32))
        w, b = self._layers64[-1]
        out = (h @ w + b).astype(np.float32)
        if self.architecture.output == "tanh":  # squashed, then SB3's unscale_action onto [-1, 1]
            return -1.0 + 0.5 * (np.tanh(out) + 1.0) * 2.0
        return np.clip(out, -1.0, 1.0)

    def weights(self) -> dict[str, np.ndarray]:
        return {name: arr for k, (w, b) in enumerate(self.layers) for name, arr in
                ((f"layer{k}.weight", np.ascontiguousarray(w.T)), (f"layer{k}.bias", b))}  # fmt: skip


class LearnedPolicy(Policy):
    """A trained actor with the observation normalization and frame stack it was trained with.

    Args:
        actor: the deterministic actor (:class:`MlpActor`).
        normalizer: the observation statistics, or None.
        env_kwargs: the interface arguments the agent acts in (action mode, frame skip, ...).
        name: label in tables and plots.
        frame_stack: observations the actor sees at once (SB3's ``VecFrameStack`` over the
            normalized observation, oldest first, zeros before the episode's first); 1 for none.
            The history travels in ``predict``'s ``state``: pass back the state it returns, and
            ``episode_start`` True where an episode begins (a ``state`` of None starts every row).
        env_id: the registered id of its interface (``env_kwargs`` adds to that id's arguments).
        algo: the algorithm that trained it ("ppo", "sac", "td3").
        base: None, or (name, scale): the agent corrects an analytic law of :data:`BASE_POLICIES`, its
            action clip(a_law + scale · a_actor, −1, 1), a_law the law's action on the raw observation
            (residual policy learning); the law runs in this object, built on the agent's interface.
    """

    def __init__(self, actor: MlpActor, normalizer: ObservationNormalizer | None = None,
                 env_kwargs: dict[str, Any] | None = None, name: str = "learned", frame_stack: int = 1,
                 env_id: str = DEFAULT_ID, algo: str = "ppo", base: tuple[str, float] | None = None):  # fmt: skip
        self.actor = actor
        self.normalizer = normalizer
        self.env_id = preset(env_id).id
        self._env_kwargs = dict(env_kwargs or {})
        self.action_mode = self._env_kwargs.get("action_mode", "residual")
        self.name = name
        self.frame_stack = check_frame_stack(frame_stack)
        self.algo = algo
        self.base = check_base(base)
        self._law = None if self.base is None else base_law(self.base[0], {**preset(self.env_id).kwargs,
                                                                             **self._env_kwargs})  # fmt: skip

    def relabelled(self, name: str) -> LearnedPolicy:
        """The same agent under another label (one actor, no copy)."""
        return LearnedPolicy(self.actor, self.normalizer, self._env_kwargs, name, self.frame_stack, self.env_id,
                             self.algo, self.base)  # fmt: skip

    def reset(self) -> None:
        if self._law is not None:
            self._law.reset()

    def _stack(self, obs: np.ndarray, state, episode_start) -> np.ndarray:
        """The stacked observations (as ``VecFrameStack`` builds them) of one or a batch of envs."""
        rows = obs.reshape(-1, obs.shape[-1])
        width = rows.shape[1] * self.frame_stack
        if not (isinstance(state, np.ndarray) and state.shape == (len(rows), width)):
            stack = np.zeros((len(rows), width), dtype=np.float32)
        else:
            stack = np.roll(state, -rows.shape[1], axis=1)
            if episode_start is not None:
                stack[np.asarray(episode_start, dtype=bool).reshape(-1)] = 0.0
        stack[:, -rows.shape[1] :] = rows
        return stack

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self._law is None:
            return self._predict(observation, state, episode_start)
        law, _ = self._law.predict(observation, episode_start=episode_start)
        correction, state = self._predict(observation, state, episode_start)
        return np.clip(law + self.base[1] * correction, -1.0, 1.0).astype(np.float32), state

    def _predict(self, observation, state, episode_start):
        obs = np.asarray(observation, dtype=np.float32)
        if self.normalizer is not None:
            obs = self.normalizer.normalize(obs).astype(np.float32)
        if self.frame_stack > 1:
            stack = self._stack(obs, state, episode_start)
            actions = self.actor(stack)
            return (actions if obs.ndim == 2 else actions[0]), stack
        actions = self.actor(obs.reshape(-1, obs.shape[-1]))
        return (actions if obs.ndim == 2 else actions[0]), state

    def env_kwargs(self) -> dict[str, Any]:
        return dict(self._env_kwargs)


def _adaptive_poles(config):
    from .adaptive import AdaptivePoles  # the one base law; imported where an agent uses it

    return AdaptivePoles(config)


#: the analytic laws a learned agent may correct (``base`` in agent.json names one; no code is loaded)
BASE_POLICIES = {"adaptive_poles": _adaptive_poles}


def check_base(base) -> tuple[str, float] | None:
    """``base`` as (name, scale), or ValueError: a name of :data:`BASE_POLICIES` and a scale in (0, 1]."""
    if base is None:
        return None
    if isinstance(base, dict):
        base = (base.get("policy"), base.get("scale"))
    ok = isinstance(base, (tuple, list)) and len(base) == 2 and base[0] in BASE_POLICIES
    scale = base[1] if ok else None
    if not ok or isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0.0 < scale <= 1.0:
        raise ValueError(f"base must name a law of {sorted(BASE_POLICIES)} with a scale in (0, 1], got {base!r}")
    return str(base[0]), float(scale)


def base_law(name: str, env_kwargs: dict[str, Any]):
    """The analytic law ``name`` (:data:`BASE_POLICIES`) built on the interface ``env_kwargs``."""
    return BASE_POLICIES[name](make_config(**env_kwargs))


def check_interface(architecture: Architecture, env_id: str, env_kwargs: dict[str, Any], frame_stack: int,
                    where: str) -> dict[str, Any]:  # fmt: skip
    """The agent's env arguments (its id's interface and its own), valid and matching the actor's
    input and output sizes, or ValueError naming the mismatch."""
    kwargs = {**preset(env_id).interface(), **env_kwargs}
    try:
        config = make_config(**kwargs)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: its env arguments are not valid for {env_id}: {err}") from None
    n_obs = len(observation_names(config.observe_loop, config.observe_history, config.observe_drive, config.n_actions))
    if architecture.obs_dim != n_obs * frame_stack or architecture.act_dim != config.n_actions:
        raise ValueError(
            f"{where}: the actor takes {architecture.obs_dim} inputs and gives {architecture.act_dim} actions, but "
            f"{env_id} with {env_kwargs} observes {n_obs} entries (x{frame_stack} stacked) and takes "
            f"{config.n_actions} actions ({config.action_mode} mode)"
        )
    return kwargs


def save_agent(folder: Path, policy: LearnedPolicy, meta: dict[str, Any], final: LearnedPolicy | None = None) -> None:
    """Write ``policy`` (and a run's ``final`` weights) into ``folder`` in :data:`FORMAT`, with ``meta``'s
    provenance in agent.json.  The SB3 zips are the caller's (train.py writes them beside)."""

    def entry(p: LearnedPolicy, weights: str, stats: str) -> dict[str, Any]:
        save_file(p.actor.weights(), str(folder / weights))
        if p.normalizer is not None:
            (folder / stats).write_text(json.dumps(p.normalizer.to_json(), indent=1))
        return {"architecture": p.actor.architecture.to_json(), "weights": weights,
                "normalization": stats if p.normalizer is not None else None}  # fmt: skip

    doc = {"format": FORMAT, "name": meta.get("name", policy.name), "algo": policy.algo, "env_id": policy.env_id,
           "env_kwargs": policy.env_kwargs(), "frame_stack": policy.frame_stack,
           "policy": entry(policy, WEIGHTS_FILE, STATS_FILE)}  # fmt: skip
    if policy.base is not None:
        doc["base"] = {"policy": policy.base[0], "scale": policy.base[1]}
    if final is not None:
        doc["final_policy"] = entry(final, FINAL_WEIGHTS_FILE, FINAL_STATS_FILE)
    doc.update({k: v for k, v in meta.items() if k not in doc})
    (folder / AGENT_FILE).write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")


def shipped_agent_dirs() -> list[Path]:
    """Run folders of the agents that ship with the repository (``agents/trained/*``)."""
    root = Path(__file__).parent / "trained"
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "agent.json").exists()) if root.exists() else []
