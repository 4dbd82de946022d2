"""The shared pieces of the tables a run writes and prints: numbers to a fixed precision, the paper's claims'
figures, and what each learned configuration's action sets."""

from __future__ import annotations

from typing import Any

from rcforce_gym.config import make_config
from rcforce_gym.policies.registry import configuration_of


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
