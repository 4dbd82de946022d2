"""Learned agents as data: loaded without unpickling, run without torch.

An agent folder holds only data:

- ``agent.json``: the format, the algorithm, the actor's architecture, the env id and interface,
  the frame stack and the provenance (command, commit, seed, samples, training time, versions);
  checked against :data:`SCHEMA` when it is read;
- ``policy.safetensors``: the deterministic actor's weights (float32), read with safetensors' numpy
  API;
- ``normalization.json``: the observation statistics of SB3's ``VecNormalize`` (mean, var, count,
  clip, epsilon), if the agent trained with them;
- ``model.zip``: the same weights as an SB3 zip, for SB3 users; this loader never opens it unless told
  to (:func:`load_agent`'s ``trust_pickle``, or weights only from a given architecture).

:class:`LearnedPolicy` is the actor's forward pass in numpy (PPO's Gaussian mean clipped to the
action box, SAC's squashed mean, TD3's actor) behind the normalization and the frame stack.  A
folder that a run left incomplete (``INCOMPLETE`` beside its files) is refused.

The data types and the folder's writer live in :mod:`rcforce_gym.agents.agent_data` (re-exported
here); this module reads a folder and, for an SB3 zip only, imports :mod:`rcforce_gym.agents.sb3_models`
(torch and SB3), which depends on agent_data alone.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path
from typing import Any

from safetensors import SafetensorError
from safetensors.numpy import load_file

from rcforce_gym.presets import preset

from .agent_data import (
    AGENT_FILE,
    ALGORITHMS,
    FORMAT,
    INCOMPLETE_FILE,
    Architecture,
    LearnedPolicy,
    MlpActor,
    ObservationNormalizer,
    check_base,
    check_frame_stack,
    check_interface,
)

# --- the folder ---------------------------------------------------------------------------------
#: agent.json's required fields and their JSON types (provenance fields beside them are free)
SCHEMA: dict[str, tuple[type, ...]] = {
    "format": (str,),
    "name": (str,),
    "algo": (str,),
    "env_id": (str,),
    "env_kwargs": (dict,),
    "frame_stack": (int,),
    "policy": (dict,),
}
POLICY_SCHEMA: dict[str, tuple[type, ...]] = {
    "architecture": (dict,),
    "weights": (str,),
    "normalization": (str, type(None)),
}


def _check_fields(data: Any, schema: dict[str, tuple[type, ...]], where: str) -> None:
    if not isinstance(data, dict):
        raise ValueError(f"{where} must hold a JSON object, got {type(data).__name__}")
    for key, types in schema.items():
        if key not in data:
            raise ValueError(f"{where} lacks {key!r} (format {FORMAT}: {', '.join(schema)})")
        if not isinstance(data[key], types) or (int in types and isinstance(data[key], bool)):
            raise ValueError(f"{where}: {key!r} must be {' or '.join(t.__name__ for t in types)}, got {data[key]!r}")


def read_agent_json(folder: Path) -> dict[str, Any]:
    """agent.json of ``folder``, checked against :data:`SCHEMA` and its env id, or ValueError naming the problem."""
    path = folder / AGENT_FILE
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"agent file {path} is not valid JSON: {err}") from None
    _check_fields(meta, SCHEMA, str(path))
    if meta["format"] != FORMAT:
        raise ValueError(f"{path}: format {meta['format']!r} is not {FORMAT!r}")
    if meta["algo"] not in ALGORITHMS:
        raise ValueError(f"{path}: algo must be one of {ALGORITHMS}, got {meta['algo']!r}")
    for key in ("policy", *(["final_policy"] if "final_policy" in meta else [])):
        _check_fields(meta[key], POLICY_SCHEMA, f"{path} {key}")
    preset(meta["env_id"])  # a registered id
    check_frame_stack(meta["frame_stack"])
    return meta


def _inside(folder: Path, name: str, where: str) -> Path:
    """``folder / name`` for a plain file name (no path leaves the agent's folder)."""
    if Path(name).name != name or name in ("", ".", ".."):
        raise ValueError(f"{where}: {name!r} must be a file name inside the agent's folder")
    return folder / name


def load_agent(path: str | Path, name: str | None = None, best: bool = True, env_kwargs: dict[str, Any] | None = None,
               trust_pickle: bool = False, architecture: Architecture | None = None,
               algo: str | None = None) -> LearnedPolicy:  # fmt: skip
    """Load a trained agent as a policy, from data only.

    Args:
        path: an agent folder (:data:`FORMAT`: ``train.py``'s run folders and ``agents/trained/*``), or
            an SB3 ``.zip``.
        name: label; defaults to agent.json's name or the folder's.
        best: in a run folder, the best validation checkpoint (the folder's ``policy``); False: the
            final weights (``final_policy``).
        env_kwargs: for a zip, the env arguments the agent acts in (its action mode, frame skip, ...).
        trust_pickle: open an SB3 zip with SB3's own loader, which unpickles (runs) whatever the zip
            carries: only for a zip from a source you trust.
        architecture: for a zip without ``trust_pickle``: the actor's architecture, so that only its
            weights are read (SB3's ``set_parameters``, ``torch.load(weights_only=True)``).
        algo: for a zip, its algorithm ("ppo", "sac", "td3"); with ``trust_pickle`` each is tried.

    Raises:
        FileNotFoundError: naming the missing file.
        ValueError: naming a corrupt, incomplete, mismatched or untrusted file, and what to do.
    """
    path = Path(path)
    if path.is_dir():
        return _load_folder(path, name, best)
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"model file {path} is corrupt or not an SB3 .zip archive")
    if not (trust_pickle or architecture is not None):
        raise ValueError(
            f"{path} is an SB3 zip: SB3 unpickles its contents, which can run any code the file carries, so it is not "
            "opened by default. Convert it (train.py writes the data format beside its zip), give its architecture "
            "to load the weights only (architecture=Architecture(...)), or, for a file you trust, pass "
            "trust_pickle=True (evaluate.py --trust-pickle)"
        )
    from . import sb3_models  # torch and SB3: only to open an SB3 zip

    if env_kwargs is None:
        env_kwargs = {"action_mode": "residual"}
        warnings.warn(
            f"{path}: an SB3 zip does not record its env arguments, so {env_kwargs} with every other argument at its "
            "default (frame_skip 1) is assumed; pass env_kwargs (the training run's frame_skip and action options)",
            UserWarning,
            stacklevel=2,
        )
    return sb3_models.policy_from_zip(path, name or path.stem, env_kwargs, trust_pickle, architecture, algo)


def _load_folder(folder: Path, name: str | None, best: bool) -> LearnedPolicy:
    if (folder / INCOMPLETE_FILE).exists():
        raise ValueError(f"{folder} is an unfinished run (it holds {INCOMPLETE_FILE}): train.py was interrupted "
                         "before it wrote the agent; train again (train.py --force to replace it)")  # fmt: skip
    if not (folder / AGENT_FILE).exists():
        raise FileNotFoundError(f"no {AGENT_FILE} in {folder}: not an agent folder (train one with train.py)")
    meta = read_agent_json(folder)
    where = str(folder / AGENT_FILE)
    key = "policy" if best or "final_policy" not in meta else "final_policy"
    entry = meta[key]
    try:
        architecture = Architecture.from_json(entry["architecture"])
    except (KeyError, TypeError) as err:
        raise ValueError(
            f"{where}: {key}'s architecture needs obs_dim, act_dim, net_arch, activation, output ({err})"
        ) from None
    frame_stack = check_frame_stack(meta["frame_stack"])
    kwargs = check_interface(architecture, meta["env_id"], meta["env_kwargs"], frame_stack, where)
    weights_path = _inside(folder, entry["weights"], where)
    if not weights_path.exists():
        raise FileNotFoundError(f"{where} names {entry['weights']}, which is not in {folder}")
    try:
        weights = load_file(str(weights_path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ValueError(f"{weights_path} is corrupt or not a safetensors file: {err}") from None
    actor = MlpActor(architecture, weights, str(weights_path))
    normalizer = None
    if entry["normalization"] is not None:
        stats_path = _inside(folder, entry["normalization"], where)
        try:
            data = json.loads(stats_path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{where} names {entry['normalization']}, which is not in {folder}") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{stats_path} is not valid JSON: {err}") from None
        normalizer = ObservationNormalizer.from_json(data, str(stats_path))
        if normalizer.mean.shape != (architecture.obs_dim // frame_stack,):
            raise ValueError(f"{stats_path}: statistics of {normalizer.mean.shape[0]} entries for an observation of "
                             f"{architecture.obs_dim // frame_stack}")  # fmt: skip
    try:
        base = check_base(meta.get("base"))
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
    return LearnedPolicy(actor, normalizer, kwargs, name or meta["name"], frame_stack, meta["env_id"], meta["algo"],
                         base)  # fmt: skip
