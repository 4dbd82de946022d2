"""The training conditions: the mixtures of env arguments a run trains on (``--conditions``), each condition a share
of the run's envs, on training seeds."""

from __future__ import annotations

from typing import Any

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.episode import DEFAULT_RANDOMIZATION
from rcforce_gym.protocol.distributions import (
    IDEAL_ARM_HARDWARE_RANDOMIZATION,
    RATED_SENSOR_RANDOMIZATION,
    REALISTIC_SENSOR,
    SENSOR_RANDOMIZATION,
    rated_env_kwargs,
)

#: training conditions: (name, share of the envs, env arguments); the walls, targets, starts and noise
#: of ``randomize=True`` (the evaluation holds out its own seeds)
CONDITIONS: dict[str, list[tuple[str, float, dict[str, Any]]]] = {
    "all": [
        ("regulation", 0.3, {"task": "regulation", "randomize": DEFAULT_RANDOMIZATION}),
        ("tracking", 0.3, {"task": "tracking", "randomize": DEFAULT_RANDOMIZATION}),
        (
            "torque_limited_regulation",
            0.1,
            {"task": "regulation", "randomize": DEFAULT_RANDOMIZATION, "torque_limit": 100.0},
        ),
        (
            "torque_limited_tracking",
            0.1,
            {"task": "tracking", "randomize": DEFAULT_RANDOMIZATION, "torque_limit": 100.0},
        ),
        (
            "sensor_regulation",
            0.1,
            {"task": "regulation", "randomize": SENSOR_RANDOMIZATION, "control_frequency": 500.0},
        ),
        ("sensor_tracking", 0.1, {"task": "tracking", "randomize": SENSOR_RANDOMIZATION, "control_frequency": 500.0}),
    ],
}
#: "hardware": every condition of "all" and the ideal arm's randomized hardware (what the shipped ``ppo_memory``
#: agents trained on), the clean walls' share given to it
CONDITIONS["hardware"] = [
    (name, share - 0.1 if name in ("regulation", "tracking") else share, kw) for name, share, kw in CONDITIONS["all"]
] + [("randomized_hardware", 0.2, {"task": "regulation", "randomize": IDEAL_ARM_HARDWARE_RANDOMIZATION})]


#: the realistic sensor loop's control rate on the rated arm (training's sensor conditions draw the loop around it)
_RATED_SENSOR = {"control_frequency": REALISTIC_SENSOR["control_frequency"], **RATED_ARM}
#: "rated": the rated benchmark's distributions (:data:`rcforce_gym.protocol.distributions.RATED_DISTRIBUTIONS`)
#: on training seeds, every one on the rated arm: both tasks on randomized walls (``randomize=True``'s ranges
#: spelt out), the realistic sensor loop randomized around the evaluation's (its offset drifting), and the
#: randomized hardware (the loop, the drift and the arm drawn: the rated benchmark's own ranges)
CONDITIONS["rated"] = [
    ("rated_regulation", 0.25, {**rated_env_kwargs("randomized"), "randomize": DEFAULT_RANDOMIZATION}),
    ("rated_tracking", 0.25, {**rated_env_kwargs("randomized_tracking"), "randomize": DEFAULT_RANDOMIZATION}),
    ("rated_sensor_regulation", 0.1, {"task": "regulation", "randomize": RATED_SENSOR_RANDOMIZATION, **_RATED_SENSOR}),
    ("rated_sensor_tracking", 0.1, {"task": "tracking", "randomize": RATED_SENSOR_RANDOMIZATION, **_RATED_SENSOR}),
    ("rated_hardware", 0.3, rated_env_kwargs("hardware")),
]
#: "rated_tilted": "rated" with tilted walls (the normal drawn within ±0.45 rad, past the test split's ±0.4; both tasks,
#: the randomized walls) taking a fifth of the envs from the clean walls, so that a correction meets the walls whose
#: normal its law is not told (hybrid's selection is the nominal +x)
_TILTS = {"randomize": {**DEFAULT_RANDOMIZATION, "wall_normal_angle": (-0.45, 0.45)}}
CONDITIONS["rated_tilted"] = [
    (name, share - 0.1 if name in ("rated_regulation", "rated_tracking") else share, kw)
    for name, share, kw in CONDITIONS["rated"]
] + [
    ("rated_tilted_regulation", 0.1, {**rated_env_kwargs("randomized"), **_TILTS}),
    ("rated_tilted_tracking", 0.1, {**rated_env_kwargs("randomized_tracking"), **_TILTS}),
]
