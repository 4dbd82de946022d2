import os
from pathlib import Path

import numpy as np
import pytest

# headless rendering must be chosen before mujoco is imported
os.environ.setdefault("MUJOCO_GL", "egl")

#: the agents the repository ships in agents/trained: three seeds of each of the four configurations (ppo_gains'
#: seed 2 learned nothing, a failed seed reported in agents/trained/README.md and never shipped: its seed 3 ships)
SEEDS = {"ppo_gains": (0, 1, 3), "ppo_memory": (0, 1, 2), "ppo_torque": (0, 1, 2), "ppo_torque_poles": (0, 1, 2)}
SHIPPED_AGENTS = tuple(f"{configuration}_s{seed}" for configuration, seeds in SEEDS.items() for seed in seeds)


def shipped_agents() -> dict[str, Path]:
    """The shipped agents' run folders by name, every one of :data:`SHIPPED_AGENTS` (a missing folder would
    otherwise turn each loop over them into a test that cannot fail)."""
    from rcforce_gym.agents.agent_data import shipped_agent_dirs

    found = {p.name: p for p in shipped_agent_dirs()}
    if sorted(found) != sorted(SHIPPED_AGENTS):
        raise AssertionError(f"agents/trained holds {sorted(found)}, not the shipped {sorted(SHIPPED_AGENTS)}")
    return found


def within_ulps(a, b, ulps: int = 4) -> bool:
    """``a`` and ``b`` (floats or arrays) equal to within ``ulps`` units in the last place of the larger: the same
    value reached by another code path, or on another CPU (NumPy's SIMD paths may round a last bit otherwise).
    Equal infinities are equal; NaN is within nothing."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    with np.errstate(invalid="ignore"):  # inf - inf: told apart by a == b
        close = np.abs(a - b) <= ulps * np.spacing(np.maximum(np.abs(a), np.abs(b)))
    return bool(np.all((a == b) | close))


@pytest.hookimpl(tryfirst=True)  # before the -m selection reads the markers
def pytest_collection_modifyitems(config, items):
    """The fast tier (``-m fast``): every test that is neither slow nor an end-to-end integration run."""
    for item in items:
        if not any(item.get_closest_marker(name) for name in ("slow", "integration")):
            item.add_marker(pytest.mark.fast)
