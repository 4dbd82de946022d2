"""The benchmark's scenarios: the paper's section 3 and the splits that test what it leaves out.

Every scenario but the paper's runs on the rated arm (:data:`rcforce_gym.actuator.RATED_ARM`, also importable
from here).  Each :class:`Scenario` is a set of environment arguments (task, wall, actuator, sensor) and the
seeds of its episodes; :func:`default_scenarios` is the benchmark ``evaluate.py`` runs.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from typing import Any

from gymnasium.utils import seeding

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.config import make_config
from rcforce_gym.episode import draw
from rcforce_gym.tasks import START_POSITION

#: K̂e errors of the sensitivity scenario (paper §3.4), as fractions of the true 150 N/m
SENSITIVITY_ERRORS = (-0.4, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4)
QUICK_SENSITIVITY_ERRORS = (-0.4, -0.1, 0.1, 0.4)
#: The three seed ranges of the protocol.  Training draws its episodes from seeds below
#: ``DEVELOPMENT_SEED`` (each training env starts at the run's seed + its index, its generator running on);
#: the development split (seeds from ``DEVELOPMENT_SEED``, below ``HELD_OUT_SEED``) is where every decision is made: the
#: baselines' gains, the recipes' ranges, boxes and margins, the reward, the checkpoint, the anchor's
#: constants (:func:`development_scenarios`; training's validation episodes are on it too); the test split
#: (seeds from ``TEST_SEED``) gives the final numbers only (:func:`benchmark_scenarios`).
DEVELOPMENT_SEED = 500_000
TEST_SEED = 2_000_000
#: the ideal arm's held-out seeds (1 000 000 on), before this protocol: its recipes were compared on them, so no
#: split of the rated benchmark draws from them; the ideal arm's bound checks (tests/test_bounds.py,
#: benchmarks/replacement_ceiling.py) still do
HELD_OUT_SEED = 1_000_000
#: the splits a scenario belongs to: the paper's reproduction (its own fixed episodes), the test split, the
#: development split
SPLITS = ("paper", "test", "development")
#: each randomized distribution's seeds start at the split's first seed plus its offset
SEED_OFFSETS = {"randomized": 0, "randomized_tracking": 25_000, "randomized_ood": 50_000, "hardware": 100_000,
                "sensor_regulation": 150_000, "sensor_tracking": 175_000, "fixed": 200_000}  # fmt: skip
#: out-of-range split: walls stiffer and further than the training ranges (50–600 N/m, 1.1–1.25 m)
OUT_OF_RANGE = {"wall_stiffness": (600.0, 900.0), "wall_position": (1.25, 1.3)}
#: the paper's scenarios run on the ideal arm of the paper, tared for every policy (on their clean
#: sensor a tare reads exactly 0 N: the paper's numbers are those of an untared sensor, bit for bit)
PAPER_SENSOR = {"tare_force": True}
#: the sensor pipeline a scenario fixes for every policy in it (the scenario's value wins over an
#: interface's: no table compares a tared policy with an untared one)
SENSOR_PIPELINE = ("tare_force",)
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
#: around a real one; what the shipped ``ppo_memory`` agents trained on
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
HARDWARE_RANDOMIZATION = {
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

#: scenarios whose per-step records are kept for the plots
PLOTTED_GROUPS = ("regulation", "tracking", "sensitivity", "rated", "rated_tilted")
#: wall tilts (rad) of the tilted scenario.  The wall's pose is a fixture's, known: the references (fd
#: along the normal, xd along the wall) and the contact and tare checks use its normal; the force laws
#: act on the sensed force and the references alone
TILT_ANGLES = (-0.4, -0.2, 0.2, 0.4)
#: the groups of the paper's reproduction (the ideal arm, ContactForcePaper-v0's own numbers)
PAPER_GROUPS = ("regulation", "tracking", "sensitivity")
#: every scenario group of the default benchmark: the paper's, then the rated benchmark's
GROUPS = (*PAPER_GROUPS, "rated", "rated_randomized", "rated_randomized_ood", "rated_hardware", "rated_sensor",
          "rated_tilted")  # fmt: skip
#: scenario arguments that may differ between the envs of one batched core (given as per-env
#: reset options; the rest must be equal within a core): the nominal, randomized and out-of-range
#: walls of one interface share a core
PER_ENV_OPTIONS = ("task", "torque_limit", "wall_normal_angle", "randomize")


@dataclass(frozen=True)
class Scenario:
    """One evaluation setting.

    Attributes:
        name: e.g. "regulation", "sensitivity_-40", "randomized".
        group: one of ``GROUPS``.
        env_kwargs: environment arguments (task, randomize, torque limit, sensor, ...).
        seeds: one episode per seed.
        stiffness_error: K̂e = 150 (1 + error) for the policies that have an estimate; None = nominal.
        split: one of ``SPLITS``: "paper" (the paper's reproduction), "test" (the benchmark's final numbers)
            or "development" (where decisions are made).
    """

    name: str
    group: str
    env_kwargs: dict[str, Any]
    seeds: tuple[int, ...]
    stiffness_error: float | None = None
    split: str = "test"


#: what each content level of the benchmark runs: ``full`` is every scenario there is (the paper's
#: section 3 with its whole sensitivity sweep, every tilt); ``headline`` (evaluate.py's default) the
#: scenarios that rank the policies, the tilted wall at its largest angle only; ``quick`` a smoke run:
#: one episode of each of the headline's groups (regulation where a group has both tasks)
CONTENTS = ("full", "headline", "quick")
#: the scenarios of the quick run
QUICK_SCENARIOS = ("regulation", "tracking", "rated_regulation", "rated_tracking", "rated_randomized",
                   "rated_randomized_ood", "rated_hardware", "rated_sensor_regulation",
                   "rated_tilted_regulation_+0.4")  # fmt: skip
#: the tilts of the headline and quick runs: the largest angle, either way
HEADLINE_TILTS = (-0.4, 0.4)


def benchmark_scenarios(content: str = "headline", episodes: int = 50) -> list[Scenario]:
    """The scenarios of ``content`` (:data:`CONTENTS`), with ``episodes`` held-out episodes per randomized split
    (one in ``quick``)."""
    if content not in CONTENTS:
        raise ValueError(f"content must be one of {CONTENTS}, got {content!r}")
    if content == "quick":
        episodes = 1
    errors = SENSITIVITY_ERRORS if content == "full" else ()
    tilts = TILT_ANGLES if content == "full" else HEADLINE_TILTS
    held_out, ood, hardware = (split_seeds("test", d, episodes) for d in ("randomized", "randomized_ood", "hardware"))
    # the rated scenarios without a draw: one test seed (it seeds the sensor's noise where there is some)
    fixed = split_seeds("test", "fixed", 1)
    paper = PAPER_SENSOR
    scenarios = [
        Scenario("regulation", "regulation", {"task": "regulation", **paper}, (0,), split="paper"),
        Scenario("tracking", "tracking", {"task": "tracking", **paper}, (0,), split="paper"),
        *(Scenario(f"sensitivity_{round(100 * e):+d}", "sensitivity", {"task": "regulation", **paper}, (0,), e,
                   split="paper")
          for e in errors),
        Scenario("rated_regulation", "rated", {"task": "regulation", **RATED_ARM}, fixed),
        Scenario("rated_tracking", "rated", {"task": "tracking", **RATED_ARM}, fixed),
        Scenario("rated_randomized", "rated_randomized", {"task": "regulation", "randomize": True, **RATED_ARM},
                 held_out),
        Scenario("rated_randomized_ood", "rated_randomized_ood",
                 {"task": "regulation", "randomize": dict(OUT_OF_RANGE), **RATED_ARM}, ood),
        Scenario("rated_hardware", "rated_hardware",
                 {"task": "regulation", "randomize": dict(HARDWARE_RANDOMIZATION), **RATED_ARM}, hardware),
    ]  # fmt: skip
    for task in ("regulation", "tracking"):
        scenarios.append(
            Scenario(f"rated_sensor_{task}", "rated_sensor", {"task": task, **RATED_ARM, **REALISTIC_SENSOR}, fixed)
        )
        for angle in tilts:
            scenarios.append(
                Scenario(f"rated_tilted_{task}_{angle:+.1f}", "rated_tilted",
                         {"task": task, "wall_normal_angle": angle, **RATED_ARM}, fixed)
            )  # fmt: skip
    if content == "quick":
        scenarios = [s for s in scenarios if s.name in QUICK_SCENARIOS]
    return scenarios


def split_seeds(split: str, distribution: str, episodes: int) -> tuple[int, ...]:
    """The first ``episodes`` seeds of ``distribution`` (a key of :data:`SEED_OFFSETS`) in ``split`` ("test" or
    "development")."""
    first = {"test": TEST_SEED, "development": DEVELOPMENT_SEED}.get(split)
    if first is None:
        raise ValueError(f"split must be 'test' or 'development', got {split!r}")
    if distribution not in SEED_OFFSETS:
        raise ValueError(f"distribution must be one of {sorted(SEED_OFFSETS)}, got {distribution!r}")
    if not 1 <= episodes <= 25_000:
        raise ValueError(f"episodes must be in [1, 25000] (a distribution's seed range), got {episodes!r}")
    start = first + SEED_OFFSETS[distribution]
    return tuple(range(start, start + episodes))


#: the development split's distributions: the rated arm's randomized walls (both tasks), the out-of-range
#: walls, the randomized hardware, and the realistic sensor loop on randomized walls (both tasks)
DEVELOPMENT_GROUPS = ("rated_randomized", "rated_randomized_ood", "rated_hardware", "rated_sensor")


def development_scenarios(episodes: int = 8) -> list[Scenario]:
    """The development split: ``episodes`` episodes of each distribution of the rated benchmark on development
    seeds (disjoint from training's and the test split's).  Its scenarios are named ``dev_`` + the test
    split's; tracking on randomized walls and the realistic sensor on randomized walls are here too, so
    that a choice made here sees both tasks and the sensor loop (the tilted wall is the test split's alone)."""
    rated = RATED_ARM
    seeds = functools.partial(split_seeds, "development", episodes=episodes)
    return [
        Scenario("dev_rated_randomized", "rated_randomized", {"task": "regulation", "randomize": True, **rated},
                 seeds("randomized"), split="development"),
        Scenario("dev_rated_randomized_tracking", "rated_randomized",
                 {"task": "tracking", "randomize": True, **rated}, seeds("randomized_tracking"), split="development"),
        Scenario("dev_rated_randomized_ood", "rated_randomized_ood",
                 {"task": "regulation", "randomize": dict(OUT_OF_RANGE), **rated}, seeds("randomized_ood"),
                 split="development"),
        Scenario("dev_rated_hardware", "rated_hardware",
                 {"task": "regulation", "randomize": dict(HARDWARE_RANDOMIZATION), **rated}, seeds("hardware"),
                 split="development"),
        *(Scenario(f"dev_rated_sensor_{task}", "rated_sensor",
                   {"task": task, "randomize": True, **rated, **REALISTIC_SENSOR}, seeds(f"sensor_{task}"),
                   split="development")
          for task in ("regulation", "tracking")),
    ]  # fmt: skip


def default_scenarios(episodes: int = 10, quick: bool = False) -> list[Scenario]:
    """Every scenario (the ``full`` content), with a shorter sensitivity sweep and ``episodes`` per split
    when ``quick``: the benchmark's whole set, as small tests use it."""
    scenarios = benchmark_scenarios("full", episodes)
    if quick:
        keep = {f"sensitivity_{round(100 * e):+d}" for e in QUICK_SENSITIVITY_ERRORS}
        scenarios = [s for s in scenarios if s.group != "sensitivity" or s.name in keep]
    return scenarios


@functools.lru_cache(maxsize=64)
def _config_of(key: str):
    return make_config(**json.loads(key))


def drawn_parameters(env_kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """The physical parameters of the episode that ``reset(seed=seed)`` starts in an env made with
    ``env_kwargs`` (its scenario's arguments): the env's own draw, on the generator the seed starts
    (what an oracle is told; tests hold it to the env's)."""
    config = _config_of(json.dumps(env_kwargs, sort_keys=True))
    values, _ = draw(seeding.np_random(int(seed))[0], config.ranges, config.fixed, START_POSITION)
    return values
