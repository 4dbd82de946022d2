"""The metrics module against signals whose answers are known by hand."""

import numpy as np
import pytest

from rcforce_gym.actuator import RATED_ARM
from rcforce_gym.ceiling.bound import policy_runs
from rcforce_gym.ceiling.episodes import Episode
from rcforce_gym.ceiling.replay import EpisodeReplay, full_length
from rcforce_gym.measurement.claims import CLAIMS, COMPARISONS, paper_claims
from rcforce_gym.measurement.metrics import (
    HEADLINE,
    IMPACT_WINDOW,
    METRIC_NAMES,
    PHASES,
    RECORD_STEP_ARRAYS,
    episode_metrics,
    make_record,
    record_from_infos,
    settling_time,
)
from rcforce_gym.measurement.statistics import (
    aggregate,
    bootstrap_interval,
    paired_relative_difference,
    terminated_cells,
)
from rcforce_gym.policies.specs import PolicySpec
from rcforce_gym.protocol.scenarios import Scenario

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
    assert paper_claims(_claim_rows(50.0, 26.51))[0]["holds"] is False
    failed = paper_claims(_claim_rows(50.0, 26.5, rc_terminated=True))[0]
    assert failed["measured"] is None and failed["holds"] is None  # unmeasured: neither holds nor fails
    assert failed["detail"] == "reaction compensation's episode ended terminated"


# --- the metrics by phase (docs/benchmark.md) ------------------------------------------------------------------------------

#: the paper's metrics.csv columns, in their order: the phase metrics come after them
PAPER_METRICS = (
    "contact_time_s", "peak_force_N", "overshoot_pct", "force_error_1s_N", "settling_time_s", "steady_state_error_N",
    "steady_state_error_pct", "rms_force_error_N", "rms_tangential_error_m", "peak_torque_Nm", "rms_torque_Nm",
    "effort_N2m2s", "contact_losses", "clipped_fraction", "episode_length_s", "terminated",
)  # fmt: skip
PHASE_METRICS = (
    "rms_error_after_contact_N", "impact_rms_force_error_N", "hold_rms_force_error_N", "impact_share_pct",
    "impact_peak_force_N", "peak_joint_speed_rad_s", "torque_at_limit_fraction", "lost_share_pct",
)  # fmt: skip


def _rated_record(t, f, fd, contact, tau=None, joint_velocity=None, torque_limit=None, force_target=None):
    """A record on the paper's wall (normal force f, fd along x) with the rated benchmark's optional arrays."""
    n = t.size
    return make_record(t, np.column_stack([f, np.zeros(n)]), np.column_stack([fd, np.zeros(n)]), np.ones((n, 2)),
                       np.ones((n, 2)), np.zeros((n, 2)) if tau is None else tau, contact, np.zeros(n, bool), False,
                       force_target=force_target, joint_velocity=joint_velocity, torque_limit=torque_limit)  # fmt: skip


def test_the_phase_metrics_come_after_the_papers_columns_and_every_phase_names_metrics():
    assert METRIC_NAMES == PAPER_METRICS + PHASE_METRICS
    assert set(PHASES) == {"impact", "hold", "whole", "effort"}
    named = [m for names in PHASES.values() for m in names]
    assert len(named) == len(set(named)) and set(named) <= set(METRIC_NAMES)
    assert set(PHASE_METRICS) <= set(named)


def test_the_force_error_by_phase_in_closed_form():
    """Touch and contact at 0.2 s (f = 0.1 N there, the contact threshold: e = 19.9 N); the impact window (0.2, 0.3] s: e falls linearly 2 N·(1 − k/100),
    k = 1..100; the hold (0.3, 2] s: e = 0.5 sin(2π 5 t), 17 whole periods of sin² over 1700 samples."""
    t = np.arange(0, 2 + DT / 2, DT)
    c, n = 200, t.size
    k = np.arange(1, 101)
    err = np.zeros(n)
    err[c] = 19.9
    err[c + 1 : c + 101] = 2.0 * (1 - k / 100)
    err[c + 101 :] = 0.5 * np.sin(2 * np.pi * 5 * t[c + 101 :])
    fd = np.where(t >= t[c], 20.0, 0.0)
    f = fd - err
    f[c + 50] = 31.0  # the impact's peak force (e there is −11 N, in the sums below)
    err[c + 50] = 20.0 - 31.0
    m = episode_metrics(_rated_record(t, f, fd, t >= t[c]))
    impact_sq = (
        4.0 * np.sum((1 - k / 100) ** 2) - 4.0 * (1 - 50 / 100) ** 2 + 11.0**2
    )  # Σ e² over the 100 impact samples
    hold_sq = 0.25 * 1700 / 2  # Σ 0.25 sin²: N/2 over whole periods
    assert m["impact_rms_force_error_N"] == pytest.approx(np.sqrt(impact_sq / 100), abs=1e-12)
    assert m["hold_rms_force_error_N"] == pytest.approx(0.5 / np.sqrt(2), abs=1e-12)
    assert m["rms_error_after_contact_N"] == pytest.approx(np.sqrt((impact_sq + hold_sq) / 1800), abs=1e-12)
    assert m["impact_share_pct"] == pytest.approx(100 * impact_sq / (impact_sq + hold_sq), abs=1e-12)
    assert m["rms_force_error_N"] == pytest.approx(np.sqrt((19.9**2 + impact_sq + hold_sq) / 1801), abs=1e-12)
    assert m["impact_peak_force_N"] == 31.0 == m["peak_force_N"]


def test_the_impact_window_holds_a_step_responses_rise_and_the_hold_its_overshoot():
    """ζ 0.3, ωn 20: the response still rises at the impact window's end and peaks at π/ωd = 0.165 s after
    contact, in the hold: the impact's peak force is the response at the window's end, the whole contact
    phase's the overshoot.  The response is 0 at tc (the record senses contact there): the touch is the next
    sample, where the rated metrics start."""
    zeta, wn, tc = 0.3, 20.0, 0.2
    t, f, fd = second_order_step(zeta, wn, tc)
    m = episode_metrics(_record(t, f, fd, contact=t >= tc))
    wd = wn * np.sqrt(1 - zeta**2)
    s_end = IMPACT_WINDOW + DT  # the window runs to the touch sample's time + 0.1 s
    at_window = 20 * (1 - np.exp(-zeta * wn * s_end) * np.sin(wd * s_end + np.arccos(zeta)) / np.sqrt(1 - zeta**2))
    assert m["impact_peak_force_N"] == pytest.approx(at_window, abs=1e-12)
    assert m["peak_force_N"] > m["impact_peak_force_N"] + 5.0  # 27.4 N against 21.7 N
    # the same samples by hand: contact sample 200, touch 201, impact 202..301, hold 302..2000
    e = fd - f
    assert m["impact_rms_force_error_N"] == pytest.approx(np.sqrt(np.mean(e[202:302] ** 2)), abs=1e-12)
    assert m["hold_rms_force_error_N"] == pytest.approx(np.sqrt(np.mean(e[302:] ** 2)), abs=1e-12)
    # the paper's RMS (from the contact sample) is the headline's with the contact and touch samples added back
    assert m["rms_force_error_N"] ** 2 * 1801 == pytest.approx(
        400 + e[201] ** 2 + m["rms_error_after_contact_N"] ** 2 * 1799, rel=1e-12
    )
    share = 100 * np.sum(e[202:302] ** 2) / np.sum(e[202:] ** 2)
    assert m["impact_share_pct"] == pytest.approx(share, abs=1e-12) and 50 < share < 100  # the impact holds most


def test_the_headline_leaves_out_the_contact_sample():
    t = np.arange(0, 1 + DT / 2, DT)
    fd = np.full(t.size, 20.0)
    f = fd - 0.1
    f[0] = 0.0  # contact from the start: e = 20 N at the contact sample, 0.1 N after it
    m = episode_metrics(_rated_record(t, f, fd, np.ones(t.size, bool)))
    assert m["rms_error_after_contact_N"] == pytest.approx(0.1, abs=1e-12)  # 20 − 19.9 is 0.1 to 1.4e-15
    assert m["rms_force_error_N"] == pytest.approx(np.sqrt((400 + 0.01 * (t.size - 1)) / t.size), abs=1e-12)
    assert m["rms_force_error_N"] > 6 * m["rms_error_after_contact_N"]


def test_torque_at_its_per_joint_limit_on_a_known_number_of_steps():
    t = np.arange(0, 1 + DT / 2, DT)
    n = t.size
    tau = np.zeros((n, 2))
    tau[0] = [50.0, 80.0]  # the reset's entry: not counted, as in clipped_fraction
    tau[10:20, 0] = 50.0  # 10 steps at joint 0's limit
    tau[30:35, 1] = -80.0  # 5 at joint 1's, negative
    tau[40] = [-50.0, 80.0]  # 1 at both
    tau[50:60, 0] = 50.0 * (1 - 1e-10)  # 10 at it but for rounding
    tau[60:70, 0] = 49.9  # 10 just under
    tau[70:90, 1] = 50.0  # 20 at joint 0's limit on joint 1, under its own
    f = np.full(n, 20.0)
    m = episode_metrics(_rated_record(t, f, f, np.ones(n, bool), tau=tau, torque_limit=[50.0, 80.0]))
    assert m["torque_at_limit_fraction"] == pytest.approx(26 / (n - 1), abs=1e-15)
    assert m["peak_torque_Nm"] == 80.0
    one_limit = episode_metrics(_rated_record(t, f, f, np.ones(n, bool), tau=tau, torque_limit=50.0))
    assert one_limit["torque_at_limit_fraction"] == pytest.approx(46 / (n - 1), abs=1e-15)  # 10 + 5 + 1 + 10 + 20
    for ideal in (None, np.inf, [np.inf, np.inf]):
        assert (
            episode_metrics(_rated_record(t, f, f, np.ones(n, bool), tau=tau, torque_limit=ideal))[
                "torque_at_limit_fraction"
            ]
            == 0.0
        )
    for bad in (0.0, -5.0, np.nan, [50.0, 80.0, 1.0]):
        with pytest.raises(ValueError, match="torque_limit"):
            _rated_record(t, f, f, np.ones(n, bool), tau=tau, torque_limit=bad)


def test_the_peak_joint_speed_over_the_episode():
    t = np.arange(0, 1 + DT / 2, DT)
    n = t.size
    qd = np.column_stack([3.0 * np.sin(2 * np.pi * t), np.zeros(n)])
    qd[700, 1] = -7.5
    f = np.full(n, 20.0)
    assert episode_metrics(_rated_record(t, f, f, np.ones(n, bool), joint_velocity=qd))["peak_joint_speed_rad_s"] == 7.5
    assert episode_metrics(_rated_record(t, f, f, np.ones(n, bool)))["peak_joint_speed_rad_s"] is None
    qd[900, 0] = np.nan  # an unstable episode's speed is undefined, never NaN
    assert (
        episode_metrics(_rated_record(t, f, f, np.ones(n, bool), joint_velocity=qd))["peak_joint_speed_rad_s"] is None
    )
    with pytest.raises(ValueError, match=r"joint_velocity.*\(1001, 2\)"):
        _rated_record(t, f, f, np.ones(n, bool), joint_velocity=qd[:-1])


def test_the_phase_metrics_of_an_episode_that_never_touches():
    t = np.arange(0, 1 + DT / 2, DT)
    n = t.size
    qd = np.tile([0.5, -1.5], (n, 1))
    tau = np.tile([100.0, 0.0], (n, 1))
    m = episode_metrics(_rated_record(t, np.zeros(n), np.zeros(n), np.zeros(n, bool), tau=tau, joint_velocity=qd,
                                      torque_limit=100.0, force_target=20.0))  # fmt: skip
    assert m["rms_error_after_contact_N"] == 20.0 == m["rms_force_error_N"]
    for key in ("impact_rms_force_error_N", "hold_rms_force_error_N", "impact_share_pct", "impact_peak_force_N"):
        assert m[key] is None, key
    assert m["peak_joint_speed_rad_s"] == 1.5 and m["torque_at_limit_fraction"] == 1.0
    untargeted = episode_metrics(_rated_record(t, np.zeros(n), np.zeros(n), np.zeros(n, bool)))
    assert untargeted["rms_error_after_contact_N"] is None and untargeted["torque_at_limit_fraction"] == 0.0
    assert set(m) == set(untargeted) == set(METRIC_NAMES)


def test_an_episode_that_ends_within_the_impact_window_has_no_hold():
    t = np.arange(0, 1 + DT / 2, DT)
    c = 950  # contact at 0.95 s, 50 samples after it
    fd = np.where(t >= t[c], 20.0, 0.0)
    f = np.where(t >= t[c], 19.0, 0.0)
    m = episode_metrics(_rated_record(t, f, fd, t >= t[c]))
    assert m["hold_rms_force_error_N"] is None
    assert m["impact_rms_force_error_N"] == pytest.approx(1.0, abs=1e-12) == m["rms_error_after_contact_N"]
    assert m["impact_share_pct"] == pytest.approx(100.0, abs=1e-12) and m["impact_peak_force_N"] == 19.0
    assert all(v is None or np.isfinite(v) for v in m.values())
    # contact sensed only at the last sample: nothing after it
    last = episode_metrics(_rated_record(t, np.where(t >= t[-1], 19.0, 0.0), np.where(t >= t[-1], 20.0, 0.0),
                                         t >= t[-1]))  # fmt: skip
    assert last["contact_time_s"] == t[-1] and last["rms_force_error_N"] == 1.0  # the contact sample alone
    for key in PHASE_METRICS[:5]:
        assert last[key] is None, key


def test_the_new_record_arguments_leave_every_existing_metric_bit_for_bit():
    """The record of test_second_order_step_overshoot_and_settling, with a torque, with and without the new
    optional arrays: every one of the paper's metrics is identical (==, not approx)."""
    t, f, fd = second_order_step()
    n = t.size
    tau = np.column_stack([30 * np.sin(7 * t), -45 * np.cos(3 * t)])
    rec = _record(t, f, fd, tau=tau, contact=t >= 0.2)
    rec["clipped"][5:40] = True
    plain = episode_metrics(rec)
    rated = dict(rec, joint_velocity=np.tile([1.0, -2.0], (n, 1)), torque_limit=np.array([30.0, 45.0]))
    with_new = episode_metrics(rated)
    for key in PAPER_METRICS:
        assert with_new[key] == plain[key], key  # floats compare exactly; None == None
    assert plain["rms_error_after_contact_N"] == with_new["rms_error_after_contact_N"] is not None
    assert plain["torque_at_limit_fraction"] == 0.0 < with_new["torque_at_limit_fraction"]
    assert rec["joint_velocity"] is None and rec["torque_limit"] is None  # make_record's defaults


def test_record_from_infos_keeps_the_joint_velocity_and_the_torque_limit():
    base = dict(force_true=np.zeros(2), force_desired=np.zeros(2), position=np.ones(2), position_desired=np.ones(2),
                torque=np.zeros(2), contact=False, clipped=False)  # fmt: skip
    infos = [dict(base, time=0.0, joint_velocity=[0.0, 0.0], torque_limit=100.0),
             dict(base, time=0.002, substeps=[dict(base, time=0.001, joint_velocity=[1.0, -3.0]),
                                              dict(base, time=0.002, joint_velocity=[2.0, 0.5])])]  # fmt: skip
    rec = record_from_infos(infos)
    np.testing.assert_array_equal(rec["joint_velocity"], [[0.0, 0.0], [1.0, -3.0], [2.0, 0.5]])
    np.testing.assert_array_equal(rec["torque_limit"], [100.0, 100.0])
    assert episode_metrics(rec)["peak_joint_speed_rad_s"] == 3.0
    del infos[1]["substeps"][0]["joint_velocity"]  # a step without it: the record has none
    rec = record_from_infos(infos)
    assert rec["joint_velocity"] is None and episode_metrics(rec)["peak_joint_speed_rad_s"] is None


@pytest.mark.parametrize("c", [200, 240])
def test_the_sample_at_tc_plus_the_window_is_the_impacts_whatever_the_time_stamps_rounding(c):
    """t[c + 100] − t[c] is 0.1 s less 3e-17 for c = 200 and more for c = 240 (float time stamps): both times
    the impact window holds exactly the 100 samples after contact, e = 1 N, and the hold (e = 0) none of them."""
    t = np.arange(0, 2 + DT / 2, DT)
    assert (t[c + 100] - t[c] > IMPACT_WINDOW) == (c == 240)
    fd = np.where(t >= t[c], 20.0, 0.0)
    f = fd.copy()
    f[c + 1 : c + 101] -= 1.0
    m = episode_metrics(_rated_record(t, f, fd, t >= t[c]))
    assert m["impact_rms_force_error_N"] == 1.0 and m["hold_rms_force_error_N"] == 0.0
    assert m["impact_share_pct"] == 100.0


def test_a_terminated_episode_is_scored_to_its_nominal_end_with_its_target_as_the_lost_error():
    """An episode that ended after 0.5 s of a 2 s task: the headline counts each control step it did not run
    as the target force (the arm stopped, the force was lost); a finished one, or one without a duration,
    is scored on its record alone."""
    dt, target = 0.001, 20.0
    t = np.arange(501) * dt
    fd = np.where(t >= 0.1, target, 0.0)
    f = np.where(t >= 0.1, target - 1.0, 0.0)  # an error of 1 N after contact
    contact = t >= 0.1
    zeros = np.zeros((t.size, 2))

    def record(terminated, duration):
        return make_record(t, np.column_stack([f, 0 * f]), np.column_stack([fd, 0 * fd]), zeros, zeros, zeros,
                           contact, np.zeros(t.size, bool), terminated, force_target=target, duration=duration)  # fmt: skip

    later = int(np.sum(t > 0.1))  # samples after the contact sample
    missing = round((2.0 - 0.5) / dt)
    expected = np.sqrt((later * 1.0 + missing * target**2) / (later + missing))
    assert episode_metrics(record(True, 2.0))["rms_error_after_contact_N"] == pytest.approx(expected, rel=1e-12)
    assert episode_metrics(record(False, 2.0))["rms_error_after_contact_N"] == pytest.approx(1.0, rel=1e-12)
    assert episode_metrics(record(True, None))["rms_error_after_contact_N"] == pytest.approx(1.0, rel=1e-12)
    # the split: the impact window's and the lost steps' shares of the headline's squared error
    m = episode_metrics(record(True, 2.0))
    impact_steps = int(np.sum((t > 0.1) & (t <= 0.2 + 0.5 * dt)))
    total = later * 1.0 + missing * target**2
    assert m["impact_share_pct"] == pytest.approx(100.0 * impact_steps / total, rel=1e-12)
    assert m["lost_share_pct"] == pytest.approx(100.0 * missing * target**2 / total, rel=1e-12)
    assert episode_metrics(record(False, 2.0))["lost_share_pct"] == 0.0
    # the paper's metric keeps its own rule: the record up to its end
    assert (
        episode_metrics(record(True, 2.0))["rms_force_error_N"]
        == episode_metrics(record(True, None))["rms_force_error_N"]
    )


def test_a_slower_sensor_never_scores_better_on_the_same_torques():
    """hybrid's realized torques on the rated regulation and tracking, replayed open loop with 0–3 control steps
    of sensor delay and with and without the 200 Hz filter: the same force on the wall, so the same headline
    (its window starts at the touch, its reference is the task's from there), while the paper's RMS, which starts
    at the sensed contact, falls with each step of delay (the flaw the touch removes)."""
    for task in ("regulation", "tracking"):
        base = Scenario("nominal", "rated", {"task": task, **RATED_ARM}, (0,))
        run = policy_runs([PolicySpec("hybrid", "hybrid", tuned=True)], [base], progress=False)[0]
        headlines, paper = [], []
        for delay in (0, 1, 2, 3):
            for sensor in ({}, {"force_filter_hz": 200.0}):
                kwargs = {"task": task, **RATED_ARM, "sensor_delay": delay, **sensor}
                replay = EpisodeReplay(Episode(Scenario("slower", "rated", kwargs, (0,)), 0))
                rollouts = replay.run(full_length(run["torques"], replay.steps)[None])
                m = replay.metrics(rollouts, 0)
                headlines.append(m[HEADLINE])
                paper.append(m["rms_force_error_N"])
        assert headlines[0] == pytest.approx(run[HEADLINE], rel=1e-12)
        # the same float computation on the same forces and touch: equal to the last bit
        assert all(h == headlines[0] for h in headlines), (task, headlines)
        assert all(later < earlier for earlier, later in zip(paper[::2], paper[2::2])), (task, paper)


def test_each_classical_cross_is_judged_by_the_ceiling_on_its_episode():
    """stable_poles ends 3 of 4 episodes: one the ceiling finishes (feasible), one it ends too (infeasible), one it
    does not cover; hybrid ends none (no cell); a learned agent's and the paper's crosses are not the baselines'."""

    def row(policy, seed, terminated, group="rated_hardware"):
        return {"policy": policy, "scenario": group, "group": group, "seed": seed, "terminated": float(terminated)}

    rows = [row("stable_poles", s, t) for s, t in ((0, 1), (1, 1), (2, 1), (3, 0))]
    rows += [row("hybrid", s, 0) for s in range(4)] + [row("ceiling", 0, 0), row("ceiling", 1, 1), row("ceiling", 3, 0)]
    rows += [row("position_only", 0, 1, group="regulation")]
    cells = terminated_cells(rows, groups_left_out=("regulation",))
    assert cells == [{"policy": "stable_poles", "scenario": "rated_hardware", "terminated": 3, "episodes": 4,
                      "feasible": 1, "infeasible": 1, "not covered": 1}]  # fmt: skip
