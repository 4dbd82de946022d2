"""rcforce_gym: a Gymnasium + MuJoCo benchmark for robot force control.

``import rcforce_gym`` registers ``ContactForce-v0`` (see :class:`rcforce_gym.env.ContactForceEnv`).
"""

from gymnasium.envs.registration import register, registry

from .env import ContactForceEnv, OBSERVATION_NAMES  # noqa: F401

__version__ = "0.1.0"

if "ContactForce-v0" not in registry:
    register(id="ContactForce-v0", entry_point="rcforce_gym.env:ContactForceEnv")
