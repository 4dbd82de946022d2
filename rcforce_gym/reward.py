"""The dense reward of one control step: a compiled per-env function the observer kernel calls for each env.

    r = r_force + r_position + r_torque            (+ r_termination on the step that ends an episode)

- r_force = 0.3 / (1 + (e_f / 2 N)²) + 0.3 / (1 + (e_f / f_target)²) − w min(e_f², c²) σ / (2 N)²,
  e_f = f_goal − f_n: the true normal force against fd after contact and against the target force
  before it, so staying off the wall is not free; the wide kernel rewards approaching the wall
  from afar.  (A third, 0.5 N kernel for precision was tried: the gains agents it trained had a
  higher validation RMS error.)  The quadratic part is an option, off by default (w =
  ``reward_force_error`` = 0; c = ``reward_force_error_cap`` = 10 N; σ = 1 once contact is sensed,
  the phase the RMS force error metric measures, or throughout with
  ``reward_force_error_before_contact``, so that staying off the wall costs the capped error).  It
  makes the return track that metric: the kernels saturate above a few newtons, so a slow force
  rise or a 25 % overshoot at the impact, which is most of an episode's RMS error, cost a learner
  almost nothing (a gains agent trained on the kernels scored the same return, 318.3 against
  318.5, as a fixed law with 0.55 N less RMS error on the nominal wall; at w = 2, c = 10 N: 163
  against 274).  The shipped gains agents
  train with w = 2, c = 20 N on the clean-loop conditions and w = 0 under the 500 Hz sensor loop
  (nominal regulation 0.96 N mean over seeds, against 1.34 N for the kernels alone; 0.86 N with
  the stable pole box and start, 0.79 N deciding at the impact too: the current recipe); with the term
  on every condition, 2 of 6 gains runs kept a terminating validation episode at every
  checkpoint, and a residual agent learned to stay off the wall (with the term before contact
  too, one reached it: 1.90 N nominal regulation; measured on the ideal arm, git history's agents/trained/README.md).
- r_position = 0.3 [1 / (1 + (e_t / 0.02 m)²) − min(|e_t| / 0.2 m, 1)], e_t the reference error
  along the wall tangent: a kernel for precision and a linear cost that keeps a gradient far from
  the reference (without it an agent in residual mode learned to leave the reference).
- r_torque = −0.1 u / (1 + u), u = (‖τ‖ / 200 N m)²: bounded, so a brief impact transient costs
  little and sustained large torque costs up to 0.1.

Each control step's reward lies in [−0.4 − w (c / 2 N)², 0.9] ([−0.4, 0.9] by default).

``reward_mode="headline"`` (a training reward that pays what the benchmark scores) replaces r_force by

    r_force = −min(e_h, c_h)² / (2 N)²

on every control step after the touch (the first with a physical contact force, as the headline's
:func:`rcforce_gym.measurement.metrics.touch_index`), e_h = f_ref − f_n the true normal force against the task's
force profile started at the touch (:func:`rcforce_gym.measurement.metrics.scored_reference`), c_h =
``reward_headline_cap``: summed over an episode it is −Σ e_h² / (2 N)², the headline's squared error (N² per
step) up to the cap (tests/test_reward_headline.py).  Before the touch each control step costs ρ
(``reward_headline_approach``, 0.1) of the target's, −ρ min(target, c_h)² / (2 N)²: without it a discounted return
pays for delaying the touch, which moves every later cost further off (ablation D of docs/training.md learned to
touch the nominal wall at 0.84 s, not 0.15 s).  An episode that ends without scoring what the headline scores pays
it on its last step: a termination every step it did not run at
its target (the headline counts each so), an episode that ends untouched the target over the task's length
after the touch (the headline scores it at its target): staying off the wall does not earn.  r_position and
r_torque stay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._jit import jit, stage

REWARD_TERMS = ("force", "position", "torque", "termination")
#: ``reward_mode``: the saturating kernels (v0's), or the headline's squared error
REWARD_MODES = ("kernels", "headline")


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the dense reward."""

    force: float = 0.6
    force_scale: float = 2.0  #: N
    position: float = 0.3
    position_scale: float = 0.02  #: m
    position_range: float = 0.2  #: m
    torque: float = 0.1
    torque_scale: float = 200.0  #: N m
    termination: float = 50.0
    force_error: float = 0.0  #: weight of the quadratic force error after contact (off by default)
    force_error_cap: float = 25.0  #: its cap on (e_f / force_scale)²: (10 N / 2 N)²
    force_error_before_contact: bool = False  #: the quadratic term before contact too (σ = 1 throughout)
    headline: bool = False  #: r_force the headline's squared error from the touch (``reward_mode="headline"``)
    headline_cap: float = 40.0  #: N: the error above which its square stops growing
    headline_approach: float = 0.1  #: ρ: the share of the target's squared error each step before the touch costs

    def as_array(self) -> np.ndarray:
        """(force, force_scale, position, position_scale, position_range, torque, torque_scale, force_error,
        force_error_cap, force_error_before_contact as 0/1, headline as 0/1, headline_cap, headline_approach), for
        kernels."""
        return np.array(
            [
                self.force,
                self.force_scale,
                self.position,
                self.position_scale,
                self.position_range,
                self.torque,
                self.torque_scale,
                self.force_error,
                self.force_error_cap,
                float(self.force_error_before_contact),
                float(self.headline),
                self.headline_cap,
                self.headline_approach,
            ]
        )


@jit
def reward_terms_at(normal_force, goal_force, force_target, tangential_error, tau0, tau1, force_phase, w):
    """One env's (r_force, r_position, r_torque) of one control step.

    Args:
        normal_force: true normal force on the wall, N.
        goal_force: fd after contact, the target force before it, N.
        force_target: the episode's target force, N.
        tangential_error: reference minus tip position along the wall tangent, m.
        tau0, tau1: applied joint torques, N m.
        force_phase: contact has been sensed (σ of the quadratic force error).
        w: the weights and scales, :meth:`RewardWeights.as_array`.
    """
    e_t = tangential_error / w[3]
    r_position = w[2] * (1.0 / (1.0 + e_t * e_t) - min(abs(tangential_error) / w[4], 1.0))
    u = (tau0 * tau0 + tau1 * tau1) / (w[6] * w[6])
    r_torque = -w[5] * u / (1.0 + u)
    if w[10] > 0.0:  # the headline's error: the kernel's caller scores it from the touch (headline_error_at)
        return 0.0, r_position, r_torque
    err = goal_force - normal_force
    e_f, e_wide = err / w[1], err / force_target
    r_force = 0.5 * w[0] * (1.0 / (1.0 + e_f * e_f) + 1.0 / (1.0 + e_wide * e_wide))
    if force_phase or w[9] > 0.0:
        r_force -= w[7] * min(e_f * e_f, w[8])
    return r_force, r_position, r_torque


@jit
def headline_error_at(reference, normal_force, w):
    """``reward_mode="headline"``: one control step's r_force after the touch, −min(|e|, c_h)² / (2 N)², e =
    ``reference`` − ``normal_force`` (N), ``w`` :meth:`RewardWeights.as_array`."""
    e = min(abs(reference - normal_force), w[11]) / w[1]
    return -e * e


@jit
def headline_lost_at(force_target, steps, w):
    """``reward_mode="headline"``: what ``steps`` control steps the headline scores at the target force (N) cost,
    −steps min(target, c_h)² / (2 N)² (a termination's steps not run, an untouched episode's scored length)."""
    e = min(force_target, w[11]) / w[1]
    return -steps * e * e


@stage
def headline_lost(r, e, terminated, weights):
    """``reward_mode="headline"``: what the headline scores that the episode will not run, into ``r.terms[0]``: a
    termination after the touch, each step to the episode's end at its target (the headline counts each so); an
    episode that ends before touching, the target over the scored length (``end_after_contact``, else the task's)."""
    scored = e.end_after_touch if e.end_after_touch >= 0 else e.episode_steps
    if e.touched and terminated:
        end = e.episode_steps if e.end_after_touch < 0 else min(e.episode_steps, e.touch_step + e.end_after_touch)
        steps = max(end - e.step_count, 0)
    else:
        steps = scored
    r.terms[0] += headline_lost_at(e.force_target, float(steps), weights)
