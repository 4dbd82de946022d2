"""rcforce_gym: a Gymnasium + MuJoCo benchmark for robot force control.

``import rcforce_gym`` registers ``ContactForce-v0``: ``gymnasium.make`` gives the single env
(:class:`rcforce_gym.env.ContactForceEnv`), ``gymnasium.make_vec`` the native vector env
(:class:`rcforce_gym.vector.ContactForceVectorEnv`), both faces of one batched core.
"""

from gymnasium.envs.registration import register, registry

from .core import LOOP_OBSERVATION_NAMES, OBSERVATION_NAMES  # noqa: F401
from .env import ContactForceEnv  # noqa: F401
from .vector import ContactForceVectorEnv  # noqa: F401

__version__ = "0.2.0"

if "ContactForce-v0" not in registry:
    register(
        id="ContactForce-v0",
        entry_point="rcforce_gym.env:ContactForceEnv",
        vector_entry_point="rcforce_gym.vector:ContactForceVectorEnv",
    )
