"""The benchmark's scenarios: the paper's section 3 and the splits that test what it leaves out.

Every scenario but the paper's runs on the rated arm (:data:`rcforce_gym.actuator.RATED_ARM`, also importable
from here).  Each :class:`Scenario` is a set of environment arguments (task, wall, actuator, sensor) and the
seeds of its episodes; :func:`default_scenarios` is the benchmark ``evaluate.py`` runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.config import config_of
from rcforce_gym.episode import seeded_draw
from rcforce_gym.protocol.distributions import REALISTIC_SENSOR, rated_env_kwargs
from rcforce_gym.protocol.splits import split_seeds

#: K̂e errors of the sensitivity scenario (paper §3.4), as fractions of the true 150 N/m
SENSITIVITY_ERRORS = (-0.4, -0.3, -0.2, -0.1, 0.1, 0.2, 0.3, 0.4)
QUICK_SENSITIVITY_ERRORS = (-0.4, -0.1, 0.1, 0.4)
#: the paper's scenarios run on the ideal arm of the paper, tared for every policy (on their clean
#: sensor a tare reads exactly 0 N: the paper's numbers are those of an untared sensor, bit for bit)
PAPER_SENSOR = {"tare_force": True}
#: the sensor pipeline a scenario fixes for every policy in it (the scenario's value wins over an
#: interface's: no table compares a tared policy with an untared one)
SENSOR_PIPELINE = ("tare_force",)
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


#: the randomized scenarios of the rated benchmark and their distributions
#: (:data:`rcforce_gym.protocol.distributions.RATED_DISTRIBUTIONS`)
RANDOMIZED_SCENARIOS = {"rated_randomized": "randomized", "rated_randomized_ood": "randomized_ood",
                        "rated_hardware": "hardware"}  # fmt: skip


def rated_scenarios(split: str, episodes: int, tilts=TILT_ANGLES, prefix: str = "") -> list[Scenario]:
    """The rated benchmark's scenarios on ``split``'s seeds ("test" or "development"), named ``prefix`` + their
    name: each randomized split with ``episodes`` episodes, each fixed scenario (the nominal wall, the realistic
    sensor, each wall tilt of ``tilts``) with one seed of the split's (it seeds the sensor's noise and drift
    where there are some)."""
    fixed = split_seeds(split, "fixed", 1)
    scenarios = [
        Scenario("rated_regulation", "rated", {"task": "regulation", **RATED_ARM}, fixed),
        Scenario("rated_tracking", "rated", {"task": "tracking", **RATED_ARM}, fixed),
        *(Scenario(name, name, rated_env_kwargs(d), split_seeds(split, d, episodes))
          for name, d in RANDOMIZED_SCENARIOS.items()),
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
    return [Scenario(prefix + s.name, s.group, s.env_kwargs, s.seeds, split=split) for s in scenarios]


def benchmark_scenarios(content: str = "headline", episodes: int = 50) -> list[Scenario]:
    """The scenarios of ``content`` (:data:`CONTENTS`), with ``episodes`` held-out episodes per randomized split
    (one in ``quick``)."""
    if content not in CONTENTS:
        raise ValueError(f"content must be one of {CONTENTS}, got {content!r}")
    if content == "quick":
        episodes = 1
    errors = SENSITIVITY_ERRORS if content == "full" else ()
    tilts = TILT_ANGLES if content == "full" else HEADLINE_TILTS
    paper = PAPER_SENSOR
    scenarios = [
        Scenario("regulation", "regulation", {"task": "regulation", **paper}, (0,), split="paper"),
        Scenario("tracking", "tracking", {"task": "tracking", **paper}, (0,), split="paper"),
        *(Scenario(f"sensitivity_{round(100 * e):+d}", "sensitivity", {"task": "regulation", **paper}, (0,), e,
                   split="paper")
          for e in errors),
        *rated_scenarios("test", episodes, tilts),
    ]  # fmt: skip
    if content == "quick":
        scenarios = [s for s in scenarios if s.name in QUICK_SCENARIOS]
    return scenarios


#: the development split's prefix: the twin of test scenario NAME is ``dev_NAME``
DEVELOPMENT_PREFIX = "dev_"
#: the development split's distributions beyond the test split's twins: tracking on randomized walls, and the
#: realistic sensor loop on randomized walls (both tasks), so that a choice made here also sees both tasks and
#: the sensor loop on drawn walls
DEVELOPMENT_EXTRAS = {"randomized_tracking": ("dev_rated_randomized_tracking", "rated_randomized"),
                      "sensor_regulation": ("dev_rated_randomized_sensor_regulation", "rated_sensor"),
                      "sensor_tracking": ("dev_rated_randomized_sensor_tracking", "rated_sensor")}  # fmt: skip


def development_scenarios(episodes: int = 8) -> list[Scenario]:
    """The development split, where every decision is made: the twin of every test scenario of the rated
    benchmark (``full``: every tilt), named ``dev_`` + its name, with the same distribution on development
    seeds (disjoint from training's and the test split's; a fixed scenario's twin differs in its noise and
    drift seeds only), ``episodes`` episodes per randomized split; then :data:`DEVELOPMENT_EXTRAS`."""
    twins = rated_scenarios("development", episodes, TILT_ANGLES, DEVELOPMENT_PREFIX)
    extras = [
        Scenario(name, group, rated_env_kwargs(d), split_seeds("development", d, episodes), split="development")
        for d, (name, group) in DEVELOPMENT_EXTRAS.items()
    ]
    return twins + extras


def default_scenarios(episodes: int = 10, quick: bool = False) -> list[Scenario]:
    """Every scenario (the ``full`` content), with a shorter sensitivity sweep and ``episodes`` per split
    when ``quick``: the benchmark's whole set, as small tests use it."""
    scenarios = benchmark_scenarios("full", episodes)
    if quick:
        keep = {f"sensitivity_{round(100 * e):+d}" for e in QUICK_SENSITIVITY_ERRORS}
        scenarios = [s for s in scenarios if s.group != "sensitivity" or s.name in keep]
    return scenarios


def drawn_parameters(env_kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """The physical parameters of the episode that ``reset(seed=seed)`` starts in an env made with
    ``env_kwargs`` (its scenario's arguments): the env's own draw (:func:`rcforce_gym.episode.episode_draw`), on
    the generator the seed starts (what an oracle is told; tests hold it to the env's)."""
    return seeded_draw(config_of(env_kwargs), seed)
