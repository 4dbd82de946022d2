"""An agent as an ONNX model: the numpy actor of :mod:`rcforce_gym.agents.learned` rebuilt with ``onnx.helper``.

The graph holds what :class:`~rcforce_gym.agents.agent_data.LearnedPolicy` computes between the raw
observation and the network's action, operation by operation:

- the observation normalization of SB3's ``VecNormalize`` (frozen statistics):
  clip((obs − mean) / √(var + ε), −clip, clip) in float64, rounded to float32
  (:meth:`ObservationNormalizer.normalize`, then ``_predict``'s cast);
- with a frame stack K > 1, the frames before the episode's first set to zero after the
  normalization, as ``VecFrameStack`` does (the graph's second input, ``frame_valid``);
- the MLP (:class:`MlpActor`): each layer's product and bias in float64 from float32 inputs and
  weights, rounded to float32, then tanh or relu in float32;
- the action: the last layer clipped to [−1, 1] (PPO's Gaussian mean), or squashed by tanh and
  mapped back onto [−1, 1] as SB3's ``unscale_action`` does (SAC, TD3), in float32.

Why float64 inside: the numpy actor accumulates each layer in float64 and normalizes in float64,
and the normalization divides by √(var + ε), as small as 1e-4 for an entry that barely moved in
training (the shipped agents' ``x_des``, 1.5 m on average): one float32 rounding of 1.5 errs by up
to 9e-8, 9e-4 after that division, in an input of a network whose action is held to 1e-5.  In float64 the
normalization is numpy's to the bit (correctly rounded subtraction and division), and each
layer's sum differs from numpy's only in its summation order (1e-16 relative) before both round it
to float32; what remains is float32 tanh's last bits (measured: at most 2.5e-7 over an episode of
every shipped agent; an all-float32 graph measured 1.5e-6 there, with no bound elsewhere).

Not in the graph: a base law that the agent corrects (agent.json ``base``: the policy's action is
clip(a_law + scale · a_graph, −1, 1), the law run on the raw observation) and the env's own action
mapping (``residual_base``, ``torque_base``, the gains' box), which the env applies to the action in
[−1, 1] it receives.  The frame stack is the caller's: the graph takes the last K raw observations
concatenated, oldest first.

Command line: ``rcforce-export-onnx AGENT_DIR_OR_NAME --out FILE.onnx`` (or ``python -m
rcforce_gym.agents.onnx_export``), ``--all --out DIR`` for every shipped agent.  onnx is imported
only when a model is built (``pip install "rcforce_gym[onnx]"``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from rcforce_gym.config import make_config
from rcforce_gym.observation import observation_names
from rcforce_gym.presets import preset

from .agent_data import FORMAT as AGENT_FORMAT
from .agent_data import LearnedPolicy, shipped_agent_dirs
from .learned import load_agent

#: the ONNX model's own format (its ``metadata_props["format"]``): bumped when a graph input, output
#: or metadata key changes meaning
FORMAT = "rcforce_gym.onnx/1"
INPUT, OUTPUT, MASK_INPUT = "observation", "action", "frame_valid"
DEFAULT_OPSET = 17
#: Unsqueeze's axes as an input and Clip on float64 need opset 13 (ONNX's operator set numbering)
MIN_OPSET = 13
INSTALL_HINT = 'onnx is not installed: pip install "rcforce_gym[onnx]"'


def _onnx():
    """The onnx module, or ModuleNotFoundError telling the user what to install."""
    try:
        import onnx
    except ImportError:
        raise ModuleNotFoundError(INSTALL_HINT) from None
    return onnx


def check_opset(opset) -> int:
    """``opset`` as an int in [:data:`MIN_OPSET`, the installed onnx's newest], or ValueError naming it."""
    newest = _onnx().defs.onnx_opset_version()
    if isinstance(opset, bool) or not isinstance(opset, (int, np.integer)) or not MIN_OPSET <= opset <= newest:
        raise ValueError(f"opset must be an integer in [{MIN_OPSET}, {newest}] (the installed onnx's), got {opset!r}")
    return int(opset)


def observation_names_of(agent: LearnedPolicy) -> list[str] | None:
    """The names of one frame's observation entries (``rcforce_gym.observation.observation_names``) for the
    agent's interface, or None where they cannot be told (its env arguments do not build a config, or
    give another number of entries than the actor takes)."""
    kwargs = {**preset(agent.env_id).interface(), **agent.env_kwargs()}
    try:
        config = make_config(**kwargs)
    except (TypeError, ValueError):
        return None
    names = list(observation_names(config.observe_loop, config.observe_history, config.observe_drive, config.n_actions))
    return names if len(names) * agent.frame_stack == agent.actor.architecture.obs_dim else None


def metadata(agent: LearnedPolicy) -> dict[str, str]:
    """The model's ``metadata_props`` (strings; JSON where a value is not one)."""
    names = observation_names_of(agent)
    base = None if agent.base is None else {"policy": agent.base[0], "scale": agent.base[1]}
    props = {
        "format": FORMAT,
        "agent_format": AGENT_FORMAT,
        "name": agent.name,
        "algo": agent.algo,
        "env_id": agent.env_id,
        "env_kwargs": json.dumps(agent.env_kwargs(), sort_keys=True),
        "action_mode": agent.action_mode,
        "frame_stack": str(agent.frame_stack),
        # the graph gives the correction; the law and its sum with it are the caller's
        "base": json.dumps(base),
        "normalized": json.dumps(agent.normalizer is not None),
    }
    if names is not None:
        props["observation_names"] = json.dumps(names)
    return props


def build_model(agent: LearnedPolicy, opset: int = DEFAULT_OPSET):
    """The agent's actor as an ``onnx.ModelProto`` (see the module's docstring for what it holds).

    Inputs: ``observation``, float32 (batch, K · n_obs), the last K raw observations of each env
    concatenated, oldest first (K the agent's ``frame_stack``); for K > 1 also ``frame_valid``, bool
    (batch, K), False for a frame before the episode's first (its entries are then ignored).
    Output: ``action``, float32 (batch, act_dim), the network's action in [−1, 1].
    """
    onnx = _onnx()
    from onnx import TensorProto, helper, numpy_helper

    opset = check_opset(opset)
    arch = agent.actor.architecture
    k, n_obs = agent.frame_stack, arch.obs_dim // agent.frame_stack
    nodes, inits = [], []

    def const(name: str, value) -> str:
        inits.append(numpy_helper.from_array(np.asarray(value), name))
        return name

    def node(op: str, inputs: list[str], out: str, **attrs) -> str:
        nodes.append(helper.make_node(op, inputs, [out], name=out, **attrs))
        return out

    def to(x: str, dtype: int, out: str) -> str:
        return node("Cast", [x], out, to=dtype)

    inputs = [helper.make_tensor_value_info(INPUT, TensorProto.FLOAT, ["batch", arch.obs_dim])]
    x = INPUT
    if agent.normalizer is not None:  # in float64 from the float32 observation, as numpy promotes it
        norm = agent.normalizer
        x = to(x, TensorProto.DOUBLE, "obs64")
        x = node("Sub", [x, const("obs_mean", np.tile(norm.mean, k))], "centred")
        x = node("Div", [x, const("obs_std", np.tile(np.sqrt(norm.var + norm.epsilon), k))], "scaled")
        x = node("Clip", [x, const("obs_low", np.float64(-norm.clip)), const("obs_high", np.float64(norm.clip))],
                 "clipped")  # fmt: skip
        x = to(x, TensorProto.FLOAT, "normalized")
    if k > 1:  # VecFrameStack's zeros before the episode's first frame, after the normalization
        inputs.append(helper.make_tensor_value_info(MASK_INPUT, TensorProto.BOOL, ["batch", k]))
        frames = node("Reshape", [x, const("frames_shape", np.array([-1, k, n_obs], dtype=np.int64))], "frames")
        valid = node("Unsqueeze", [MASK_INPUT, const("frame_axis", np.array([2], dtype=np.int64))], "valid")
        kept = node("Where", [valid, frames, const("zero", np.float32(0.0))], "kept_frames")
        x = node("Reshape", [kept, const("stack_shape", np.array([-1, arch.obs_dim], dtype=np.int64))], "stacked")
    activation = {"tanh": "Tanh", "relu": "Relu"}[arch.activation]
    last = len(agent.actor.layers) - 1
    for i, (w, b) in enumerate(agent.actor.layers):  # w (in, out) and b float32, as MlpActor holds them
        h = to(x, TensorProto.DOUBLE, f"layer{i}_in64")
        h = node("MatMul", [h, const(f"layer{i}.weight", w.astype(np.float64))], f"layer{i}_product")
        h = node("Add", [h, const(f"layer{i}.bias", b.astype(np.float64))], f"layer{i}_sum")
        x = to(h, TensorProto.FLOAT, f"layer{i}_out")
        if i < last:
            x = node(activation, [x], f"layer{i}_{arch.activation}")
    one = np.float32(1.0)
    if arch.output == "tanh":  # MlpActor's -1.0 + 0.5 * (tanh(out) + 1.0) * 2.0, in float32, in its order
        x = node("Tanh", [x], "squashed")
        x = node("Add", [x, const("one", one)], "shifted")
        x = node("Mul", [const("half", np.float32(0.5)), x], "halved")
        x = node("Mul", [x, const("two", np.float32(2.0))], "doubled")
        node("Add", [const("minus_one", -one), x], OUTPUT)
    else:
        node("Clip", [x, const("minus_one", -one), const("one", one)], OUTPUT)
    graph = helper.make_graph(
        nodes,
        f"{agent.name}_actor",
        inputs,
        [helper.make_tensor_value_info(OUTPUT, TensorProto.FLOAT, ["batch", arch.act_dim])],
        initializer=inits,
        doc_string="the network's action in [-1, 1] for the last frame_stack raw observations, oldest first",
    )
    opsets = [helper.make_opsetid("", opset)]
    model = helper.make_model(graph, opset_imports=opsets, ir_version=helper.find_min_ir_version_for(opsets),
                              producer_name="rcforce_gym", producer_version=_version(),
                              doc_string=_doc(agent))  # fmt: skip
    helper.set_model_props(model, metadata(agent))
    onnx.checker.check_model(model, full_check=True)
    return model


def _version() -> str:
    from rcforce_gym import __version__

    return __version__


def _doc(agent: LearnedPolicy) -> str:
    text = (f"{agent.name} ({agent.algo}, {agent.env_id}): the actor of an rcforce_gym agent folder. Input "
            f"'{INPUT}': float32 (batch, {agent.actor.architecture.obs_dim}), the last {agent.frame_stack} raw "
            f"observation(s) concatenated, oldest first. Output '{OUTPUT}': the network's action in [-1, 1], which "
            "the env maps onto its action space.")  # fmt: skip
    if agent.frame_stack > 1:
        text += (
            f" Input '{MASK_INPUT}': bool (batch, {agent.frame_stack}), False for frames before the episode's first."
        )
    if agent.base is not None:
        text += (f" A correction of the law {agent.base[0]!r}: the agent acts clip(a_law + {agent.base[1]} * action, "
                 "-1, 1), a_law that law's action on the raw observation, outside this graph.")  # fmt: skip
    return text


def export_onnx(agent_or_path: LearnedPolicy | str | Path, out_path: str | Path, opset: int = DEFAULT_OPSET) -> Path:
    """Write the ONNX model of an agent (a loaded :class:`LearnedPolicy` or an agent folder) to ``out_path``.

    The file appears whole or not at all (written beside it, then renamed); its folder is created.

    Returns:
        the path written.

    Raises:
        ModuleNotFoundError: onnx is not installed (``pip install "rcforce_gym[onnx]"``).
        ValueError: an invalid ``opset`` or agent folder, naming it.
        FileNotFoundError: the agent folder or one of its files is missing.
        OSError: ``out_path`` cannot be written.
    """
    agent = agent_or_path if isinstance(agent_or_path, LearnedPolicy) else load_agent(agent_or_path)
    model = build_model(agent, opset)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.partial-{os.getpid()}"  # open()'s mode: the umask's, as any file written
    try:
        tmp.write_bytes(model.SerializeToString())
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


# --- the command --------------------------------------------------------------------------------
def _shipped() -> dict[str, Path]:
    return {p.name: p for p in shipped_agent_dirs()}


def resolve_agent(name_or_path: str) -> Path:
    """An agent folder from a path or a shipped agent's name (``agents/trained/NAME``), or
    FileNotFoundError naming it and the shipped names."""
    path = Path(name_or_path)
    if path.is_dir():
        return path
    shipped = _shipped()
    if name_or_path in shipped:
        return shipped[name_or_path]
    raise FileNotFoundError(
        f"{name_or_path!r} is neither an agent folder nor a shipped agent (shipped: {', '.join(shipped) or 'none'})"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="rcforce-export-onnx",
        description="Export a trained agent (an agent folder or a shipped agent's name) as an ONNX model: the "
        "observation normalization, the MLP and its action mapping in one graph; the frame stack and any base law "
        "stay the caller's (docs/training.md).",
    )
    ap.add_argument(
        "agent", nargs="?", metavar="AGENT", help="an agent folder, or a shipped agent's name (ppo_gains_s0)"
    )
    ap.add_argument("--all", action="store_true", help="export every shipped agent into --out DIR as NAME.onnx")
    ap.add_argument(
        "--out", required=True, help="the .onnx file to write (a folder: NAME.onnx in it); with --all a folder"
    )
    ap.add_argument("--opset", type=int, default=DEFAULT_OPSET, help=f"ONNX operator set (default {DEFAULT_OPSET})")
    args = ap.parse_args(argv)
    if args.all == (args.agent is not None):
        ap.error("argument AGENT: give one agent or --all, not both and not neither")
    try:
        check_opset(args.opset)
    except ModuleNotFoundError as err:
        ap.error(str(err))
    except ValueError as err:
        ap.error(f"argument --opset: {err}")
    out = Path(args.out)
    try:  # every agent loaded before the first file is written
        folders = _shipped() if args.all else {"": resolve_agent(args.agent)}
        agents = {name: load_agent(folder) for name, folder in folders.items()}
    except (FileNotFoundError, ValueError) as err:
        ap.error(f"argument AGENT: {err}")
    if args.all and not agents:
        ap.error("argument --all: no shipped agent is installed (agents/trained is empty)")
    # a folder: one that exists, or a path written with a trailing separator (made if missing)
    if args.all or out.is_dir() or args.out.endswith(("/", os.sep)):
        if out.exists() and not out.is_dir():
            ap.error(f"argument --out: {out} is a file; --all writes NAME.onnx files into a folder")
        targets = {name: out / f"{agent.name}.onnx" for name, agent in agents.items()}
    else:
        targets = {"": out}
    for name, target in targets.items():
        try:
            export_onnx(agents[name], target, args.opset)
        except OSError as err:
            ap.error(f"argument --out: cannot write {target}: {err.strerror or err}")
        print(f"{agents[name].name}: {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
