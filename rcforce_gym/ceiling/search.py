"""The ceiling's trajectory optimizer: from the best of the evaluated policies' replayed sequences (:func:`refine`),
Levenberg-Marquardt (:func:`optimize`) on a piecewise-linear correction of the warm start's torques, first with
knots dense around the contact (the approach and the impact, where the headline's error is), then with knots
through the hold, its Jacobian by central differences of copies of the episode stepped as one batch
(:class:`rcforce_gym.ceiling.replay.EpisodeReplay`).  Deterministic: no random draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rcforce_gym.ceiling.replay import EpisodeReplay, contact_time_of, full_length

#: the optimizer's knots on the approach and the impact (s, relative to the warm start's contact time): dense
#: around the contact, where the headline's error is (the force rises to the target there)
IMPACT_OFFSETS = (-0.2, -0.15, -0.11, -0.08, -0.06, -0.045, -0.035, -0.025, -0.018, -0.012, -0.006, 0.0, 0.006,
                  0.012, 0.02, 0.03, 0.042, 0.056, 0.072, 0.09, 0.11, 0.14, 0.2, 0.3)  # fmt: skip
#: the hold's knots: this many, evenly from HOLD_START after the contact to the episode's end (45 ms apart in a
#: 2 s episode), the correction ramping in over HOLD_RAMP before the first
HOLD_KNOTS = 40
HOLD_START = 0.14
HOLD_RAMP = 0.03
#: the share of a warm start's budget the approach and impact take (the rest: the hold)
IMPACT_SHARE = 0.6
#: finite-difference step of a knot's torque (N m): far above the simulation's rounding (1e-12 N m), small
#: against the rate limit's 1 N m per millisecond
FD_STEP = 0.05
#: Marquardt damping factors tried in each iteration's trial batch (relative to diag(JᵀJ))
DAMPINGS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: multiples of each damped step tried beside it
STRETCHES = (0.5, 1.0, 2.0)
#: the optimizer's default budget: replays of the episode per warm start, and warm starts per episode
BUDGET = 1000
STARTS = 1
#: Broyden updates of the Jacobian between two finite-difference ones
BROYDEN_STEPS = 3


def knot_basis(steps: int, period: float, knots: Sequence[float], start: float = 0.0) -> np.ndarray:
    """(T, M) piecewise-linear hat functions of control step t (0 … T − 1) on ``knots`` (s, rounded to control
    steps within the episode, from the step after ``start`` on): each 1 at its knot, 0 at its neighbours'; the
    first ramps in from ``start`` (s: every one is 0 up to it), after the last the last one stays 1."""
    times = np.arange(steps) * period
    first = round(start / period) + 1
    knots = sorted({min(max(round(k / period), first), steps - 1) for k in knots})
    if not knots or first > steps - 1:
        raise ValueError(f"knots {knots} must lie within the episode's control steps after start = {start} s")
    knots = np.asarray(knots, dtype=float) * period
    basis = np.zeros((steps, len(knots)))
    left = np.concatenate(([(first - 1) * period], knots[:-1]))
    for j, kt in enumerate(knots):
        basis[:, j] = np.clip((times - left[j]) / (kt - left[j]), 0.0, 1.0) * (times <= kt)
        if j + 1 < len(knots):
            basis[:, j] += np.clip((knots[j + 1] - times) / (knots[j + 1] - kt), 0.0, 1.0) * (times > kt)
        else:
            basis[:, j] += times > kt
    return basis


@dataclass
class OptimizerResult:
    """The best sequence an optimization found, its headline, and what it cost."""

    torques: np.ndarray
    headline: float
    start_headline: float
    iterations: int
    rollouts: int
    history: list[float] = field(default_factory=list)


def refine(replay: EpisodeReplay, warm: np.ndarray, budget: int = BUDGET) -> OptimizerResult:
    """The optimizer's schedule on one warm start, at most ``budget`` replays: :func:`optimize` on the approach
    and the impact (knots at the warm start's contact time + :data:`IMPACT_OFFSETS`; its last knot also moves
    the hold's level), then on the hold (:data:`HOLD_KNOTS` evenly from :data:`HOLD_START` after the contact on,
    the approach left as it is: torques after the impact cannot change it)."""
    warm = full_length(np.asarray(warm, dtype=np.float64), replay.steps)
    end = (replay.steps - 1) * replay.period
    tc = contact_time_of(replay, warm)
    if tc is None:  # no contact: the approach is everything
        tc = 0.5 * end
    first = optimize(replay, warm, int(IMPACT_SHARE * budget), [tc + o for o in IMPACT_OFFSETS])
    tc = contact_time_of(replay, first.torques) or tc
    hold = np.linspace(tc + HOLD_START, end, HOLD_KNOTS)
    if tc + HOLD_START >= end - replay.period:
        return first
    second = optimize(replay, first.torques, budget - first.rollouts, hold, start=tc + HOLD_START - HOLD_RAMP)
    return OptimizerResult(second.torques, min(first.headline, second.headline), first.start_headline,
                           first.iterations + second.iterations, first.rollouts + second.rollouts + 2,
                           first.history + second.history[1:])  # fmt: skip


def optimize(replay: EpisodeReplay, warm: np.ndarray, budget: int, knots: Sequence[float], start: float = 0.0,
             fd_step: float = FD_STEP, dampings: Sequence[float] = DAMPINGS, stretches: Sequence[float] = STRETCHES,
             broyden: int = BROYDEN_STEPS) -> OptimizerResult:  # fmt: skip
    """Levenberg-Marquardt on a piecewise-linear correction δτ(t) = Φ(t) p of the warm start ``warm`` (T, 2) N m,
    Φ the hat functions on ``knots`` (s) from ``start`` (s) on (:func:`knot_basis`), one value per knot and joint;
    at most ``budget`` replays of the episode.

    The Jacobian of the residual vector (:meth:`EpisodeReplay.scores`, aligned at each replay's contact sample) is
    taken by central differences, its 2D + 1 copies stepped as one batch (a torque at its rate limit clamps one
    side; the other keeps its slope).  Each iteration then steps one batch of trials: the damped Gauss-Newton step
    for each damping factor (relative to diag(JᵀJ), times an adaptive scale) and each stretch of it.  The best
    trial is kept where it lowers the exact headline (a termination scored as the benchmark does): the Jacobian
    then takes a Broyden update from it, and is taken afresh after ``broyden`` such updates; where no trial is
    better, the damping grows (and an updated Jacobian is taken afresh).  Deterministic: no random draw."""
    steps = replay.steps
    warm = full_length(np.asarray(warm, dtype=np.float64), steps)
    base = replay.run(warm[None])
    head0, r = replay.scores(base, aligned=True)
    basis = knot_basis(steps, replay.period, knots, start)
    dim = 2 * basis.shape[1]
    eye = fd_step * np.eye(dim)
    dampings, stretches = tuple(dampings), tuple(stretches)
    p, h_p, r0 = np.zeros(dim), float(head0[0]), r[0]
    best_p, best_h = p, h_p
    history, rollouts, scale, jac, updates, fresh, iterations = [h_p], 1, 1.0, None, 0, False, 0
    while scale < 1e8:
        if jac is None or updates >= broyden:
            if rollouts + 2 * dim + 1 + len(dampings) * len(stretches) > budget:
                break
            probes = np.vstack([p, p + eye, p - eye])
            heads, res = replay.scores(replay.run(_torques(warm, basis, probes)), aligned=True)
            rollouts += len(probes)
            jac = (res[1 : dim + 1] - res[dim + 1 :]).T / (2.0 * fd_step)  # (T, D)
            r0, updates, fresh = res[0], 0, True
            k = int(np.argmin(heads))
            if heads[k] < best_h:  # a probe that happens to be better is kept too
                best_p, best_h = probes[k].copy(), float(heads[k])
        if rollouts + len(dampings) * len(stretches) > budget:
            break
        g, h = jac.T @ r0, jac.T @ jac
        diag = np.maximum(np.diag(h), 1e-9 * max(float(np.max(np.diag(h))), 1e-300))
        trials = []
        for mu in dampings:
            step = np.linalg.lstsq(h + scale * mu * np.diag(diag), -g, rcond=None)[0]
            trials.extend(p + a * step for a in stretches)
        trials = np.array(trials)
        heads, res = replay.scores(replay.run(_torques(warm, basis, trials)), aligned=True)
        rollouts += len(trials)
        iterations += 1
        k = int(np.argmin(heads))
        if heads[k] < h_p:
            delta = trials[k] - p
            jac = jac + np.outer(res[k] - r0 - jac @ delta, delta) / (delta @ delta)  # Broyden's update
            p, h_p, r0 = trials[k], float(heads[k]), res[k]
            updates, fresh = updates + 1, False
            won = k // len(stretches)  # the lightest damping won: let the next step go further
            scale *= 0.3 if won == 0 else (3.0 if won == len(dampings) - 1 else 1.0)
            if h_p < best_h:
                best_p, best_h = p, h_p
        else:
            scale *= 10.0
            if not fresh:  # an updated Jacobian failed: take it afresh before damping more
                jac, scale = None, scale / 10.0
        history.append(best_h)
    return OptimizerResult(_torques(warm, basis, best_p[None])[0], best_h, float(head0[0]), iterations, rollouts,
                           history)  # fmt: skip


def _torques(warm: np.ndarray, basis: np.ndarray, params: np.ndarray) -> np.ndarray:
    """(K, T, 2): the warm start plus each parameter vector's correction (knot values, joint-major per knot)."""
    p = params.reshape(len(params), basis.shape[1], 2)
    return warm[None] + np.einsum("tm,kmj->ktj", basis, p)
