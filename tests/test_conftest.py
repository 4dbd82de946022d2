"""The tests' own helpers: the few-ulps comparison and the shipped agents' check."""

import math

import numpy as np
from conftest import SHIPPED_AGENTS, shipped_agents, within_ulps


def test_within_ulps_tells_a_last_bit_from_a_real_difference():
    x = 0.056234132519034905
    assert within_ulps(x, math.nextafter(x, 1.0)) and within_ulps(x, x + 4 * math.ulp(x))
    assert not within_ulps(x, x + 5 * math.ulp(x)) and not within_ulps(x, x * (1 + 1e-12))
    assert within_ulps(0.0, -0.0) and within_ulps(math.inf, math.inf) and not within_ulps(math.inf, 1e308)
    assert not within_ulps(math.nan, math.nan) and not within_ulps(1.0, -1.0)
    big = np.array([1e6, 3.0, 0.0])
    assert within_ulps(big, big + 2 * np.spacing(big)) and not within_ulps(big, big + [0.0, 1e-9, 0.0])


def test_the_shipped_agents_are_every_one_the_repository_ships():
    assert len(SHIPPED_AGENTS) == 12 and sorted(shipped_agents()) == sorted(SHIPPED_AGENTS)
