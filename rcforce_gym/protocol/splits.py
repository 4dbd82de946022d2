"""The protocol's seed ranges: training's, the development split's and the test split's, and each
randomized distribution's seeds within a split."""

from __future__ import annotations

#: The three seed ranges of the protocol.  Training draws its episodes from seeds below
#: ``DEVELOPMENT_SEED`` (each training env starts at the run's seed + its index, its generator running on);
#: the development split (seeds from ``DEVELOPMENT_SEED``, below ``HELD_OUT_SEED``) is where every decision is made: the
#: baselines' gains, the recipes' ranges, boxes and margins, the reward, the checkpoint, the anchor's
#: constants (:func:`rcforce_gym.protocol.scenarios.development_scenarios`; training's validation episodes are on
#: it too); the test split (seeds from ``TEST_SEED``) gives the final numbers only
#: (:func:`rcforce_gym.protocol.scenarios.benchmark_scenarios`).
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
