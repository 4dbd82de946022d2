"""The metrics module against signals whose answers are known by hand."""

import numpy as np
import pytest

from rcforce_gym.evaluation.claims import CLAIMS, COMPARISONS, paper_claims
from rcforce_gym.evaluation.metrics import (
    METRIC_NAMES,
    RECORD_STEP_ARRAYS,
    episode_metrics,
    make_record,
    record_from_infos,
    settling_time,
)
from rcforce_gym.evaluation.statistics import aggregate, bootstrap_interval, paired_relative_difference

DT = 1e-3


def _record(t, f, fd, y=None, yd=None, tau=None, contact=None, normal=(1.0, 0.0)):
    """A record of the normal force f, fd and the tangential coordinates y, yd on a wall of ``normal``."""
    n = t.size
    y = np.zeros(n) if y is None else y
    yd = np.zeros(n) if yd is None else yd
    normal = np.asarray(normal, dtype=float)
    tangent = np.array([-normal[1], normal[0]])
    return make_record(
        t,
        np.outer(f, normal),
        np.outer(fd, normal),
        np.outer(np.ones(n), normal) + np.outer(y, tangent),
        np.outer(np.ones(n), normal) + np.outer(yd, tangent),
        np.zeros((n, 2)) if tau is None else tau,
        f > 0.1 if contact is None else contact,
        np.zeros(n, bool),
        False,
        normal,
    )


def second_order_step(zeta=0.3, wn=20.0, tc=0.2, target=20.0, duration=2.0):
    """f = 0 before tc, then the unit-step response of a second-order system scaled by target."""
    t = np.arange(0, duration + DT / 2, DT)
    s = np.clip(t - tc, 0, None)
    wd = wn * np.sqrt(1 - zeta**2)
    phi = np.arccos(zeta)
    step = 1 - np.exp(-zeta * wn * s) * np.sin(wd * s + phi) / np.sqrt(1 - zeta**2)
    f = np.where(t >= tc, target * step, 0.0)
    fd = np.where(t >= tc, target, 0.0)
    return t, f, fd


def test_second_order_step_overshoot_and_settling():
    zeta, wn, tc = 0.3, 20.0, 0.2
    t, f, fd = second_order_step(zeta, wn, tc)
    # the first sample of contact has f = 0 (< threshold), so contact is sensed one step later
    m = episode_metrics(_record(t, f, fd, contact=t >= tc))
    expected_overshoot = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))  # 37.23 %
    assert m["overshoot_pct"] == pytest.approx(expected_overshoot, rel=1e-3)
    assert m["peak_force_N"] == pytest.approx(20 * (1 + expected_overshoot / 100), rel=1e-3)
    assert m["contact_time_s"] == pytest.approx(tc, abs=DT)
    # settling into ±2 %: the last time the envelope-bounded response leaves the band
    err = np.abs(f - fd)
    outside = np.nonzero((err > 0.02 * 20) & (t >= tc))[0]
    assert m["settling_time_s"] == pytest.approx(t[outside[-1] + 1] - tc, abs=1e-12)
    # and the exponential envelope bounds it: −ln(0.02 √(1−ζ²))/(ζ ωn) = 0.66 s
    envelope = -np.log(0.02 * np.sqrt(1 - zeta**2)) / (zeta * wn)
    assert 0.7 * envelope < m["settling_time_s"] <= envelope
    # the steady-state window starts 1.6 s after contact: the envelope there bounds the mean error
    assert abs(m["steady_state_error_N"]) < 20 * np.exp(-zeta * wn * 1.6) / np.sqrt(1 - zeta**2)
    assert m["force_error_1s_N"] == pytest.approx(abs(fd - f)[np.searchsorted(t, tc + 1.0 - DT / 2)], abs=1e-12)


@pytest.mark.parametrize("normal", [(1.0, 0.0), (np.cos(0.4), np.sin(0.4))])
def test_sinusoid_rms_errors_in_the_walls_frame(normal):
    """The same signals on the paper's wall and on a wall tilted 0.4 rad give the same metrics."""
    t = np.arange(0, 4 + DT / 2, DT)
    fd = np.full(t.size, 20.0)
    f = 20.0 + 3.0 * np.sin(2 * np.pi * 1.0 * t)  # contact from the start
    y, yd = 0.01 * np.sin(2 * np.pi * 0.5 * t), np.zeros(t.size)
    m = episode_metrics(_record(t, f, fd, y=y, yd=yd, normal=normal))
    assert m["rms_force_error_N"] == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
    assert m["rms_tangential_error_m"] == pytest.approx(0.01 / np.sqrt(2), rel=1e-3)
    assert m["overshoot_pct"] == pytest.approx(100 * 3 / 20, rel=1e-6)


def test_a_signal_that_never_settles():
    t = np.arange(0, 2 + DT / 2, DT)
    fd = np.full(t.size, 20.0)
    f = 20.0 + 2.0 * np.sin(2 * np.pi * 3 * t)  # ±10 % forever
    m = episode_metrics(_record(t, f, fd))
    assert m["settling_time_s"] is None
    assert settling_time(t, f, fd, 0) is None


def test_an_episode_with_no_contact():
    t = np.arange(0, 2 + DT / 2, DT)
    m = episode_metrics(_record(t, np.zeros(t.size), np.zeros(t.size), y=np.full(t.size, 0.1)))
    for key in (
        "contact_time_s",
        "peak_force_N",
        "overshoot_pct",
        "force_error_1s_N",
        "settling_time_s",
        "steady_state_error_N",
        "rms_force_error_N",
    ):
        assert m[key] is None, key
    assert m["contact_losses"] == 0 and m["rms_tangential_error_m"] == pytest.approx(0.1)
    assert set(m) == set(METRIC_NAMES)


def test_torque_effort_contact_losses_and_clipping():
    t = np.arange(0, 1 + DT / 2, DT)
    tau = np.tile([3.0, -4.0], (t.size, 1))
    contact = np.ones(t.size, bool)
    contact[[300, 301, 700]] = False  # two losses
    rec = _record(t, np.full(t.size, 20.0), np.full(t.size, 20.0), tau=tau, contact=contact)
    rec["clipped"][1:101] = True
    m = episode_metrics(rec)
    assert m["peak_torque_Nm"] == 4.0
    assert m["effort_N2m2s"] == pytest.approx(25.0 * t.size * DT)
    assert m["contact_losses"] == 2
    assert m["clipped_fraction"] == pytest.approx(100 / (t.size - 1))


def test_record_from_infos_expands_substeps_and_aggregate_skips_none():
    base = dict(
        force_true=np.array([0.0, 0]),
        force_desired=np.zeros(2),
        position=np.ones(2),
        position_desired=np.ones(2),
        torque=np.zeros(2),
        contact=False,
        clipped=False,
    )
    infos = [dict(base, time=0.0), dict(base, time=0.002, substeps=[dict(base, time=0.001), dict(base, time=0.002)])]
    rec = record_from_infos(infos)
    assert np.allclose(rec["time"], [0.0, 0.001, 0.002])
    agg = aggregate([{"overshoot_pct": 1.0}, {"overshoot_pct": None}, {"overshoot_pct": 3.0}])
    assert agg["overshoot_pct"]["mean"] == 2.0 and agg["overshoot_pct"]["n"] == 2


def test_paired_relative_difference_is_exact_for_a_uniform_ratio_and_names_bad_shapes():
    walls = np.linspace(0.4, 2.0, 50)  # a reference whose error varies 5x from wall to wall
    estimate, low, high = paired_relative_difference(0.9 * np.tile(walls, (3, 1)), walls)
    assert estimate == pytest.approx(-0.1, abs=1e-12) and low == pytest.approx(-0.1, abs=1e-12)
    assert high == pytest.approx(-0.1, abs=1e-12)
    assert paired_relative_difference([[1.0]], [2.0]) == (-0.5, None, None)
    with pytest.raises(ValueError, match=r"\(seeds, episodes\).*\(3, 4\) and \(5,\)"):
        paired_relative_difference(np.ones((3, 4)), np.ones(5))
    with pytest.raises(ValueError, match="positive mean"):
        paired_relative_difference(np.ones((1, 2)), np.array([1.0, np.nan]))


def test_pairing_resolves_a_difference_that_the_separate_intervals_do_not():
    """5 % better on every wall, walls spread 5x: the two means' own intervals overlap, the paired one
    excludes 0 and contains the true −5 %."""
    rng = np.random.default_rng(3)
    walls = rng.uniform(0.4, 2.0, 50)
    learned = 0.95 * walls * (1.0 + 0.01 * rng.standard_normal((3, 50)))
    estimate, low, high = paired_relative_difference(learned, walls)
    assert low < estimate < high < 0.0 and low < -0.05 < high
    learned_low, learned_high = bootstrap_interval(learned.mean(axis=0))
    reference_low, reference_high = bootstrap_interval(walls)
    assert learned_high > reference_low and reference_high > learned_low  # unpaired: no verdict


def test_the_bootstrap_interval_is_scipys_percentile_bootstrap():
    """The report's interval is scipy.stats.bootstrap's percentile method (same seeded resamples), written
    out so that the reports need not import scipy: the two agree to 1e-12 relative on skewed samples of
    every size the reports meet (2 seeds to 150 pairs), and at other confidence levels."""
    from scipy import stats

    gen = np.random.default_rng(11)
    for n in (2, 3, 5, 50, 150):
        for confidence in (0.9, 0.95):
            values = gen.lognormal(size=n)
            ref = stats.bootstrap((values,), np.mean, confidence_level=confidence, n_resamples=2000,
                                  method="percentile", rng=np.random.default_rng(0))  # fmt: skip
            low, high = bootstrap_interval(values, confidence)
            np.testing.assert_allclose([low, high], [ref.confidence_interval.low, ref.confidence_interval.high],
                                       rtol=1e-12)  # fmt: skip


def test_a_record_carries_every_step_array_one_entry_per_control_step():
    t = np.arange(0, 0.5, DT)
    rec = _record(t, np.full(t.size, 5.0), np.full(t.size, 5.0))
    assert all(len(rec[key]) == t.size for key in RECORD_STEP_ARRAYS)


def _claim_rows(parallel_overshoot, rc_overshoot, rc_terminated=False):
    """A parallel and an RC regulation episode with the given overshoots (%), the rest fixed."""

    def row(policy, overshoot, terminated):
        metrics = dict.fromkeys(METRIC_NAMES, 1.0)
        metrics.update(overshoot_pct=overshoot, terminated=float(terminated))
        return {"policy": policy, "scenario": "regulation", "group": "regulation", "seed": 0, **metrics}

    return [row("parallel", parallel_overshoot, False), row("reaction_compensation", rc_overshoot, rc_terminated)]


def test_the_claims_table_holds_a_claim_at_its_threshold_and_names_why_one_is_unmeasured():
    """(A − B)/A = 0.47 meets §3.2's 47 % (>=), a hair less does not; a terminated RC episode leaves the
    claim unmeasured, not holding; a claim whose scenarios did not run is left out."""
    assert len({c.id for c in CLAIMS}) == len(CLAIMS) and all(c.comparison in COMPARISONS for c in CLAIMS)
    overshoot = "overshoot reduced by 47 % ((A - B)/A, A parallel, B reaction compensation)"
    at = {c["claim"]: c for c in paper_claims(_claim_rows(50.0, 26.5))}
    assert list(at) == [overshoot, "force error one second after contact reduced by 6 %"]  # no tracking, no tilt
    assert at[overshoot]["measured"] == 0.47 and at[overshoot]["holds"] and at[overshoot]["paper"] == 0.47
    assert not paper_claims(_claim_rows(50.0, 26.51))[0]["holds"]
    failed = paper_claims(_claim_rows(50.0, 26.5, rc_terminated=True))[0]
    assert failed["measured"] is None and not failed["holds"]
    assert failed["detail"] == "reaction compensation's episode ended terminated"
