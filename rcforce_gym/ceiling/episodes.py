"""The episodes the ceiling covers: every test-split scenario of the rated benchmark (the ``full`` content but the
paper's: each fixed scenario, every tilt of the tilted wall, and the first episodes of each randomized split), and
how a replay runs them (their arguments whole, with raw joint torques at every control step)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from rcforce_gym.protocol.scenarios import Scenario, benchmark_scenarios

#: episodes of each randomized split the default run covers (their first seeds): what fits the 15 min budget
RANDOMIZED_EPISODES = 10
#: the interface a replay drives: raw joint torques, one control step per step (the scenario's arguments are
#: kept whole: task, wall, actuator, sensor pipeline, control rate)
REPLAY_INTERFACE = {"action_mode": "torque", "torque_base": "none", "frame_skip": 1}


@dataclass(frozen=True)
class Episode:
    """One held-out episode: a scenario and one of its seeds."""

    scenario: Scenario
    seed: int

    @property
    def key(self) -> tuple[str, int]:
        return (self.scenario.name, int(self.seed))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The replay's env arguments: the scenario's whole, with raw torques at every control step."""
        return {**self.scenario.env_kwargs, **REPLAY_INTERFACE}


def covered_scenarios(episodes: int = RANDOMIZED_EPISODES) -> list[Scenario]:
    """The test split's scenarios of the ``full`` benchmark (the rated ones: the paper's are its own split), each
    randomized split with its first ``episodes`` seeds."""
    if not 1 <= int(episodes) <= 25_000:
        raise ValueError(f"episodes must be in [1, 25000], got {episodes!r}")
    return [s for s in benchmark_scenarios("full", int(episodes)) if s.split == "test"]


def episodes_of(scenarios: Iterable[Scenario]) -> list[Episode]:
    return [Episode(s, int(seed)) for s in scenarios for seed in s.seeds]
