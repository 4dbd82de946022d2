"""The rated tuning's grids: each policy's is its declaration's (:mod:`rcforce_gym.policies.registry`; the baselines'
in :mod:`rcforce_gym.policies.baselines`, with why each is where it is and today's gains as one more point), and a
point as what a policy's spec takes (:func:`rated_entry`)."""

from __future__ import annotations

import itertools
from typing import Any

from rcforce_gym.policies import registry

_POLES_ACTION = ("a0", "a1", "a2")


def rated_points(policy: str) -> list[dict[str, float]]:
    """Every point of ``policy``'s rated grid (its declaration's), block by block, each axis's values in their order."""
    grid = registry.declared(policy).grid
    if grid is None:
        raise ValueError(f"policy {policy!r} declares no rated tuning grid")
    points = []
    for block in grid:
        for values in itertools.product(*block.values()):
            points.append({k: float(v) for k, v in zip(block, values)})
    return points


def rated_entry(policy: str, point: dict[str, float]) -> dict[str, dict[str, Any]]:
    """A grid point as ``{"params": constructor arguments, "interface": env interface overrides}``: what merges
    into a :class:`PolicySpec` of kind ``policy`` (params, with ``params["interface"]`` the overrides)."""
    params, interface = dict(point), {}
    if "gains_stiffness_margin" in params:
        interface["gains_stiffness_margin"] = params.pop("gains_stiffness_margin")
    if policy in ("stable_poles", "adaptive_poles"):
        params["action"] = [params.pop(k) for k in _POLES_ACTION]
    return {"params": params, "interface": interface}
