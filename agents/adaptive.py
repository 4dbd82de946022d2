"""The classical adaptive anchor and the oracle's laws: what identification without learning reaches,
and the best a fixed law told the episode can do.

:class:`AdaptivePoles` is certainty-equivalence pole placement: the env tares its sensor before
contact (``tare_force``: the offset, estimated with no load), and after contact the policy fits the
wall's stiffness to the sensed force against the tip's position (least squares) and places the
force loop's poles on that estimate, in the box that the episode's own sampled loop keeps stable
on walls from the estimate to twice it.  Until it has an estimate it is :class:`StablePoles` on
the nominal wall.  No learning: a schedule of pole-placed gains over the estimated stiffness.

:class:`OracleLaw` is one constant poles action on the episode's true wall (its K̂e is the wall's
stiffness, given per episode), its sensor tared; the evaluation's oracle is, per episode, the best
of a grid of such laws (:data:`ORACLE_GRID`), chosen after the fact: the measured ceiling of fixed
laws told the wall and the loop.
"""

from __future__ import annotations

import math

import numpy as np

from rcforce_gym import actions
from rcforce_gym.config import EnvConfig
from rcforce_gym.control import PositionGains, margin_table
from rcforce_gym.observation import OBS_F, OBS_X, observation_names
from rcforce_gym.presets import ADAPTIVE_ID, ORACLE_ID

from .analytic import FASTEST_STABLE_POLES, NOMINAL_STIFFNESS, StablePoles
from .base import Policy

#: the box's margin before the wall is identified (StablePoles'), and once it is: walls from the
#: estimate to twice it (the fit's error on the evaluation's walls stays within ±30 %)
PRIOR_MARGIN, IDENTIFIED_MARGIN = 8.0, 2.0
#: the fit starts at this sensed force (N, above the contact threshold's noise) and gives an
#: estimate after this many samples (control steps) spanning at least ``MIN_DEPTH_SPAN`` m
FIT_FORCE, MIN_SAMPLES, MIN_DEPTH_SPAN = 1.0, 20, 5.0e-4
#: the estimated stiffness is scheduled on a log grid of this ratio (a gain change per 10 %)
SCHEDULE_RATIO = 1.1
#: the valid ranges of an explicit identified placement (``identified_wf`` rad/s, ``identified_zeta``; 0: none)
IDENTIFIED_WF_RANGE, IDENTIFIED_ZETA_RANGE = (1.0, 1000.0), (0.1, 10.0)
#: the oracle's laws, each (told, margin, action): a poles action (a0 → ωf within the episode's
#: stable box, a1 → ζ, a2 → p) on K̂e = the episode's true wall (told) in the box stable on its
#: loop up to 2 K̂e, or on the nominal wall in StablePoles' box (up to 8 K̂e: on clean walls the
#: nominal law's poles run faster on a stiffer wall than any placement in the box, whose ωf tops at 500 rad/s)
#: (two more, (0.6, 1.0, 0.3) told and (1.0, 0.0, −0.3) nominal, were the best law of 0 and 2 of the 100
#: episodes of the randomized and hardware splits: left out, for the evaluation's time)
ORACLE_GRID = (
    (True, 2.0, (1.0, 1.0, -0.3)),
    (True, 2.0, (0.6, 1.0, -0.3)),
    (True, 2.0, (1.0, 0.0, -0.3)),
    (False, PRIOR_MARGIN, (1.0, 1.0, -0.3)),
)
#: the grid on the rated arm, whose drives make every law of the ideal arm's grid pass the rated speed: placements
#: at the box's floor (ωf 30 rad/s) on the episode's true wall, and the stable-poles law tuned on the development
#: split (agents/tuning_grids/rated/tuned.json: (−1, 1, −0.3) in the box up to 8 K̂e) on the nominal one; fixed
#: from the development split's tuning before any test episode ran; the pick, by the headline alone, is never
#: above the tuned law's
RATED_ORACLE_GRID = (
    (True, 2.0, (-1.0, 1.0, 0.0)),
    (True, 2.0, (-1.0, 0.5, 0.0)),
    (True, 2.0, (-1.0, 1.0, 0.3)),
    (False, 8.0, (-1.0, 1.0, -0.3)),
)
_LOOP = ("control_period", "sensor_delay", "filter_alpha")
_PRIOR = -(2**40)  # the schedule's key before the wall is identified
_PAST = 64  # control steps of the tip's past positions kept for the fit's lag


class AdaptivePoles(Policy):
    """Certainty-equivalence pole placement on the identified wall, on a tared sensor (the adaptive anchor).

    Acts through ``ContactForceAdaptive-v1``: the gains mode's raw gains (``gains_parametrization
    ="rated"``: on a rated arm on ranges its drives hold, on ideal drives the paper's, as v0's "paper";
    a bumpless integral, so that a change of gains makes no jump), the loop observed, the sensor tared
    by the env; the gains it places are clipped to the interface's ranges.  Per env, from contact on:
    the least-squares slope of the sensed
    normal force against the tip's x over the samples above ``FIT_FORCE`` is K̃e; once the fit has
    ``MIN_SAMPLES`` samples over ``MIN_DEPTH_SPAN``, the gains are the poles action ``action``
    placed on K̃e (rounded to the ``SCHEDULE_RATIO`` grid) in the box stable on the episode's loop
    for walls from K̃e to ``IDENTIFIED_MARGIN`` K̃e; before, on the nominal 150 N/m with the
    ``PRIOR_MARGIN`` box (:class:`StablePoles`' law).

    The env's law damps with kfv (ḟd − K̂e ẋ) on its own K̂e (the nominal wall): the policy scales
    kfv so that the damping kfv K̂e is the placement's (ḟd's weight moves with it; regulation's ḟd is 0).

    On a rated arm the box's slowest laws (ωf ≥ 30 rad/s, ζ ≤ 1.2) are still too stiff or too lightly
    damped on a soft identified wall for an arm that arrives near its rated speed: ``identified_wf`` and
    ``identified_zeta`` place the identified law at that ωf and ζ instead (with the action's p), outside
    the box (a slow, overdamped loop, which the box's stability check does not cover).

    Args:
        env: made with ``gymnasium.make("ContactForceAdaptive-v1")`` (or its vector/SB3 face; v0 too, and any
            interface of raw gains, the loop observed, the sensor tared: the anchored recipe's).
        action: the poles action placed on the estimate (default: the box's fastest corner).
        prior_margin: the box's stiffness margin before the wall is identified (1–100, default ``PRIOR_MARGIN``).
        identified_margin: the box's stiffness margin once it is: walls from K̃e to this multiple of it (1–100,
            default ``IDENTIFIED_MARGIN``).
        identified_wf, identified_zeta: the identified law's ωf (rad/s, ``IDENTIFIED_WF_RANGE``) and ζ
            (``IDENTIFIED_ZETA_RANGE``), both or neither; 0 (default): the action's in the identified box.
    """

    name = "adaptive_poles"
    action_mode = "gains"
    env_id = ADAPTIVE_ID

    def __init__(self, env, action=FASTEST_STABLE_POLES, prior_margin=PRIOR_MARGIN,
                 identified_margin=IDENTIFIED_MARGIN, identified_wf=0.0, identified_zeta=0.0):  # fmt: skip
        # an env (any face) or its validated arguments (a learned agent built on this law has no env)
        c = env if isinstance(env, EnvConfig) else getattr(env, "unwrapped", env).config
        raw = c.gains_parametrization in ("paper", "rated")
        if not (c.action_mode == "gains" and raw and c.observe_loop and c.tare_force):
            raise ValueError(
                f"AdaptivePoles sets raw gains on a tared sensor with the loop observed: make the env with "
                f"gymnasium.make({ADAPTIVE_ID!r})"
            )
        self.action = np.asarray(action, dtype=np.float64)
        if self.action.shape != (3,) or not np.all(np.abs(self.action) <= 1.0):
            raise ValueError(f"action must be 3 numbers in [-1, 1] (a poles action), got {action!r}")
        # the range gains_stiffness_margin takes (a margin below 1 would not cover the estimate itself)
        margins = []
        for label, m in (("prior_margin", prior_margin), ("identified_margin", identified_margin)):
            value = float(m) if np.ndim(m) == 0 and isinstance(m, (int, float, np.number)) else math.nan
            if not 1.0 <= value <= 100.0:  # NaN fails too
                raise ValueError(f"AdaptivePoles: {label} must be a number in [1, 100], got {m!r}")
            margins.append(value)
        self.prior_margin, self.identified_margin = margins
        self.placement = _placement(identified_wf, identified_zeta)
        if self.placement is not None:  # the action's p, in the box's range
            self.placement += (float(actions.pole_parameters(self.action)[2]),)
        self.gains = c.position_gains
        self._ranges = c.gain_ranges  # the raw gains' ranges of this interface on this arm
        self.env_stiffness = float(c.fixed["stiffness_estimate"] or NOMINAL_STIFFNESS)
        names = observation_names(c.observe_loop, c.observe_history, c.observe_drive, c.n_actions)
        self._loop = [names.index(n) for n in _LOOP]
        # with a history, the fit reads every control step of a frame skip from it
        self._history, self._steps, self._rate = c.observe_history, c.frame_skip, c.control_frequency
        if self._history and self._history < self._steps:
            raise ValueError(f"AdaptivePoles needs observe_history >= frame_skip ({c.frame_skip}) to see every "
                             f"control step, got {self._history}")  # fmt: skip
        if not self._history and self._steps > 1:
            raise ValueError("AdaptivePoles with frame_skip > 1 needs observe_history >= frame_skip")
        self._hist_f = {j: names.index(f"f_x_lag{j}") for j in range(1, self._history + 1)}
        self._hist_x = {j: names.index(f"x_lag{j}") for j in range(1, self._history + 1)}
        self._cache: dict[tuple, np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        """Forget every env's fit; the next ``predict`` sizes the per-env state to its batch."""
        self._sums = np.zeros((0, 5))  # per env: n, Σx, Σf, Σx², Σxf of the fit
        self._span = np.zeros((0, 2))  # per env: the fit's smallest and largest x
        self._key = np.zeros(0, dtype=np.int64)  # per env: the schedule key of its gains
        self._out = np.zeros((0, 3), dtype=np.float32)  # the gains of each env's key (recomputed as it moves)
        self._past = np.zeros((0, _PAST))  # without a history: the tip's past x, newest first

    def gains_action(self, stiffness: float, margin: float, loop) -> np.ndarray:
        """The raw gains action (3,) of the poles ``action`` placed on ``stiffness`` (N/m) in the box of
        ``margin`` on the loop (period s, delay steps, filter α), kfv scaled to the env's K̂e."""
        period, delay, alpha = float(loop[0]), round(float(loop[1])), float(loop[2])
        key = (stiffness, margin, period, delay, alpha)
        if key not in self._cache:
            g: PositionGains = self.gains
            top = margin_table(stiffness, margin, period, delay, alpha, g)
            gains = actions.action_to_pole_gains(self.action, stiffness, g.ka, g.kv, g.kp, top)
            self._cache[key] = self._raw_action(gains, stiffness)
        return self._cache[key]

    def identified_action(self, stiffness: float, loop) -> np.ndarray:
        """The raw gains action (3,) once the wall is identified as ``stiffness`` (N/m): the explicit placement
        (``identified_wf``, ``identified_zeta``, the action's p) on it, or the action in the identified box."""
        if self.placement is None:
            return self.gains_action(stiffness, self.identified_margin, loop)
        key = (stiffness, self.placement)
        if key not in self._cache:
            g: PositionGains = self.gains
            gains = actions.poles_to_gains(*self.placement, stiffness, g.ka, g.kv, g.kp)
            self._cache[key] = self._raw_action(gains, stiffness)
        return self._cache[key]

    def _raw_action(self, gains, stiffness: float) -> np.ndarray:
        """The raw gains action of (kfp, kfv, kfi) placed on ``stiffness`` (N/m): kfv scaled to the env's K̂e (the
        damping kfv K̂e ẋ is the placement's), every gain clipped to the interface's ranges."""
        kfp, kfv, kfi = gains
        kfv *= stiffness / self.env_stiffness
        low, high = (np.array(b) for b in zip(*self._ranges))
        raw = np.clip([kfp, kfv, kfi], low, high)
        return np.clip(actions.gains_to_action(raw, self._ranges), -1.0, 1.0).astype(np.float32)

    def _samples(self, o: np.ndarray, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sensed forces (n, m) of the m control steps since the last decision, each beside the tip's x as
        it was one sensor lag earlier: the reading lags the tip by the delay and the filter's group delay
        (1 − α)/α control steps (the loop is observed), and a fast impact would bias the slope otherwise.
        With a history the m = frame_skip steps come from it; else the policy keeps the tip's past itself."""
        n = o.shape[0]
        delay, alpha = o[:, self._loop[1]], np.maximum(o[:, self._loop[2]], 1e-3)
        lag = np.rint(delay + (1.0 - alpha) / alpha).astype(np.int64)
        if self._history:
            h = self._history
            # the control steps of one decision at this loop's rate (the decision period is the interface's;
            # a slower loop gets a frame skip rescaled as the evaluation and training rescale it)
            m = min(h, max(1, round(self._steps * (1.0 / float(o[0, self._loop[0]])) / self._rate)))
            fs = np.column_stack([o[:, OBS_F]] + [o[:, self._hist_f[j]] for j in range(1, m)])
            xs = np.column_stack([o[:, OBS_X]] + [o[:, self._hist_x[j]] for j in range(1, h + 1)])  # lags 0 … h
            cols = np.clip(np.arange(m)[None, :] + lag[:, None], 0, h)
            return fs, np.take_along_axis(xs, cols, axis=1)
        if self._past.shape != (n, _PAST):
            self._past = np.repeat(o[:, OBS_X : OBS_X + 1], _PAST, axis=1)
        self._past[start] = o[start, OBS_X : OBS_X + 1]
        self._past = np.roll(self._past, 1, axis=1)
        self._past[:, 0] = o[:, OBS_X]
        x = self._past[np.arange(n), np.clip(lag, 0, _PAST - 1)]
        return o[:, OBS_F : OBS_F + 1], x[:, None]

    def estimates(self) -> np.ndarray:
        """Each env's fitted stiffness (N/m), NaN where the fit is not ready."""
        n, sx, sf, sxx, sxf = self._sums.T
        with np.errstate(invalid="ignore", divide="ignore"):
            slope = (n * sxf - sx * sf) / (n * sxx - sx * sx)
        ready = (n >= MIN_SAMPLES) & (self._span[:, 1] - self._span[:, 0] >= MIN_DEPTH_SPAN) & (slope > 0)
        return np.where(ready, slope, np.nan)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation, dtype=np.float64)
        single = o.ndim == 1
        o = np.atleast_2d(o)
        n = o.shape[0]
        if self._sums.shape[0] != n:
            self._sums, self._span = np.zeros((n, 5)), np.tile([np.inf, -np.inf], (n, 1))
            self._key = np.full(n, -(2**62), dtype=np.int64)
            self._out = np.zeros((n, 3), dtype=np.float32)
        start = np.zeros(n, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool)
        self._sums[start] = 0.0
        self._span[start] = (np.inf, -np.inf)
        f, x = self._samples(o, start)
        use = f >= FIT_FORCE
        use[start] = False
        if use.any():
            w = use.astype(float)
            self._sums += np.column_stack((w.sum(1), (w * x).sum(1), (w * f).sum(1), (w * x * x).sum(1),
                                           (w * x * f).sum(1)))  # fmt: skip
            self._span[:, 0] = np.minimum(self._span[:, 0], np.where(use, x, np.inf).min(axis=1))
            self._span[:, 1] = np.maximum(self._span[:, 1], np.where(use, x, -np.inf).max(axis=1))
        stiffness = self.estimates()
        # the schedule's grid index of each env's estimate; PRIOR (a value no index takes) before one
        with np.errstate(invalid="ignore", divide="ignore"):
            key = np.where(np.isfinite(stiffness), np.round(np.log(stiffness) / math.log(SCHEDULE_RATIO)), _PRIOR)
        key = key.astype(np.int64)
        for i in np.flatnonzero((key != self._key) | start):  # the gains change only where the estimate moves
            loop = o[i, self._loop]
            if key[i] == _PRIOR:
                self._out[i] = self.gains_action(NOMINAL_STIFFNESS, self.prior_margin, loop)
            else:
                self._out[i] = self.identified_action(float(SCHEDULE_RATIO ** key[i]), loop)
        self._key = key
        out = self._out.copy()
        return (out[0] if single else out), state


def _placement(wf, zeta) -> tuple[float, float] | None:
    """(ωf, ζ) of an explicit identified placement, None for (0, 0), or ValueError naming the argument."""
    values = []
    for label, v, (low, high) in (("identified_wf", wf, IDENTIFIED_WF_RANGE),
                                  ("identified_zeta", zeta, IDENTIFIED_ZETA_RANGE)):  # fmt: skip
        x = float(v) if np.ndim(v) == 0 and isinstance(v, (int, float, np.number)) else math.nan
        if not (x == 0.0 or low <= x <= high):  # NaN fails too
            raise ValueError(f"AdaptivePoles: {label} must be 0 (none) or a number in [{low:g}, {high:g}], got {v!r}")
        values.append(x)
    if (values[0] == 0.0) != (values[1] == 0.0):
        raise ValueError(f"AdaptivePoles: give identified_wf and identified_zeta both or neither, got {wf!r}, {zeta!r}")
    return None if values[0] == 0.0 else (values[0], values[1])


class OracleLaw(StablePoles):
    """One constant poles action on a tared sensor: a member of the oracle's grid (:data:`ORACLE_GRID`).

    Acts through ``ContactForceOracle-v0`` (the gains box stable on the episode's loop for walls
    up to twice K̂e, the sensor tared), with the episode's K̂e set to the true stiffness in its
    reset options (the evaluation knows each seed's wall): a law told the wall and the loop; or
    with ``gains_stiffness_margin=8`` on the nominal K̂e (StablePoles' box, tared).

    Args:
        env: made with ``gymnasium.make("ContactForceOracle-v0")``.
        action: the poles action (3 numbers in [−1, 1]).
    """

    name = "oracle_law"
    action_mode = "gains"
    env_id = ORACLE_ID
    stiffness_estimate_in = None  # a told law's K̂e is the episode's wall, set by the evaluation (told_the_wall)

    def __init__(self, env, action=FASTEST_STABLE_POLES):
        if not getattr(env, "unwrapped", env).config.tare_force:
            raise ValueError(
                f"OracleLaw sends a poles action on a tared sensor: make the env with gymnasium.make({ORACLE_ID!r})"
            )
        super().__init__(env, action)  # the gains box and the action, checked as StablePoles checks them
