"""rcforce_gym: a Gymnasium + MuJoCo benchmark for robot force control.

``import rcforce_gym`` registers ``ContactForce-v0`` and its presets (:mod:`rcforce_gym.presets`):
``gymnasium.make`` gives the single env (:class:`rcforce_gym.env.ContactForceEnv`),
``gymnasium.make_vec`` the native vector env (:class:`rcforce_gym.vector.ContactForceVectorEnv`),
and :class:`rcforce_gym.sb3.ContactForceSB3VecEnv` is the same core as an SB3 ``VecEnv``.

The modules, by job: the faces ``env``, ``vector`` and ``sb3`` share ``spaces``, the first two ``faces``
too (setup, rendering, action maps); configuration is ``validators`` (the argument types), ``arguments`` (every argument, defined
once), ``episode`` (the per-episode physical parameters and their randomization) and ``config`` (the validated
bundle, ``EnvConfig``); the simulation is ``core`` and its ``kernels`` over the stages ``actions``, ``control``,
``physics``, ``sensor``, ``tasks``, ``reward`` and ``observation`` (compiled by ``_jit``); ``presets``, ``rendering``,
``reference``, ``compile`` and ``zoo`` do the rest, and the subpackages ``agents``, ``evaluation`` and ``training``.
"""

from .env import ContactForceEnv
from .observation import LOOP_OBSERVATION_NAMES, OBSERVATION_NAMES
from .presets import PRESETS, register_ids
from .vector import ContactForceVectorEnv

__version__ = "0.3.0"
__all__ = ["LOOP_OBSERVATION_NAMES", "OBSERVATION_NAMES", "PRESETS", "ContactForceEnv", "ContactForceVectorEnv"]

register_ids()
