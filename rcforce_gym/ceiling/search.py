"""The ceiling's local refinement of a warm start's torques (:func:`refine`): Levenberg-Marquardt (:func:`optimize`)
on a piecewise-linear correction of the warm start's realized motor torques, in stages, each with its own knots:

- ``impact``: knots dense around the warm start's own contact (the first step the tip touches the wall,
  :func:`rcforce_gym.ceiling.replay.contact_step_of`), from :data:`IMPACT_OFFSETS` before it to after it, where
  the headline's error is (the force rises to the target there); a knot that would fall before the episode's
  first step is moved to a free step between it and the first knot inside (:func:`knot_steps`: no knot twice,
  so an early contact keeps every knot);
- ``hold``: :data:`HOLD_KNOTS` knots evenly from :data:`HOLD_START` after the (new) contact to the end, the
  correction ramping in over :data:`HOLD_RAMP` before the first, the approach left as it is.

The least-squares residuals are the per-step force errors (:meth:`~rcforce_gym.ceiling.replay.EpisodeReplay.residuals`),
the Jacobian by central differences of copies of the episode stepped as one batch; every trial is judged by the
benchmark's own headline (:meth:`~rcforce_gym.ceiling.replay.EpisodeReplay.headlines`) and kept only where it is
lower.  Deterministic: no random draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rcforce_gym.ceiling.replay import EpisodeReplay, contact_step_of, full_length

#: the impact stage's knots (s, relative to the warm start's contact): dense around it
IMPACT_OFFSETS = (-0.2, -0.15, -0.11, -0.08, -0.06, -0.045, -0.035, -0.025, -0.018, -0.012, -0.006, 0.0, 0.006,
                  0.012, 0.02, 0.03, 0.042, 0.056, 0.072, 0.09, 0.11, 0.14, 0.2, 0.3)  # fmt: skip
#: the hold's knots: this many, evenly from HOLD_START after the contact to the episode's end (90 ms apart in a
#: 2 s episode), the correction ramping in over HOLD_RAMP before the first
HOLD_KNOTS = 20
HOLD_START = 0.14
HOLD_RAMP = 0.03
#: the stages in order and the share of the refinement's budget each takes
STAGES = (("impact", 0.6), ("hold", 0.4))
#: the refinement's default budget: whole-episode replays per episode
BUDGET = 0
#: finite-difference step of a knot's torque (N m): far above the simulation's rounding (1e-12 N m), small
#: against the rate limit's 1 N m per millisecond
FD_STEP = 0.05
#: Marquardt damping factors tried in each iteration's trial batch (relative to diag(JᵀJ))
DAMPINGS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
#: multiples of each damped step tried beside it
STRETCHES = (0.5, 1.0, 2.0)
#: Broyden updates of the Jacobian between two finite-difference ones
BROYDEN_STEPS = 3


def knot_steps(steps: int, times: Sequence[float], period: float) -> list[int]:
    """Control steps (within 1 … ``steps`` − 1, each once) for knots at ``times`` (s): each rounded to its step;
    those before step 1 are spread evenly over the free steps below the first knot inside, those past the end
    over the free steps above the last, so that an early (or late) contact keeps its knots (as many as there are
    free steps)."""
    if steps < 2:
        raise ValueError(f"steps must be >= 2, got {steps}")
    wanted = [round(t / period) for t in times]
    inside = sorted({k for k in wanted if 1 <= k <= steps - 1})
    below = sum(k < 1 for k in wanted)
    above = sum(k > steps - 1 for k in wanted)
    first = inside[0] if inside else steps
    last = inside[-1] if inside else 0
    # evenly over the free steps, the first (last) knot inside left out: no two knots on one step
    low = np.round(np.linspace(1, first, below + 1)[:-1]).astype(int) if below and first > 1 else []
    high = np.round(np.linspace(last, steps - 1, above + 1)[1:]).astype(int) if above and last < steps - 1 else []
    return sorted({*inside, *(int(k) for k in low), *(int(k) for k in high)})


def knot_basis(steps: int, knots: Sequence[int], start: int = 0) -> np.ndarray:
    """(T, M) piecewise-linear hat functions of control step t (0 … T − 1) on the knot steps ``knots`` (sorted,
    each once, all after ``start``): each 1 at its knot, 0 at its neighbours'; the first ramps in from step
    ``start`` (every one is 0 up to it), after the last the last one stays 1."""
    knots = np.asarray(knots, dtype=float)
    if knots.size == 0 or np.any(np.diff(knots) <= 0) or knots[0] <= start or knots[-1] > steps - 1:
        raise ValueError(f"knots must be increasing control steps in ({start}, {steps - 1}], got {knots.tolist()}")
    t = np.arange(steps, dtype=float)
    basis = np.zeros((steps, len(knots)))
    left = np.concatenate(([float(start)], knots[:-1]))
    for j, kt in enumerate(knots):
        basis[:, j] = np.clip((t - left[j]) / (kt - left[j]), 0.0, 1.0) * (t <= kt)
        if j + 1 < len(knots):
            basis[:, j] += np.clip((knots[j + 1] - t) / (knots[j + 1] - kt), 0.0, 1.0) * (t > kt)
        else:
            basis[:, j] += t > kt
    return basis


@dataclass
class OptimizerResult:
    """The best sequence an optimization found (realized motor torques, T × 2 N m), its headline, the warm
    start's, and what it cost."""

    torques: np.ndarray
    headline: float
    start_headline: float
    iterations: int
    rollouts: int
    history: list[float] = field(default_factory=list)


@dataclass
class Refinement:
    """:func:`refine`'s result: the best sequence and its headline, and each stage's (name, headline after it,
    its replays)."""

    torques: np.ndarray
    headline: float
    stages: list[tuple[str, float, int]]

    @property
    def rollouts(self) -> int:
        return sum(s[2] for s in self.stages)

    @property
    def iterations(self) -> int:
        return len(self.stages)


def impact_knots(replay: EpisodeReplay, torques: np.ndarray, offsets: Sequence[float] = IMPACT_OFFSETS) -> list[int]:
    """The impact stage's knot steps about ``torques``' own contact (the middle of the episode without one)."""
    c = contact_step_of(replay, torques)
    c = replay.steps // 2 if c is None else c
    return knot_steps(replay.steps, [c * replay.period + o for o in offsets], replay.period)


def refine(replay: EpisodeReplay, warm: np.ndarray, budget: int) -> Refinement:
    """The stages of :data:`STAGES` on the warm start ``warm`` (T, 2) N m, at most ``budget`` replays together,
    each stage from the best so far."""
    best = full_length(np.asarray(warm, dtype=np.float64), replay.steps)
    h = float(replay.headlines(replay.run(best[None]))[0])
    stages, used = [], 1
    for name, share in STAGES:
        left = int(share * budget) if name != STAGES[-1][0] else budget - used
        if name == "hold":
            c = contact_step_of(replay, best)
            c = replay.steps // 2 if c is None else c
            first = c + round(HOLD_START / replay.period)
            if first >= replay.steps - 2:
                stages.append((name, h, 0))
                continue
            knots = np.unique(np.round(np.linspace(first, replay.steps - 1, HOLD_KNOTS)).astype(int))
            result = optimize(replay, best, left, knots, start=first - round(HOLD_RAMP / replay.period))
        else:
            result = optimize(replay, best, left, impact_knots(replay, best))
        used += result.rollouts
        if result.headline < h:
            best, h = result.torques, result.headline
        stages.append((name, h, result.rollouts))
    return Refinement(best, h, stages)


def optimize(replay: EpisodeReplay, warm: np.ndarray, budget: int, knots: Sequence[int], start: int = 0,
             fd_step: float = FD_STEP, dampings: Sequence[float] = DAMPINGS, stretches: Sequence[float] = STRETCHES,
             broyden: int = BROYDEN_STEPS) -> OptimizerResult:  # fmt: skip
    """Levenberg-Marquardt on a piecewise-linear correction δτ(t) = Φ(t) p of the warm start ``warm`` (T, 2) N m,
    Φ the hat functions on the knot steps ``knots`` from step ``start`` on (:func:`knot_basis`), one value per
    knot and joint; at most ``budget`` replays of the episode.

    The Jacobian of the residuals (:meth:`EpisodeReplay.residuals`) is taken by central differences, its 2D + 1
    copies stepped as one batch (a torque at its rate limit clamps one side; the other keeps its slope).  Each
    iteration then steps one batch of trials: the damped Gauss-Newton step for each damping factor (relative to
    diag(JᵀJ), times an adaptive scale) and each stretch of it.  The best trial is kept where it lowers the
    benchmark's headline: the Jacobian then takes a Broyden update from it, and is taken afresh after
    ``broyden`` such updates; where no trial is better, the damping grows (and an updated Jacobian is taken
    afresh).  The result is the best sequence's realized motor torques (after the actuator's clamps).
    Deterministic: no random draw."""
    steps = replay.steps
    warm = full_length(np.asarray(warm, dtype=np.float64), steps)
    base = replay.run(warm[None])
    h_p = float(replay.headlines(base)[0])
    head0, r0 = h_p, replay.residuals(base)[0]
    basis = knot_basis(steps, knots, start)
    dim = 2 * basis.shape[1]
    eye = fd_step * np.eye(dim)
    dampings, stretches = tuple(dampings), tuple(stretches)
    p = np.zeros(dim)
    best_p, best_h = p, h_p
    history, rollouts, scale, jac, updates, fresh, iterations = [h_p], 1, 1.0, None, 0, False, 0
    while scale < 1e8:
        if jac is None or updates >= broyden:
            if rollouts + 2 * dim + 1 + len(dampings) * len(stretches) > budget:
                break
            probes = np.vstack([p, p + eye, p - eye])
            run = replay.run(_torques(warm, basis, probes))
            heads, res = replay.headlines(run), replay.residuals(run)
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
        run = replay.run(_torques(warm, basis, trials))
        heads, res = replay.headlines(run), replay.residuals(run)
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
    final = replay.run(_torques(warm, basis, best_p[None]))
    rollouts += 1
    return OptimizerResult(replay.realized(final, 0), float(replay.headlines(final)[0]), head0, iterations, rollouts,
                           history)  # fmt: skip


def _torques(warm: np.ndarray, basis: np.ndarray, params: np.ndarray) -> np.ndarray:
    """(K, T, 2): the warm start plus each parameter vector's correction (knot values, joint-major per knot)."""
    p = params.reshape(len(params), basis.shape[1], 2)
    return warm[None] + np.einsum("tm,kmj->ktj", basis, p)
