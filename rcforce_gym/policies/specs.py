"""The policies a benchmark runs, described so that any process can build them.

A :class:`PolicySpec` names an analytic baseline (built on each env), a learned agent (loaded
once per process) or a learned correction's base law (its interface with a zero action);
:func:`default_policy_specs` is the default set: :func:`baseline_specs`, the shipped agents
(:func:`shipped_agent_dirs`) and their base laws (:func:`base_law_specs`).

The baselines run with their own (the paper's, or the ideal arm's tuned) gains on the paper's scenarios
and with the gains tuned on the rated benchmark's development split on every other scenario
(:meth:`PolicySpec.on`, :data:`TUNED_GAINS`: ``python -m rcforce_gym.tuning --rated``).
"""

from __future__ import annotations

import functools
import inspect
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

import rcforce_gym.agents
from rcforce_gym.agents.adaptive import ORACLE_GRID, RATED_ORACLE_GRID, OracleLaw
from rcforce_gym.agents.agent_data import LearnedPolicy, shipped_agent_dirs
from rcforce_gym.agents.base import ZeroAction
from rcforce_gym.agents.learned import load_agent
from rcforce_gym.policies import registry
from rcforce_gym.policies.baselines import ORACLE
from rcforce_gym.policies.registry import BASE_SUFFIX, configuration_of
from rcforce_gym.presets import DEFAULT_ID, preset


class _AnalyticClasses(Mapping):
    """The class of each analytic spec kind, read from the registry (a baseline declared later is in it too),
    with the hindsight-best grid's member law (``oracle_law``: a spec kind, no row name of its own)."""

    def _table(self) -> dict[str, type]:
        return {**{d.name: d.build for d in registry.declarations() if d.build is not None}, "oracle_law": OracleLaw}

    def __getitem__(self, kind: str) -> type:
        return self._table()[kind]

    def __iter__(self):
        return iter(self._table())

    def __len__(self) -> int:
        return len(self._table())


#: the class of each analytic kind
ANALYTIC = _AnalyticClasses()
#: the kind of a learned correction's base law: its agent's interface with a zero action
BASE_LAW = "base_law"
#: the gains the benchmark's baselines run with on the rated scenarios (the best of each one's grid on the
#: development split: ``python -m rcforce_gym.tuning --rated``); the paper's keep their own
TUNED_GAINS = Path(rcforce_gym.agents.__file__).parent / "tuning_grids" / "rated" / "tuned.json"


@dataclass(frozen=True)
class PolicySpec:
    """How to build a policy.

    Attributes:
        name: label in tables, files and plots.
        kind: "position_only", "parallel", "reaction_compensation", "stable_poles", "adaptive_poles",
            "impedance", "admittance", "hybrid", "hindsight_best" (the best per episode of the ``oracle_law``
            grid), "oracle_law" (one of its laws), "learned", "object" or "base_law" (a learned correction's
            interface with a zero action).
        params: constructor arguments (analytic), {"path": run folder or model file, "mode",
            "name", "env_id", "env_kwargs"} (learned), {"policy", "mode", "env_id", "env_kwargs"} (object) or
            {"env_id", "env_kwargs", "mode", "of"} (base_law: ``of`` is the configuration it is the base of).
        tuned: on a rated scenario, run with the gains of :data:`TUNED_GAINS` (the default baselines do;
            a spec with explicit gains, such as a tuning grid's point, does not).
    """

    name: str
    kind: str
    params: dict[str, Any] = field(default_factory=dict)
    tuned: bool = False

    def __post_init__(self):
        # a learned policy's name is declared where its spec is made: every process that runs it knows its kind
        if self.learned:
            registry.declare_learned(configuration_of(self.name))

    @property
    def env_id(self) -> str:
        """The registered id of the interface it acts through (an analytic class's, a learned agent's own)."""
        if self.kind in ANALYTIC:
            return ANALYTIC[self.kind].env_id
        if self.kind == ORACLE:
            return OracleLaw.env_id
        return self.params.get("env_id", DEFAULT_ID)

    @property
    def learned(self) -> bool:
        """A learned agent: from disk ("learned") or in memory ("object", params["policy"])."""
        return self.kind in ("learned", "object")

    @property
    def own_interface(self) -> bool:
        """It acts through the env arguments it carries (a learned agent's, or a base law's: its agent's)."""
        return self.learned or self.kind == BASE_LAW

    def on(self, scenario) -> PolicySpec:
        """The spec that runs on ``scenario``: with the development split's tuned gains on a rated scenario
        (where :data:`TUNED_GAINS` has an entry for it and ``tuned`` is set), a hindsight-best grid law as the rated
        grid's there, else itself."""
        if self.kind == "oracle_law" and "rated" in self.params:
            return replace(self, params=self.params["rated"]) if scenario.split != "paper" else self
        entry = tuned_gains().get(self.name) if self.tuned and scenario.split != "paper" else None
        if entry is None:
            return self
        params = {**self.params, **entry.get("params", {})}
        interface = {**self.params.get("interface", {}), **entry.get("interface", {})}
        if interface:
            params["interface"] = interface
        return replace(self, params=params)

    @property
    def has_stiffness_estimate(self) -> bool:
        """True for policies whose force law uses K̂e (their class's ``stiffness_estimate_in``: RC, the stable-poles
        law; gains-mode learned agents)."""
        cls = ANALYTIC.get(self.kind)
        if cls is not None:
            return cls.stiffness_estimate_in is not None
        return self.learned and self.params.get("mode") == "gains"

    @property
    def told_the_wall(self) -> bool:
        """An oracle law told the wall: each episode's K̂e is its true stiffness (the evaluation knows each seed's)."""
        return self.kind == "oracle_law" and self.params.get("told", False)

    @property
    def interface(self) -> dict[str, Any]:
        """An analytic policy's env interface: its id's, with its own overrides (an oracle law's box)."""
        return {**preset(self.env_id).interface(), **self.params.get("interface", {})}

    def expand(self) -> list[PolicySpec]:
        """The specs that run: the hindsight-best law's grid (each ``hindsight_best[k]``: the ideal arm's law k of
        ``ORACLE_GRID``, on the rated scenarios ``RATED_ORACLE_GRID``'s, :meth:`on`), else itself."""
        if self.kind != ORACLE:
            return [self]

        def law(told, margin, a):
            return {"action": a, "told": told, "interface": {"gains_stiffness_margin": margin}}

        return [
            PolicySpec(f"{ORACLE}[{k}]", "oracle_law", {**law(*paper), "rated": law(*rated)})
            for k, (paper, rated) in enumerate(zip(ORACLE_GRID, RATED_ORACLE_GRID, strict=True))
        ]

    @property
    def constant_action(self) -> tuple | None:
        """The action of a policy that reads no observation and keeps no state (its class's ``sends_one_action``:
        the stable-poles law and the hindsight-best grid's laws, one poles action sent as float32; a base law, zero),
        or None: its episodes are those of any other sending the same action with the same env arguments and
        episode options (the runner runs them once)."""
        cls = ZeroAction if self.kind == BASE_LAW else ANALYTIC.get(self.kind)
        if cls is None or not cls.sends_one_action:
            return None
        if cls is ZeroAction:
            return ("zero",)
        action = self.params.get("action", inspect.signature(cls).parameters["action"].default)
        return (cls.action_mode, tuple(np.asarray(action, dtype=np.float32).tolist()))

    @property
    def estimate_in_env(self) -> bool:
        """K̂e goes in the env's reset options (the env applies the law), not to the policy's constructor (RC)."""
        cls = ANALYTIC.get(self.kind)
        return self.has_stiffness_estimate and (cls is None or cls.stiffness_estimate_in == "env")


@functools.lru_cache(maxsize=1)
def _tuned_gains(path: str, mtime: int) -> dict[str, dict[str, Any]]:
    with open(path) as fh:
        doc = json.load(fh)
    return {name: {"params": e.get("params", {}), "interface": e.get("interface", {})}
            for name, e in doc.get("policies", {}).items()}  # fmt: skip


def tuned_gains() -> dict[str, dict[str, Any]]:
    """Each baseline's tuned entry, {"params", "interface"}, from :data:`TUNED_GAINS` ({} where there is none)."""
    if not TUNED_GAINS.exists():
        return {}
    return _tuned_gains(str(TUNED_GAINS), TUNED_GAINS.stat().st_mtime_ns)


def baseline_specs() -> list[PolicySpec]:
    """The analytic controllers with their default (paper or tuned) gains: the paper's three
    (position only, parallel, reaction compensation), RC's law by stable pole placement
    (:class:`rcforce_gym.agents.analytic.StablePoles`, the base of the shipped corrections) and the classic
    impedance, admittance and hybrid laws (:mod:`rcforce_gym.agents.classic`); the adaptive anchor
    (:class:`rcforce_gym.agents.adaptive.AdaptivePoles`: the wall identified, the poles placed on it, the sensor
    tared) and the hindsight-best law (per episode, the best law of a grid told the wall and the loop, picked
    after the fact).  On the rated scenarios each runs with its gains tuned on the development split."""
    return [PolicySpec(d.name, d.spec.get("kind", d.name), d.spec.get("params", {}), tuned=d.tuned)
            for d in registry.declarations() if d.baseline]  # fmt: skip


def corrects_a_law(env_kwargs: dict[str, Any]) -> bool:
    """Whether an agent with these interface arguments corrects a law (a residual or torque action added to a
    base the env runs), so that its zero action is a law of its own."""
    mode = env_kwargs.get("action_mode")
    return mode in ("residual", "torque")


def base_law_specs(specs: list[PolicySpec]) -> list[PolicySpec]:
    """One base-law row per learned configuration among ``specs`` that corrects a law: its interface (its first
    seed's env arguments) with a zero action, named ``{configuration}_base``."""
    out: dict[str, PolicySpec] = {}
    for s in specs:
        if s.kind != "learned" or not corrects_a_law(s.params["env_kwargs"]):
            continue
        config = configuration_of(s.name)
        params = {"env_id": s.params["env_id"], "env_kwargs": dict(s.params["env_kwargs"]), "mode": s.params["mode"],
                  "of": config}  # fmt: skip
        out.setdefault(config, PolicySpec(config + BASE_SUFFIX, BASE_LAW, params))
    return list(out.values())


def default_policy_specs() -> list[PolicySpec]:
    """The default evaluation's policies: every baseline, every shipped agent and each correction's base law."""
    agents = [learned_spec(p) for p in shipped_agent_dirs()]
    return [*baseline_specs(), *agents, *base_law_specs(agents)]


#: agents loaded in this process, by path and the files' modification times (a predict keeps its
#: frame stack in the state it returns, not in the object, so one object serves every batch)
_LOADED: dict[tuple, Any] = {}


def loaded_agent(path: str | Path, name: str | None = None, trust_pickle: bool = False) -> LearnedPolicy:
    """The agent at ``path`` (an agent folder, or an SB3 zip with ``trust_pickle``), loaded once per process
    and file version (``_LOADED``), under the label ``name`` where one is given."""
    path = Path(path).resolve()
    files = sorted(path.iterdir()) if path.is_dir() else [path]
    key = (str(path), trust_pickle, tuple((f.name, f.stat().st_mtime_ns) for f in files if f.is_file()))
    if key not in _LOADED:
        _LOADED[key] = load_agent(path, trust_pickle=trust_pickle)
    agent = _LOADED[key]
    return agent if name is None or name == agent.name else agent.relabelled(name)  # another label, one actor


def learned_spec(path: str | Path, name: str | None = None, trust_pickle: bool = False) -> PolicySpec:
    """A spec for a saved agent (an agent folder, or an SB3 zip with ``trust_pickle``)."""
    agent = loaded_agent(path, name, trust_pickle)  # fails early, naming the file, if it cannot be loaded
    params = {
        "trust_pickle": trust_pickle,
        "path": str(path),
        "mode": agent.action_mode,
        "name": agent.name,
        "env_id": agent.env_id,
        "env_kwargs": agent.env_kwargs(),
    }
    return PolicySpec(agent.name, "learned", params)


def policy_factory(spec: PolicySpec, stiffness_estimate: float):
    """What a batch member runs (:class:`rcforce_gym.running.rollout.BatchMember`): a callable env -> policy
    (analytic; ``stiffness_estimate`` is RC's K̂e), or the loaded agent (learned, loaded once per process)."""
    # the interface overrides go to the env (PolicySpec.interface), the rest to the constructor
    kwargs = {k: v for k, v in spec.params.items() if k != "interface"}
    if spec.kind == "oracle_law":
        return lambda env: OracleLaw(env, spec.params["action"])
    if spec.kind in ANALYTIC:
        cls = ANALYTIC[spec.kind]
        if cls.stiffness_estimate_in == "policy":  # its constructor takes K̂e (RC)
            return lambda env: cls(env, **{"stiffness_estimate": stiffness_estimate, **kwargs})
        return lambda env: cls(env, **kwargs)
    if spec.kind == "object":
        return spec.params["policy"]
    if spec.kind == BASE_LAW:
        return ZeroAction
    if spec.kind == "learned":
        return loaded_agent(spec.params["path"], spec.params.get("name"), spec.params.get("trust_pickle", False))
    raise ValueError(f"unknown policy kind {spec.kind!r}")
