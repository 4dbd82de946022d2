"""The shared pieces of the tables and figures a run writes and prints: numbers to a fixed precision, the paper's
claims' figures, what each learned configuration's action sets, and which base laws are a configuration shown already."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from rcforce_gym.config import make_config
from rcforce_gym.policies.registry import BASE_SUFFIX, configuration_of

#: how close (relative) a base law's every value must come to an earlier configuration's for the tables and figures
#: to show the two as one: the same law reached through another interface rounds otherwise, some 1e-8 relative (the
#: tuned stable-poles law as a torque correction's base); two laws that differ differ by far more
SAME_LAW_RTOL = 1e-6
#: ... or absolute, for a value near zero (a steady-state error of 1e-12 N beside −3e-12 N), in its own unit
SAME_LAW_ATOL = 1e-9


def learned_policies(config: dict[str, Any]) -> list[dict[str, Any]]:
    """The learned policies' specs a run recorded (``config["policies"]``; none where it records none)."""
    return [p for p in config.get("policies", []) if p["kind"] in ("learned", "object")]


def learned_interfaces(doc: dict[str, Any]) -> dict[str, str]:
    """Each learned configuration's action, in one line (:meth:`rcforce_gym.config.EnvConfig.action_summary`),
    from the policies the run recorded: whether it tunes, corrects or replaces the force law."""
    out: dict[str, str] = {}
    for p in learned_policies(doc.get("config", {})):
        kwargs = {"action_mode": p["params"]["mode"], **(p["params"].get("env_kwargs") or {})}
        out.setdefault(configuration_of(p["name"]), make_config(**kwargs).action_summary())
    return out


def claim_figures(c: dict[str, Any]) -> tuple[str, str]:
    """A claim's paper figure and measured value as table text ("–" where there is none)."""
    paper = "–" if c["paper"] is None else f"{c['paper']:g}"
    measured = "–" if c["measured"] is None else f"{c['measured']:.4g}"
    return paper, measured


def format_number(v: float | None, digits: int = 4) -> str:
    """``v`` to ``digits`` significant digits for a table, "–" for None."""
    return "–" if v is None else f"{v:.{digits}g}"


def _same_values(a: Mapping[Any, tuple], b: Mapping[Any, tuple]) -> bool:
    """Whether every key of ``a`` is in ``b`` with values within :data:`SAME_LAW_RTOL` or :data:`SAME_LAW_ATOL`
    (None only beside None), and some value was a number (nothing is equal on nothing)."""
    if not a or not set(a) <= set(b):
        return False
    compared = False
    for key, values in a.items():
        for x, y in zip(values, b[key], strict=True):
            close = x is not None and math.isclose(x, y, rel_tol=SAME_LAW_RTOL, abs_tol=SAME_LAW_ATOL)
            if (x is None) != (y is None) or (x is not None and not close):
                return False
            compared |= x is not None
    return compared


def shared_laws(values: Mapping[str, Mapping[Any, tuple]], kinds: Mapping[str, str]) -> dict[str, str]:
    """Each learned correction's base law (a ``reference`` row named ``{configuration}_base``) whose values equal an
    earlier configuration's on every key it has (:func:`_same_values`), with that configuration: the same law reached
    through another interface (a tuned baseline under a zero correction, position control under a zero torque), which
    a table or figure shows once, named beside it.  ``values``: per configuration, in the run's order, its values per
    key (a scenario, or a scenario and seed); ``kinds``: each configuration's kind."""
    names = list(values)
    out: dict[str, str] = {}
    for i, name in enumerate(names):
        if kinds.get(name) != "reference" or not name.endswith(BASE_SUFFIX):
            continue
        for other in names[:i]:
            if other not in out and _same_values(values[name], values[other]):
                out[name] = other
                break
    return out


def also_named(shared: Mapping[str, str]) -> dict[str, list[str]]:
    """:func:`shared_laws` turned round: each configuration shown with the base laws it stands for."""
    out: dict[str, list[str]] = {}
    for alias, name in shared.items():
        out.setdefault(name, []).append(alias)
    return out
