"""Between SB3 models and the agent data format: the only module of ``agents`` that imports torch and SB3.

It takes a live SB3 model's deterministic actor and ``VecNormalize`` statistics as data
(:func:`policy_of`: what ``train.py`` validates and saves), opens an SB3 zip weights-only from a
known architecture or, when trusted, with SB3's own loader (:func:`policy_from_zip`), and converts a
run folder of SB3 files into the data format (:func:`convert_folder`,
``python -m rcforce_gym.agents.sb3_models convert FOLDER``).
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3 as sb3
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.vec_env import VecFrameStack

from rcforce_gym.sb3 import ContactForceSB3VecEnv

from .agent_data import (  # not .learned, which imports this module to open a zip: no import cycle
    ALGORITHMS,
    SB3_FILE,
    Architecture,
    LearnedPolicy,
    MlpActor,
    ObservationNormalizer,
    check_interface,
    save_agent,
)

ACTIVATION_NAMES = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}


def algorithm_class(name: str):
    """The SB3 class of ``name`` ("sac", "td3" or "ppo")."""
    classes = {"sac": sb3.SAC, "td3": sb3.TD3, "ppo": sb3.PPO}
    if name not in classes:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    return classes[name]


def _linear_stack(modules, where: str) -> tuple[list[torch.nn.Linear], str | None]:
    """The linear layers of a Sequential and the one activation between them."""
    linears = [m for m in modules if isinstance(m, torch.nn.Linear)]
    kinds = {ACTIVATION_NAMES.get(type(m)) for m in modules if not isinstance(m, torch.nn.Linear)}
    if None in kinds or len(kinds) > 1:
        raise ValueError(f"{where}: only MLPs with one activation (tanh or relu) convert to the data format")
    return linears, next(iter(kinds), None)


def actor_of(model) -> tuple[MlpActor, str]:
    """The deterministic actor of a PPO, SAC or TD3 model as data, and its algorithm's name."""
    policy = model.policy
    if isinstance(model, sb3.PPO):
        if not isinstance(policy, ActorCriticPolicy) or type(policy.features_extractor).__name__ != "FlattenExtractor":
            raise ValueError("only PPO's MlpPolicy converts to the data format")
        hidden, activation = _linear_stack(list(policy.mlp_extractor.policy_net), "PPO's policy net")
        layers, output, algo = [*hidden, policy.action_net], "clip", "ppo"
    elif isinstance(model, sb3.SAC):
        hidden, activation = _linear_stack(list(policy.actor.latent_pi), "SAC's actor")
        layers, output, algo = [*hidden, policy.actor.mu], "tanh", "sac"
    elif isinstance(model, sb3.TD3):
        modules = list(policy.actor.mu)
        if not isinstance(modules[-1], torch.nn.Tanh):
            raise ValueError("TD3's actor must end in tanh")
        layers, activation = _linear_stack(modules[:-1], "TD3's actor")
        output, algo = "tanh", "td3"
    else:
        raise ValueError(f"{type(model).__name__} is not PPO, SAC or TD3")
    architecture = Architecture(
        obs_dim=layers[0].in_features,
        act_dim=layers[-1].out_features,
        net_arch=tuple(layer.out_features for layer in layers[:-1]),
        activation=activation or "tanh",
        output=output,
    )
    weights = {}
    for k, layer in enumerate(layers):
        weights[f"layer{k}.weight"] = layer.weight.detach().cpu().numpy().astype(np.float32).copy()
        weights[f"layer{k}.bias"] = layer.bias.detach().cpu().numpy().astype(np.float32).copy()
    return MlpActor(architecture, weights, f"{algo} actor"), algo


def normalizer_of(vecnormalize, columns: int | None = None) -> ObservationNormalizer | None:
    """The observation statistics of a ``VecNormalize`` (copies), or None without one or without ``norm_obs``;
    with ``columns``, those of the first ``columns`` entries only (a privileged critic's actor's)."""
    if vecnormalize is None or not vecnormalize.norm_obs:
        return None
    rms, cut = vecnormalize.obs_rms, slice(None) if columns is None else slice(0, int(columns))
    return ObservationNormalizer(np.array(rms.mean[cut], dtype=np.float64), np.array(rms.var[cut], dtype=np.float64),
                                 float(rms.count), float(vecnormalize.clip_obs), float(vecnormalize.epsilon))  # fmt: skip


def actor_columns(model) -> int | None:
    """The observation entries (per frame) the model's actor reads, where its critic reads more (a privileged
    critic, :class:`rcforce_gym.training.privileged.PrivilegedActorCriticPolicy`'s ``n_actor``); else None."""
    return getattr(model.policy, "n_actor", None)


def policy_of(model, vecnormalize, env_kwargs: dict[str, Any], name: str, frame_stack: int = 1,
              env_id: str = "ContactForce-v0", base=None) -> LearnedPolicy:  # fmt: skip
    """A live model as a data-only policy (numpy inference): a snapshot of its weights and statistics
    (and the analytic law it corrects, ``base``: (name, scale))."""
    actor, algo = actor_of(model)
    normalizer = normalizer_of(vecnormalize, actor_columns(model))  # the privileged columns are the critic's only
    return LearnedPolicy(actor, normalizer, env_kwargs, name, frame_stack, env_id, algo, base)


def build_model(algo: str, architecture: Architecture, env_id: str, env_kwargs: dict[str, Any], frame_stack: int):
    """An untrained SB3 model of ``architecture`` for the env's spaces (weights to be set)."""
    kwargs = check_interface(architecture, env_id, env_kwargs, frame_stack, f"the {algo} architecture")
    venv = ContactForceSB3VecEnv(1, **kwargs)
    env = VecFrameStack(venv, frame_stack) if frame_stack > 1 else venv
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[architecture.activation]
    policy_kwargs = {"net_arch": list(architecture.net_arch), "activation_fn": activation}
    extra = {"buffer_size": 1, "learning_starts": 0} if algo in ("sac", "td3") else {}
    return algorithm_class(algo)("MlpPolicy", env, policy_kwargs=policy_kwargs, device="cpu", seed=0, **extra)


def policy_from_zip(path: Path, name: str, env_kwargs: dict[str, Any], trust_pickle: bool,
                    architecture: Architecture | None, algo: str | None = None, env_id: str = "ContactForce-v0",
                    frame_stack: int = 1) -> LearnedPolicy:  # fmt: skip
    """An SB3 zip as a policy: trusted, with SB3's loader (its VecNormalize pickle beside it too); or
    weights only into a model built from ``architecture`` (``set_parameters``: ``torch.load(weights_only=True)``,
    the zip's pickled data never read; the statistics from a ``normalization.json`` beside it)."""
    path = Path(path)
    if architecture is not None and not trust_pickle:
        if algo is None:
            raise ValueError(f"{path}: weights-only loading needs the algorithm too (algo='ppo', 'sac' or 'td3')")
        model = build_model(algo, architecture, env_id, env_kwargs, frame_stack)
        model.set_parameters(str(path), exact_match=True, device="cpu")
        stats_file = path.parent / "normalization.json"
        normalizer = (ObservationNormalizer.from_json(json.loads(stats_file.read_text()), str(stats_file))
                      if stats_file.exists() else None)  # fmt: skip
        actor, algo = actor_of(model)
        return LearnedPolicy(actor, normalizer, env_kwargs, name, frame_stack, env_id, algo)
    errors = []
    for a in [algo] if algo else list(ALGORITHMS):
        try:
            model = algorithm_class(a).load(path, device="cpu")
            break
        except Exception as err:  # noqa: BLE001 - report every failed try below
            errors.append(f"{a}: {err}")
    else:
        raise ValueError(f"could not load model file {path} ({'; '.join(errors)})")
    policy = policy_of(model, None, env_kwargs, name, frame_stack, env_id)
    stats_file = path.parent / "normalization.json"
    if stats_file.exists():
        policy.normalizer = ObservationNormalizer.from_json(json.loads(stats_file.read_text()), str(stats_file))
        return policy
    for candidate in ("vecnormalize.pkl", "best_vecnormalize.pkl"):
        if (path.parent / candidate).exists():
            with open(path.parent / candidate, "rb") as fh:
                stats = pickle.load(fh)  # trusted by the caller, as the zip is
            policy.normalizer = normalizer_of(stats, actor_columns(model))
            break
    return policy


def convert_folder(folder: Path, model_file: str = "best_model.zip", stats_file: str = "best_vecnormalize.pkl") -> None:
    """Rewrite a run folder of SB3 files (a trusted one: this unpickles them) into the data format:
    policy.safetensors, normalization.json and agent.json, the zip kept as model.zip for SB3 users and
    the VecNormalize pickle removed."""
    folder = Path(folder)
    meta = json.loads((folder / "agent.json").read_text())
    model = algorithm_class(meta["algo"]).load(folder / model_file, device="cpu")
    with open(folder / stats_file, "rb") as fh:
        stats = pickle.load(fh)
    policy = policy_of(model, stats, meta["env_kwargs"], meta["name"], meta.get("frame_stack", 1), meta["env_id"],
                       meta.get("base"))  # fmt: skip
    check_interface(policy.actor.architecture, policy.env_id, policy.env_kwargs(), policy.frame_stack, str(folder))
    provenance = {k: v for k, v in meta.items() if k not in ("env_kwargs", "frame_stack")}
    provenance["shipped_model"] = provenance.get("shipped_model", "").replace("best_model.zip", SB3_FILE)
    save_agent(folder, policy, provenance)
    (folder / model_file).rename(folder / SB3_FILE)
    (folder / stats_file).unlink()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="Convert trusted SB3 run folders into the agent data format.")
    ap.add_argument("command", choices=["convert"])
    ap.add_argument("folders", nargs="+", type=Path)
    args = ap.parse_args(argv)
    for folder in args.folders:
        convert_folder(folder)
        print(f"converted {folder}")


if __name__ == "__main__":
    main()
