"""The registry of policies: every name a benchmark's rows carry is declared here once, with its kind, how it is
built, the interface it acts through, its plot style and its tuning grid.

The report, the plots, the statistics and the tuning read from it; a name nobody declared is an error
(:class:`UndeclaredPolicy`), never a silent default.  The analytic baselines are declared in
:mod:`rcforce_gym.policies.baselines`; a learned configuration is declared where its agent is loaded
(:func:`declare_learned`, called by :func:`rcforce_gym.policies.specs.learned_spec`); a learned correction's base
law row (``{configuration}_base``) and a learned seed's row (``{configuration}_s{k}``) resolve to their
configuration's declaration.

Adding a baseline is one module (the policy's class, in ``agents/``) and one :func:`register` call
(docs/policies.md shows one).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from typing import Any

#: what a policy is to the benchmark: a classical baseline (no learning, no hindsight), a learned agent, a privileged
#: law (told what a causal policy cannot know, or picked after the fact) or a reference row (the ceiling, a learned
#: correction's base law: what a table compares against, never a competitor)
KINDS = ("classical", "learned", "privileged", "reference")
#: the kinds drawn in a style of their own (a learned configuration takes a colour by its place among the run's)
DRAWN_OWN_STYLE = ("classical", "privileged")
#: the suffix of a learned correction's base law row: ``{configuration}_base`` (its interface, a zero action)
BASE_SUFFIX = "_base"


class UndeclaredPolicy(ValueError):
    """A policy name that no declaration covers."""


@dataclass(frozen=True)
class Declaration:
    """One policy, declared once.

    Attributes:
        name: its rows' ``policy`` (a learned configuration's name without the seed suffix).
        kind: one of :data:`KINDS`.
        build: the class that builds it on an env (``cls(env, **params)``), or None where a loader does
            (a learned agent, a base law, the ceiling's cache).
        style: its line style in the figures (matplotlib keywords: color, ls, lw, label); {} for a learned
            configuration, which the figures colour by its place among the run's configurations.
        tuned: on the rated scenarios it runs with the gains tuned on the development split.
        grid: its rated tuning grid, a tuple of blocks (each the product of its axes), or None.
        grid_reason: why the grid is where it is (tuned.json keeps it beside the grid).
        default_point: today's gains, one more point of its grid.
        baseline: part of the default evaluation's baselines (:func:`rcforce_gym.policies.specs.baseline_specs`).
        spec: the :class:`~rcforce_gym.policies.specs.PolicySpec` keyword arguments of its default run
            (``kind``, ``params``), where they differ from ``(name, name)``.
    """

    name: str
    kind: str
    build: type | None = None
    style: dict[str, Any] = field(default_factory=dict)
    tuned: bool = False
    grid: tuple[dict[str, tuple[float, ...]], ...] | None = None
    grid_reason: str | None = None
    default_point: dict[str, float] | None = None
    baseline: bool = False
    spec: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind of {self.name!r} must be one of {KINDS}, got {self.kind!r}")
        if self.style and not {"color", "ls", "lw", "label"} <= set(self.style):
            raise ValueError(f"style of {self.name!r} needs color, ls, lw and label, got {sorted(self.style)}")
        if self.kind in DRAWN_OWN_STYLE and not self.style:
            raise ValueError(f"a {self.kind} policy ({self.name!r}) is drawn in a style of its own: give style=")

    @property
    def env_id(self) -> str | None:
        """The registered id of the interface it acts through (its class's), or None where a loader knows it."""
        return getattr(self.build, "env_id", None)


_REGISTRY: dict[str, Declaration] = {}


def register(declaration: Declaration, replace: bool = False) -> Declaration:
    """Declare a policy (``replace``: a declaration of that name may exist and is replaced); returns it."""
    if declaration.name in _REGISTRY and not replace and _REGISTRY[declaration.name] != declaration:
        raise ValueError(f"policy {declaration.name!r} is declared already (as {_REGISTRY[declaration.name].kind})")
    _REGISTRY[declaration.name] = declaration
    return declaration


def unregister(name: str) -> None:
    """Remove a declaration (a test's toy policy)."""
    _REGISTRY.pop(name, None)


def declare_learned(configuration: str) -> Declaration:
    """Declare a learned configuration (every seed ``{configuration}_s{k}`` of it); idempotent."""
    existing = _REGISTRY.get(configuration)
    if existing is not None and existing.kind == "learned":
        return existing
    return register(Declaration(configuration, "learned"))


@functools.lru_cache(maxsize=4096)
def configuration_of(policy: str) -> str:
    """A learned agent's configuration: its name without the seed suffix ("ppo_gains_all_s2" → "ppo_gains_all")."""
    return re.sub(r"_s\d+$", "", policy)


def declared(policy: str) -> Declaration:
    """The declaration a row's ``policy`` name resolves to: its own, its learned configuration's (a seed's name),
    or for ``{configuration}_base`` a reference row of that learned configuration; else :class:`UndeclaredPolicy`."""
    if policy in _REGISTRY:
        return _REGISTRY[policy]
    config = _REGISTRY.get(configuration_of(policy))
    if config is not None and config.kind == "learned":
        return config
    if policy.endswith(BASE_SUFFIX):
        of = _REGISTRY.get(policy[: -len(BASE_SUFFIX)])
        if of is not None and of.kind == "learned":
            return Declaration(policy, "reference")
    raise UndeclaredPolicy(
        f"policy {policy!r} is not declared: register it (rcforce_gym.policies.registry.register) or load its agent; "
        f"declared: {sorted(_REGISTRY)}"
    )


def kind_of(policy: str) -> str:
    """The kind (:data:`KINDS`) of a row's policy name."""
    return declared(policy).kind


def names(kind: str | None = None) -> tuple[str, ...]:
    """The declared names (of ``kind``, where given), in the order they were declared."""
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    return tuple(n for n, d in _REGISTRY.items() if kind is None or d.kind == kind)


def declarations() -> tuple[Declaration, ...]:
    """Every declaration, in the order they were declared."""
    return tuple(_REGISTRY.values())
