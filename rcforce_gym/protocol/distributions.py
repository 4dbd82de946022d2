"""The rated benchmark's distributions, each defined once: the ranges they draw and, by name, the env
arguments of each (:data:`RATED_DISTRIBUTIONS`).  The test split, the development split
(:mod:`rcforce_gym.protocol.scenarios`) and training's conditions (:mod:`rcforce_gym.training.config`) are
built from them."""

from __future__ import annotations

import copy
from typing import Any

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.episode import DEFAULT_RANDOMIZATION

#: out-of-range split: walls stiffer and further than the training ranges (50–600 N/m, 1.1–1.25 m)
OUT_OF_RANGE = {"wall_stiffness": (600.0, 900.0), "wall_position": (1.25, 1.3)}
#: the realistic sensor and control rate of the ``rated_sensor`` scenarios, each a representative value:
REALISTIC_SENSOR = {
    # the external-control rate of common industrial arm interfaces (Universal Robots' RTDE runs
    # at 500 Hz on the e-Series; KUKA's RSI at 250 Hz, Franka's FCI at 1 kHz)
    "control_frequency": 500.0,
    # one control cycle between the F/T sensor's sample and the controller (bus latency)
    "sensor_delay": 1,
    # the anti-noise low-pass of the sensor's electronics, of the order of 100 Hz–1 kHz
    "force_filter_hz": 200.0,
    # white noise of about the resolution of a small 6-axis F/T sensor (hundredths of a newton)
    "force_noise_std": 0.05,
    # the offset at the start, about 0.1 % of a 20 N full scale; the tare removes it
    "force_bias": (0.02, -0.01),
    # and its drift, which the tare does not follow after contact: 0.01 N/s, 0.02 N over a regulation
    # episode (0.1 % of its 20 N target; a choice of the order of the noise, uncited: docs/benchmark.md)
    "force_drift": (0.01, -0.005),
}

#: the randomized hardware of the ideal arm's benchmark (the held-out split before the rated arm): the
#: training walls (docs/design.md §3) on a sensor loop and an actuator drawn per episode, each range
#: around a real one; what the shipped ``ppo_memory`` agents trained on (training's "hardware" conditions)
IDEAL_ARM_HARDWARE_RANDOMIZATION = {
    # the walls, targets and starts of training and of the randomized split
    "wall_position": (1.1, 1.25),
    "wall_stiffness": (50.0, 600.0),
    "force_target": (10.0, 20.0),
    "start_offset": 0.05,
    # 0–2 control periods between the F/T sample and the controller (a fieldbus cycle or two at 1 kHz)
    "sensor_delay": (0, 2),
    # the selectable low-pass of F/T sensor electronics, of the order of 100 Hz–1 kHz
    "force_filter_hz": (100.0, 1000.0),
    # the offset at the start, up to 0.25 % of a 20 N full scale per axis (the tare removes it)
    "force_bias": (-0.05, 0.05),
    # white noise up to about the resolution of a small 6-axis F/T sensor (hundredths of a newton)
    "force_noise_std": (0.0, 0.05),
    # joint torque ratings of the order of collaborative arms' (Franka Panda's 87 N m, KUKA LBR iiwa 14's
    # base joints 320 N m)
    "torque_limit": (100.0, 400.0),
}
#: the rated_hardware split: the ideal arm's walls and sensor loop (its torque limits give way to the rated
#: drives') with the offset's drift and the arm drawn per episode (the servo, the laws and the observation
#: keep the nominal arm):
RATED_HARDWARE_RANDOMIZATION = {
    **{k: v for k, v in IDEAL_ARM_HARDWARE_RANDOMIZATION.items() if k != "torque_limit"},
    # the offset's drift, up to 0.02 N/s per axis (a choice, uncited: up to 0.04 N over the split's 2 s
    # regulation episodes)
    "force_drift": (-0.02, 0.02),
    # the arm the servo does not know (choices, wider than robosuite's DomainRandomizationWrapper defaults of
    # ±2 % mass and inertia, ±0.05 N m friction loss, ±0.01 N m s/rad damping): up to 0.5 kg at the wrist
    # (half a link), links ±10 %, the rated Coulomb friction halved to doubled (Gaz et al.'s Coulomb
    # amplitudes spread ×2.3 over the Panda's joints 1–4), viscous friction up to 0.1 N m s/rad (0.26 N m
    # at the rated speed), the drives' torque constant ±10 %
    "payload": (0.0, 0.5),
    "link_mass_scale": (0.9, 1.1),
    "friction_scale": (0.5, 2.0),
    "viscous_friction": (0.0, 0.1),
    "torque_constant_scale": (0.9, 1.1),
}
#: training's sensor loop, randomized around the evaluation's (:data:`REALISTIC_SENSOR`) on the walls,
#: targets, starts and noise of ``randomize=True`` (:data:`rcforce_gym.episode.DEFAULT_RANDOMIZATION`)
SENSOR_RANDOMIZATION = {
    **DEFAULT_RANDOMIZATION,
    "sensor_delay": (0, 2),
    "force_filter_hz": (100.0, 1000.0),
    "force_noise_std": (0.0, 0.1),
    "force_bias": (-0.02, 0.02),
}
#: the same on the rated arm, its offset drifting as the rated hardware's
RATED_SENSOR_RANDOMIZATION = {**SENSOR_RANDOMIZATION, "force_drift": (-0.02, 0.02)}

#: the rated benchmark's randomized distributions by name (the keys of
#: :data:`rcforce_gym.protocol.splits.SEED_OFFSETS` but "fixed"): the env arguments of each, on the rated arm
#: (:data:`rcforce_gym.actuator.RATED_ARM`): the randomized walls of both tasks, the out-of-range walls, the
#: randomized hardware, and the realistic sensor loop on randomized walls (both tasks)
RATED_DISTRIBUTIONS: dict[str, dict[str, Any]] = {
    "randomized": {"task": "regulation", "randomize": True, **RATED_ARM},
    "randomized_tracking": {"task": "tracking", "randomize": True, **RATED_ARM},
    "randomized_ood": {"task": "regulation", "randomize": OUT_OF_RANGE, **RATED_ARM},
    "hardware": {"task": "regulation", "randomize": RATED_HARDWARE_RANDOMIZATION, **RATED_ARM},
    "sensor_regulation": {"task": "regulation", "randomize": True, **RATED_ARM, **REALISTIC_SENSOR},
    "sensor_tracking": {"task": "tracking", "randomize": True, **RATED_ARM, **REALISTIC_SENSOR},
}


def rated_env_kwargs(distribution: str) -> dict[str, Any]:
    """A fresh copy of the env arguments of ``distribution`` (a key of :data:`RATED_DISTRIBUTIONS`)."""
    return copy.deepcopy(RATED_DISTRIBUTIONS[distribution])
