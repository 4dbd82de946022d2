"""Policies for ContactForce-v0: the paper's analytic controllers and learned SB3 agents.

Every policy has SB3's interface, ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`` and ``reset()``, and acts only through the
environment's observation (read by ``observation_names``) and its public action mappings.
"""

from .analytic import (
    BoundedReactionCompensation,
    BoundedTorqueReactionCompensation,
    Parallel,
    PositionOnly,
    ReactionCompensation,
    StabilityWarning,
    StablePoles,
)
from .base import Policy
from .classic import Admittance, Hybrid, Impedance

__all__ = [
    "Admittance",
    "BoundedReactionCompensation",
    "BoundedTorqueReactionCompensation",
    "Hybrid",
    "Impedance",
    "Parallel",
    "Policy",
    "PositionOnly",
    "ReactionCompensation",
    "StabilityWarning",
    "StablePoles",
]
