"""rcforce_gym: a Gymnasium + MuJoCo benchmark for robot force control.

``import rcforce_gym`` registers ``ContactForce-v0`` and its presets (:mod:`rcforce_gym.presets`):
``gymnasium.make`` gives the single env (:class:`rcforce_gym.env.ContactForceEnv`),
``gymnasium.make_vec`` the native vector env (:class:`rcforce_gym.vector.ContactForceVectorEnv`),
and :class:`rcforce_gym.sb3.ContactForceSB3VecEnv` is the same core as an SB3 ``VecEnv``.
"""

from gymnasium.envs.registration import register, registry

from .env import ContactForceEnv
from .observation import LOOP_OBSERVATION_NAMES, OBSERVATION_NAMES
from .presets import PRESETS
from .vector import ContactForceVectorEnv

__version__ = "0.3.0"
__all__ = ["LOOP_OBSERVATION_NAMES", "OBSERVATION_NAMES", "PRESETS", "ContactForceEnv", "ContactForceVectorEnv"]

for _preset in PRESETS.values():
    if _preset.id not in registry:
        register(
            id=_preset.id,
            entry_point="rcforce_gym.env:ContactForceEnv",
            vector_entry_point="rcforce_gym.vector:ContactForceVectorEnv",
            kwargs=dict(_preset.kwargs),
        )
