"""The wall's stiffness identified online, as a real controller can: the adaptive anchor's least-squares fit
(:class:`rcforce_gym.agents.adaptive.AdaptivePoles`) run per control step in the kernels, for the drive
observation (``observe_drive``).  The same fit but for three details: the lag rounds half up (the anchor's
``np.rint`` half to even) and stops at ``FIT_PAST`` − 1 = 15 control steps (the anchor's at 63), and the readings
are float64 (the anchor's the float32 observation): on every scenario here (delay ≤ 2 steps, filter ≥ 100 Hz, a
lag of at most 3 steps) the two agree.

The fit is the slope of the sensed force f_x (N, tared) against the tip's x (m) as it was one sensor lag
earlier (the pure delay plus the filter's group delay (1 − α)/α control steps, both configuration: the loop is
the controller's own), over the samples with f_x ≥ ``FIT_FORCE``; it is ready after ``MIN_SAMPLES`` of them
spanning ``MIN_DEPTH_SPAN`` with a positive slope, and until then the estimate is the configured K̂e
(``stiffness_estimate``).  Nothing of it is the episode's hidden draw: the signals are the sensor's and the
joint encoders'.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit, stage

#: tip x positions kept per env for the fit's lag (control steps; the episode record's ``x_past``)
FIT_PAST = 16
#: the anchor's fit: from this sensed force (N), after this many samples (control steps), over this depth span (m)
FIT_FORCE, MIN_SAMPLES, MIN_DEPTH_SPAN = 1.0, 20, 5.0e-4


@jit
def fit_lag(delay, alpha, most):
    """The fit's lag (control steps, at most ``most``): the sensor's delay plus its filter's group delay."""
    a = max(alpha, 1e-3)
    return min(max(math.floor(delay + (1.0 - a) / a + 0.5), 0), most)


@jit
def identify_at(fit, span, f, x):
    """Add the sample (x m, f N) to the sums ``fit`` (n, Σx, Σf, Σx², Σxf) and the x ``span`` (min, max) where
    f ≥ ``FIT_FORCE``."""
    if f < FIT_FORCE:
        return
    fit[0] += 1.0
    fit[1] += x
    fit[2] += f
    fit[3] += x * x
    fit[4] += x * f
    span[0] = min(span[0], x)
    span[1] = max(span[1], x)


@jit
def identified_at(fit, span, prior):
    """The fitted stiffness (N/m), or ``prior`` (N/m) where the fit is not ready."""
    n, sx, sf, sxx, sxf = fit[0], fit[1], fit[2], fit[3], fit[4]
    if n < MIN_SAMPLES or span[1] - span[0] < MIN_DEPTH_SPAN:
        return prior
    den = n * sxx - sx * sx
    if not den > 0.0:
        return prior
    slope = (n * sxf - sx * sf) / den
    return slope if slope > 0.0 else prior


@stage
def track_at(resetting, x, e, px, normal_force, fx):
    """The touch (the first control step with a true normal force ``normal_force`` > 0 N, the headline's
    :func:`rcforce_gym.measurement.metrics.touch_index`) and the online identifier (:mod:`.identification`: the
    sensed ``fx`` N against the tip's x ``px`` m one sensor lag earlier, where ``e.identify``: ``observe_drive``) into
    ``e`` and ``x.identified``; a reset starts both afresh."""
    if resetting:
        e.touched, e.touch_step = False, -1
        for k in range(5):
            e.fit[k] = 0.0
        e.fit_span[0], e.fit_span[1] = np.inf, -np.inf
        for j in range(FIT_PAST):
            e.x_past[j] = px
        for k in range(3):
            e.last_action[k] = 0.0
        x.identified = e.stiffness_estimate
        return
    if not e.touched and normal_force > 0.0:
        e.touched, e.touch_step = True, e.step_count
    if not e.identify:  # only the drive observation reads the fit: no work on the step's hot path without it
        return
    e.x_past[e.step_count % FIT_PAST] = px
    lag = fit_lag(float(e.delay), e.alpha, FIT_PAST - 1)
    identify_at(e.fit, e.fit_span, fx, e.x_past[(e.step_count - lag) % FIT_PAST])
    x.identified = identified_at(e.fit, e.fit_span, e.stiffness_estimate)
