"""ContactForce-v0, one environment: the core (:mod:`.core`) with N = 1 behind Gymnasium's ``Env`` API."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ResetNeeded

from . import actions
from .config import make_config
from .core import LOOP_OBSERVATION_NAMES, OBSERVATION_NAMES, ContactForceCore, StepResult
from .reward import REWARD_TERMS
from .sensor import SENSOR_RANGE


def _bounds(*pairs):
    return {name: rng for names, rng in pairs for name in names}


#: Observation bounds and why they hold: angles are wrapped to [−π, π]; joint rates end the episode
#: above 200 rad/s, so the tip speed is below l1·200 + l2·400 = 600 m/s; positions lie within the
#: 2 m reach; the references are those of the tasks; the sensor saturates at ±1e4 N; fd is at most
#: 1.25 × 1000 N and ḟd at most 2π × 250 N/s; ∫ef over 4 s of |ef| ≤ 1.2e4 N stays below 1e5 N s.
OBSERVATION_BOUNDS = _bounds(
    (("q1", "q2"), (-np.pi, np.pi)),
    (("q1_dot", "q2_dot"), (-200.0, 200.0)),
    (("x", "y", "x_des", "y_des"), (-2.0, 2.0)),
    (("x_dot", "y_dot"), (-600.0, 600.0)),
    (("x_dot_des", "y_dot_des"), (-10.0, 10.0)),
    (("x_ddot_des", "y_ddot_des"), (-100.0, 100.0)),
    (("f_x", "f_y"), (-SENSOR_RANGE, SENSOR_RANGE)),
    (("f_des_x", "f_des_y"), (-2000.0, 2000.0)),
    (("f_dot_des_x", "f_dot_des_y"), (-1.0e4, 1.0e4)),
    (("ef_x", "ef_y"), (-2.0e4, 2.0e4)),
    (("int_ef_x", "int_ef_y"), (-1.0e5, 1.0e5)),
    (("contact",), (0.0, 1.0)),
    # observe_loop: the control period's and the delay's valid ranges; α of a first-order low-pass
    (("control_period",), (1.0e-4, 0.1)),
    (("sensor_delay",), (0.0, 100.0)),
    (("filter_alpha",), (0.0, 1.0)),
)


def observation_space(observe_loop: bool = False) -> spaces.Box:
    """The single env's observation space: finite physical bounds, each one a guarantee; with
    ``observe_loop`` the loop's entries (``LOOP_OBSERVATION_NAMES``) follow."""
    names = OBSERVATION_NAMES + (LOOP_OBSERVATION_NAMES if observe_loop else ())
    low = np.array([OBSERVATION_BOUNDS[n][0] for n in names], dtype=np.float32)
    high = np.array([OBSERVATION_BOUNDS[n][1] for n in names], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def validate_actions(action, shape: tuple[int, ...], mode: str, env_axis: bool = False) -> np.ndarray:
    """``action`` as a float64 array of ``shape``, or ValueError saying what was given.

    Only real numeric arrays pass (bool, int, float; not strings, objects, datetimes or masked
    arrays), and only finite values.  With ``env_axis`` the first axis indexes envs, and a
    non-finite value names its env.
    """
    if isinstance(action, np.ma.MaskedArray):
        raise ValueError(f"action must be a plain numeric array, not a masked array: {action!r}")
    kind = np.asarray(action).dtype.kind if not isinstance(action, (str, bytes)) and action is not None else "U"
    if kind not in "biuf":
        raise ValueError(f"action must be a real numeric array of shape {shape}, got {action!r}")
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"action must be a real numeric array of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} in {mode!r} mode, got shape {a.shape}")
    finite = np.isfinite(a)
    if not finite.all():
        if env_axis:
            bad = np.flatnonzero(~finite.reshape(a.shape[0], -1).all(axis=1)).tolist()
            raise ValueError(f"action of envs {bad} is not finite: {a[bad]}; no env's state changed")
        raise ValueError(f"action must be finite, got {a}; the environment's state is unchanged")
    return a


class PhysicalActions:
    """The public action mappings of both faces: analytic policies act in N, N m and gains through them.

    Needs ``self.core`` (a :class:`~rcforce_gym.core.ContactForceCore`) and ``self.config``.
    """

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of every observation entry (see the Observation Space table)."""
        return self.core.observation_names

    @property
    def position_gains(self):
        """The servo's position gains (ka kg, kv N s/m, kp N/m)."""
        return self.config.position_gains

    @property
    def stiffness_estimate(self) -> float:
        """K̂e (N/m) of the gains-mode law, unless a reset option overrides it."""
        return self.config.fixed["stiffness_estimate"]

    @property
    def control_period(self) -> float:
        """T, s: one control step."""
        return self.config.control_period

    @property
    def torque_action_max(self) -> float:
        """τ (N m) of a torque action of 1: the correction's scale (``torque_base`` "servo" or "poles"),
        or the raw range ``torque_limit`` or 100 N m (``torque_base="none"``)."""
        return self.core.torque_action_scale

    def action_to_v(self, action) -> np.ndarray:
        """Residual action → v (N): s a (``residual_base`` "position"; for "reaction_compensation"
        and "poles" the correction in free space, which grows to s_c a along a loaded direction), or
        v_s sinh(a asinh(v_max / v_s)) ("none")."""
        if self.config.residual_base == "none":
            return actions.action_to_v(action)
        return np.asarray(action, dtype=float) * self.config.residual_scale

    def v_to_action(self, v) -> np.ndarray:
        """Inverse of :meth:`action_to_v`; out-of-range values map outside [−1, 1] (and are clipped)."""
        if self.config.residual_base == "none":
            return actions.v_to_action(v)
        return np.asarray(v, dtype=float) / self.config.residual_scale

    def action_to_torque(self, action) -> np.ndarray:
        """Torque action → joint torques (N m): τ_max a, added to the servo's for ``torque_base`` "servo" and "poles"."""
        return actions.action_to_torque(action, self.torque_action_max)

    def torque_to_action(self, torque) -> np.ndarray:
        """Inverse of :meth:`action_to_torque`."""
        return actions.torque_to_action(torque, self.torque_action_max)

    def action_to_gains(self, action) -> np.ndarray:
        """Gains action (…, 3) → (kfp, kfv, kfi): placed poles on the estimated wall ("poles"), or
        log-uniform on ``GAIN_RANGES`` ("paper").  With ``gains_stiffness_margin`` the ωf range is
        the current episode's (env 0's in a vector env)."""
        if self.config.gains_parametrization == "poles":
            g = self.position_gains
            return actions.action_to_pole_gains(action, self.stiffness_estimate, g.ka, g.kv, g.kp, self._wf_top())
        return actions.action_to_gains(action)

    def gains_to_action(self, gains) -> np.ndarray:
        """Inverse of :meth:`action_to_gains` for one gain triple; gains must be positive."""
        if self.config.gains_parametrization == "poles":
            g = self.position_gains
            return actions.pole_gains_to_action(gains, self.stiffness_estimate, g.ka, g.kv, g.kp, self._wf_top())
        return actions.gains_to_action(gains)

    def _wf_top(self):
        """The ``gains_stiffness_margin`` table of env 0's episode, or None without a margin."""
        return None if self.config.gains_stiffness_margin is None else self.core.ep["wf_top"][0].copy()


class ContactForceEnv(PhysicalActions, gym.Env):
    """Two-link arm against a compliant wall: regulate the contact force while tracking position.

    ## Description

    The planar two-link rotational arm of Tanner & Kyriakopoulos, "Position and Force Control by
    Reaction Compensation" (§3.1): links of 1 m and 1 kg (uniform rods), base at the origin,
    gravity along −y.  Its tip starts at rest at (1, 1) m, moves towards (1.5, 0.886) m and meets
    a compliant wall at x = x0 (1.2 m) whose reaction is the paper's massless linear spring
    f = ke (x − x0)⁺ (150 N/m), computed by MuJoCo inside its own step and exactly normal to the
    wall.  Once a contact force is sensed the desired force switches from 0 to its target (20 N)
    along the wall normal; the tip must keep tracking its reference along the wall.  The wall may
    be tilted (``wall_normal_angle``): its plane turns about the nominal contact point, the spring
    acts along the true normal, the desired force is the target along it and the motion reference
    (the regulation target 0.3 m behind the wall, the tracking sinusoid) turns with it; policies
    see world-frame forces and references only.

    The environment contains the paper's inverse-dynamics position loop (eqs. 2–5, Ka = 1 kg,
    Kv = 20 N s/m, Kp = 100 N/m) as a servo, and the partial reaction compensation
    h = f + Λ Ka⁻¹ v that makes the error dynamics Ka ëp + Kv ėp + Kp ep = −v (design.md §2).
    The policy, the force law, the force sensor and the servo all run once per control step
    (``control_frequency``, 1 kHz by default); the servo's torque is held over the step (a digital
    controller's zero-order hold) while MuJoCo integrates it with RK4 in physics steps of at most
    1 ms.  Every measurement describes the state after the physics step (design.md §1).
    ``frame_skip`` control steps make one ``step``; with ``decide_at_contact`` the step in which
    contact is first sensed ends at that control step (it executes fewer), so that an agent
    deciding every few milliseconds meets the impact with a decision taken at it.

    ## Action Space

    ``Box(-1, 1, float32)`` in every mode.  The defaults are made for learners: a uniformly random
    action explores without ending the episode on the nominal wall.  The paper's exact semantics
    stay available (``residual_base="none"``, ``gains_parametrization="paper"``,
    ``torque_base="none"``), and the analytic policies use them.

    | mode | shape | default mapping | other options |
    |---|---|---|---|
    | ``"residual"`` | (2,) | v of eq. 7 (N) = s a, s = ``residual_scale`` = 100 N: a bounded law; a = 0 is pure position control | ``"reaction_compensation"``: v = v_RC + (s + σ (s_c − s)) a per direction, a bounded correction of the paper's law (paper's gains, K̂e = ``stiffness_estimate``) whose scale grows with the contact switch σ from s in free space to s_c = ``residual_contact_scale`` = 2000 N along a loaded direction (there 1000 N of v is what 1 N of force error gives the paper's law); ``"poles"``: the same correction of the law of the gains action ``poles_base_action`` (poles, in the loop's stable box with ``gains_stiffness_margin``), fixed per episode; ``"none"``: v = 20 N sinh(a asinh(1500)), |v| ≤ 3e4 N |
    | ``"gains"`` | (3,) | the force loop's poles on the estimated wall K̂e: ωf ∈ [30, 500] rad/s, ζ ∈ [0.5, 1.2], p ∈ [0.3, 30] 1/s, each log-uniform; kfp, kfv, kfi follow, and every action is stable on the estimated wall; the paper's (1000, 5, 6000) is the action (0.81, 0.59, 0.31); with ``gains_stiffness_margin`` m, ωf ∈ [30, ωf_top(ζ)], every action stable on the episode's own loop on walls from K̂e to m K̂e | ``"paper"``: kfp, kfv, kfi log-uniform on [100, 1e4] × [0.5, 50] × [600, 6e4]; a = 0 is the paper's gains |
    | ``"torque"`` | (2,) | joint torques (N m) = the servo's (v = 0, position control) + s_τ a, s_τ = ``torque_scale`` = 50 N m | ``"poles"``: the same correction on the servo driven by the law of the gains action ``poles_base_action`` (as the residual's "poles" base); ``"none"``: τ = a τ_max, τ_max = ``torque_limit`` or 100 N m |

    In ``"gains"`` mode the environment applies the reaction-compensation law
    v = kfp ef + kfv σ (ḟd − K̂e ẋ) + kfi ∫ef at every control step with the latest gains and
    ``stiffness_estimate`` K̂e, computed from the very observation vector the agent receives (so
    does the ``"reaction_compensation"`` residual base).  With ``gains_integral="bumpless"`` the
    last term is ∫ kfi ef dt instead (accumulated in float64 with the gains of each control
    step): the same law while the gains hold, and no jump of v when the agent changes kfi (with
    kfi ∫ef a tenfold kfi on a settled contact moves the force by 0.86 N, the bumpless term by
    0.015 N).  The poles mapping
    solves ka s³ + (kv + K̂e kfv) s² + (kp + K̂e kfp) s + K̂e kfi = ka (s² + 2ζωf s + ωf²)(s + p)
    for the gains (``rcforce_gym.actions``).  The public maps (``action_to_v``/``v_to_action``,
    ``action_to_torque``/``torque_to_action``, ``action_to_gains``/``gains_to_action``) follow the
    env's options.  Actions outside [−1, 1] are clipped and flagged in ``info["clipped"]``; an
    action that is not a finite real array of the right shape raises ``ValueError`` and changes
    nothing.

    ## Observation Space

    A flat float32 ``Box`` of physical values, names in ``observation_names``:

    | index | name | unit |
    |---|---|---|
    | 0–1 | q1, q2 (joint angles, wrapped to [−π, π]) | rad |
    | 2–3 | q1_dot, q2_dot | rad/s |
    | 4–5 | x, y (tip) | m |
    | 6–7 | x_dot, y_dot | m/s |
    | 8–9 | x_des, y_des | m |
    | 10–11 | x_dot_des, y_dot_des | m/s |
    | 12–13 | x_ddot_des, y_ddot_des | m/s² |
    | 14–15 | f_x, f_y: the force sensor's reading of the force the tip exerts on the wall | N |
    | 16–17 | f_des_x, f_des_y | N |
    | 18–19 | f_dot_des_x, f_dot_des_y | N/s |
    | 20–21 | ef_x, ef_y = fd − f (sensed) | N |
    | 22–23 | int_ef_x, int_ef_y = ∫ ef dt (rectangle rule, one control period) | N s |
    | 24 | contact: 1 while the sensed normal force exceeds the contact threshold | – |
    | 25 | control_period (``observe_loop=True`` only) | s |
    | 26 | sensor_delay (``observe_loop=True`` only) | control steps |
    | 27 | filter_alpha = 1 − exp(−2π ``force_filter_hz`` T), 1 without a filter (``observe_loop=True`` only) | – |

    The force, ef and ∫ef come from the force sensor model (bias, noise, saturation at ±1e4 N,
    low-pass, delay: see ``rcforce_gym.sensor``); the reward and the metrics use the true force.
    Every entry has a finite physical bound (``OBSERVATION_BOUNDS`` says why each holds).
    ``observe_loop=True`` appends the controller's own loop (entries 25–27): what any
    implementation knows of itself, not of the wall, the noise or the bias.  A fixed law that
    beats RC on a clean 1 kHz loop never touches the wall on the 500 Hz delayed, filtered, biased
    one, so an agent that trains on both needs to tell them apart.

    ## Rewards

    Per control step, r = r_force + r_position + r_torque (``rcforce_gym.reward``), in [−0.4, 0.9]
    by default ([−0.4 − w (c / 2 N)², 0.9] with the quadratic term below):

    - r_force = 0.3 / (1 + (e_f / 2 N)²) + 0.3 / (1 + (e_f / f_target)²) − w min(e_f², c²) σ / (2 N)²,
      e_f = f_goal − f_n with the true normal force; f_goal is fd after contact and the target
      force before it, so staying off the wall is not free, and the wide kernel rewards
      approaching it.  The quadratic part (w = ``reward_force_error``, 0 by default; c =
      ``reward_force_error_cap``; σ = 1 once contact is sensed, or throughout with
      ``reward_force_error_before_contact``) makes the return track the RMS force error after
      contact, the benchmark's metric: the kernels saturate above a few newtons, and the impact
      transient is most of that error.
    - r_position = 0.3 [1 / (1 + (e_t / 0.02 m)²) − min(|e_t| / 0.2 m, 1)], e_t the reference error
      along the wall: a kernel for precision and a linear cost that keeps a gradient far from the
      reference.
    - r_torque = −0.1 u / (1 + u), u = (‖τ‖ / 200 N m)²: bounded, so a brief impact transient costs
      little and sustained large torque costs up to 0.1.

    The reward of a ``step`` is the **mean** over the control steps it executed, so its range
    does not depend on ``frame_skip``; on the step that ends the episode for an unsafe
    force or an unstable simulation, ``reward_termination`` = −50 is added.  The terms are in
    ``info`` and sum to the reward.

    ## Starting State

    At rest, tip at (1, 1) m, elbow-down branch (q = (0, π/2) rad).  ``randomize`` draws the keys
    it names (or a default set) at every reset; ``reset(options=...)`` overrides any per-episode
    parameter for one episode (``wall_position``, ``wall_stiffness``, ``stiffness_estimate``,
    ``force_target``, ``force_noise_std``, ``force_bias``, ``sensor_delay``, ``force_filter_hz``,
    ``start_position``), validated like the constructor's arguments.

    ## Info

    Every step: ``time`` (s), ``force`` (sensed) and ``force_true`` (N, 2-vectors), ``force_desired``
    (N), ``position`` and ``position_desired`` (m), ``torque`` (N m), ``contact``, ``contact_time``
    (s or None), ``clipped``, ``sim_unstable``, ``unsafe_force``, the episode's ``wall_position``,
    ``wall_stiffness``, ``wall_normal`` and ``force_target``, ``gains`` (gains mode), and
    ``reward_<term>`` for each reward term (they sum to the reward).  With ``frame_skip > 1``,
    ``substeps`` lists the record of every control step of the ``step`` (time, forces, positions,
    torque, contact, clipped).

    ## Episode End

    - Truncation at the task's length: 2 s (regulation) or 4 s (tracking) of control steps.
    - Termination when the true normal force exceeds ``force_limit`` (``info["unsafe_force"]``)
      or the simulation is unstable (``info["sim_unstable"]``: a non-finite state or torque,
      a joint rate above 200 rad/s, or a MuJoCo instability warning).  The observation returned
      then is the last finite one; no NaN ever reaches an observation or a reward.
    - ``step`` after the end (or before the first ``reset``) raises ``gymnasium.error.ResetNeeded``.

    ## Arguments

    | argument | default | unit | valid | meaning |
    |---|---|---|---|---|
    | ``action_mode`` | ``"residual"`` | – | "residual", "torque", "gains" | what the action commands |
    | ``residual_base`` | ``"position"`` | – | "position", "reaction_compensation", "poles", "none" | residual mode: what the action adds to (see Action Space) |
    | ``poles_base_action`` | (0.7, 1.0, -0.3) | – | 3 numbers in [−1, 1] | ``residual_base`` or ``torque_base`` "poles": the gains action (poles parametrization) of the base law |
    | ``residual_scale`` | 100.0 | N | (0, 1e5] | residual mode: v (or, in free space, its correction) of an action of 1 |
    | ``residual_contact_scale`` | 2000.0 | N | (0, 1e5] | residual mode, reaction-compensation and poles bases: the correction of an action of 1 along a loaded direction (σ = 1) |
    | ``gains_parametrization`` | ``"poles"`` | – | "poles", "paper" | gains mode: the action's meaning |
    | ``torque_base`` | ``"servo"`` | – | "servo", "poles", "none" | torque mode: a correction on the position servo, on the servo driven by the "poles" base law, or raw torques |
    | ``torque_scale`` | 50.0 | N m | (0, 1e5] | torque mode with the servo or poles base: the correction of an action of 1 |
    | ``task`` | ``"regulation"`` | – | "regulation", "tracking" | scenario (design.md §3) |
    | ``wall_position`` | 1.2 | m | (1.02, 1.75 − force_target/wall_stiffness) | x0 of the wall plane |
    | ``wall_stiffness`` | 150.0 | N/m | (0, 1e5] | ke of the wall |
    | ``wall_normal_angle`` | 0.0 | rad | [−0.6, 0.6] | the wall's normal turned from +x about +z, through the nominal contact point (1.2, 0.9544) m; 0 = the paper's wall |
    | ``stiffness_estimate`` | None | N/m | (0, 1e5] | K̂e of the gains-mode law; None = ``wall_stiffness`` |
    | ``force_target`` | 20.0 | N | (0, min(force_limit, 1000)) | desired contact force |
    | ``frame_skip`` | 1 | control steps | 1 … 100 | control steps per ``step`` |
    | ``control_frequency`` | 1000.0 | Hz | [10, 10000] | rate of the policy, force law, sensor and servo |
    | ``physics_timestep`` | None | s | (0, 0.001], dividing the control period | MuJoCo's step; None = the largest ≤ 1 ms that divides the control period |
    | ``integrator`` | ``"RK4"`` | – | "RK4", "Euler", "implicitfast" | MuJoCo's integrator |
    | ``torque_limit`` | None | N m | (0, ∞) or None | symmetric actuator saturation; None = ideal |
    | ``force_noise_std`` | 0.0 | N | [0, 10] | std of white Gaussian sensor noise per axis |
    | ``force_bias`` | (0.0, 0.0) | N | each in [−100, 100] | constant sensor offset (x, y) |
    | ``sensor_delay`` | 0 | control steps | 0 … 100 | pure delay of the force reading |
    | ``force_filter_hz`` | None | Hz | (0, 1e6] or None | cutoff of the sensor's first-order low-pass; None = off |
    | ``randomize`` | False | – | False, True or a dict of ranges | per-reset randomization (``rcforce_gym.parameters``) |
    | ``force_limit`` | 200.0 | N | (0, ∞] | unsafe normal force: terminates the episode |
    | ``contact_threshold`` | 0.1 | N | (0, force_target) | sensed normal force above which contact is sensed, plus 3 noise std |
    | ``observe_loop`` | False | – | True, False | append the control period, the sensor delay and the filter's α to the observation |
    | ``reward_force_error`` | 0.0 | – | [0, 100] | weight of the reward's quadratic force error after contact (0: the kernels alone, as the residual and torque agents trained; the gains agents: 2 on the clean-loop conditions) |
    | ``reward_force_error_cap`` | 10.0 | N | (0, 1000] | the error above which the quadratic force error stops growing |
    | ``reward_force_error_before_contact`` | False | – | bool | the quadratic force error before contact too, against the target force (staying off the wall costs the capped error) |
    | ``gains_integral`` | ``"paper"`` | – | "paper", "bumpless" | gains mode: the integral term kfi ∫ef with the latest kfi (the paper's law), or ∫ kfi ef dt, which a change of kfi does not make jump (bumpless transfer) |
    | ``gains_stiffness_margin`` | None | – | [1, 100] or None | gains mode, poles (and the poles residual base's law): ωf's upper end, per ζ, is the fastest law stable on the episode's own sampled loop (control period, sensor delay, filter) on walls from K̂e to m K̂e (``rcforce_gym.control.fastest_stable_wf``); None = 500 rad/s, stable on K̂e at 1 kHz |
    | ``decide_at_contact`` | False | – | True, False | with ``frame_skip`` > 1: the step that first senses contact ends at that control step, so the next action is chosen at the impact (instead of up to frame_skip − 1 control steps later); the episode's duration is unchanged |
    | ``render_mode`` | None | – | None, "rgb_array", "depth_array", "human" | rendering |
    | ``width`` | 640 | px | ≥ 1 | render width |
    | ``height`` | 480 | px | ≥ 1 | render height |
    | ``camera_name`` | None | – | a camera of the model | render camera; None (and no camera_id) = ``"side_view"`` |
    | ``camera_id`` | None | – | a camera index | render camera by index (not with camera_name) |
    | ``default_camera_config`` | None | – | dict of MjvCamera fields | free camera (``camera_id=-1``) setup, as in Reacher-v5 |

    ``randomize=True`` draws the wall position (1.1–1.25 m), stiffness (50–600 N/m), target force
    (10–20 N), start (±5 cm) and sensor noise (0–0.05 N); a dict draws only the keys it names
    (any of ``rcforce_gym.parameters.RANDOMIZABLE``: add ``force_bias``, ``sensor_delay``,
    ``force_filter_hz``, ...).  The gains-mode law keeps ``stiffness_estimate`` (default: the
    constructor's ``wall_stiffness``) whatever wall is drawn.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 1000}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(
        self,
        action_mode: str = "residual",
        residual_base: str = "position",
        residual_scale: float = 100.0,
        residual_contact_scale: float = 2000.0,
        gains_parametrization: str = "poles",
        torque_base: str = "servo",
        torque_scale: float = 50.0,
        task: str = "regulation",
        wall_position: float = 1.2,
        wall_stiffness: float = 150.0,
        wall_normal_angle: float = 0.0,
        stiffness_estimate: float | None = None,
        force_target: float = 20.0,
        frame_skip: int = 1,
        control_frequency: float = 1000.0,
        physics_timestep: float | None = None,
        integrator: str = "RK4",
        torque_limit: float | None = None,
        force_noise_std: float = 0.0,
        force_bias: tuple[float, float] = (0.0, 0.0),
        sensor_delay: int = 0,
        force_filter_hz: float | None = None,
        randomize: bool | dict = False,
        force_limit: float = 200.0,
        contact_threshold: float = 0.1,
        observe_loop: bool = False,
        reward_force_error: float = 0.0,
        reward_force_error_cap: float = 10.0,
        reward_force_error_before_contact: bool = False,
        gains_integral: str = "paper",
        gains_stiffness_margin: float | None = None,
        decide_at_contact: bool = False,
        poles_base_action: tuple[float, float, float] = actions.POLES_BASE_ACTION,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera_name: str | None = None,
        camera_id: int | None = None,
        default_camera_config: dict[str, Any] | None = None,
    ):
        self.config = make_config(
            action_mode=action_mode,
            residual_base=residual_base,
            residual_scale=residual_scale,
            residual_contact_scale=residual_contact_scale,
            gains_parametrization=gains_parametrization,
            torque_base=torque_base,
            torque_scale=torque_scale,
            task=task,
            wall_position=wall_position,
            wall_stiffness=wall_stiffness,
            wall_normal_angle=wall_normal_angle,
            stiffness_estimate=stiffness_estimate,
            force_target=force_target,
            frame_skip=frame_skip,
            control_frequency=control_frequency,
            physics_timestep=physics_timestep,
            integrator=integrator,
            torque_limit=torque_limit,
            force_noise_std=force_noise_std,
            force_bias=force_bias,
            sensor_delay=sensor_delay,
            force_filter_hz=force_filter_hz,
            randomize=randomize,
            force_limit=force_limit,
            contact_threshold=contact_threshold,
            observe_loop=observe_loop,
            reward_force_error=reward_force_error,
            reward_force_error_cap=reward_force_error_cap,
            reward_force_error_before_contact=reward_force_error_before_contact,
            gains_integral=gains_integral,
            gains_stiffness_margin=gains_stiffness_margin,
            decide_at_contact=decide_at_contact,
            poles_base_action=poles_base_action,
        )
        from .rendering import RenderSettings

        self._render_settings = RenderSettings.make(
            render_mode, width, height, camera_name, camera_id, default_camera_config, self.metadata["render_modes"]
        )
        self.render_mode = render_mode
        self.core = ContactForceCore(self.config, 1)
        self._render_settings.check_camera(self.core.physics.model)
        c = self.config
        self.action_mode = c.action_mode
        self.task = c.task
        self.frame_skip = c.frame_skip
        self.torque_limit = c.torque_limit
        self.force_limit = c.force_limit
        self.contact_threshold = c.contact_threshold
        self.reward_weights = c.reward_weights
        self.metadata = {**self.metadata, "render_fps": int(np.round(1.0 / self.dt))}
        self.observation_space = observation_space(c.observe_loop)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(c.n_actions,), dtype=np.float32)
        self._renderer = None
        self._ended = None  # None before the first reset, else whether the episode has ended

    # --- properties users expect ---------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Simulated time of one ``step``: control period × ``frame_skip``, s (with ``decide_at_contact``
        the step that first senses contact is shorter: ``info["substeps"]`` has its control steps)."""
        return self.config.control_period * self.config.frame_skip

    @property
    def physics(self):
        """The :class:`rcforce_gym.physics.ArmWallPhysics` behind this env (one simulation)."""
        return self.core.physics

    # --- gymnasium API -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.core.rngs[0] = self.np_random  # the core draws from the env's own generator
        self.core.reset(options=options)
        self._ended = False
        return self.core.observation()[0], self._info(None)

    def step(self, action):
        if self._ended is None:
            raise ResetNeeded("call reset() before step()")
        if self._ended:
            raise ResetNeeded("the episode has ended (terminated or truncated): call reset() before step()")
        a = validate_actions(action, self.action_space.shape, self.action_mode)
        result = self.core.step(a[None], record=self.frame_skip > 1)
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        self._ended = terminated or truncated
        info = self._info(result)
        if self.render_mode == "human":
            self.render()
        return result.observation[0], float(result.reward[0]), terminated, truncated, info

    def _info(self, result: StepResult | None) -> dict[str, Any]:
        core = self.core
        info = _record_at(core.record_of(), 0)
        contact_time = float(core.contact_time[0]) if core.force_phase[0] else None
        p = core.params
        info.update(
            contact_time=contact_time,
            sim_unstable=bool(result is not None and result.sim_unstable[0]),
            unsafe_force=bool(result is not None and result.unsafe_force[0]),
            wall_position=float(p["wall_position"][0]),
            wall_stiffness=float(p["wall_stiffness"][0]),
            wall_normal=core.normal[0].copy(),
            force_target=float(p["force_target"][0]),
        )
        if self.action_mode == "gains":
            info["gains"] = core.gains[0].copy()
        terms = np.zeros(4) if result is None else result.reward_terms[0]
        info.update({f"reward_{k}": float(v) for k, v in zip(REWARD_TERMS, terms)})
        if result is not None and result.substeps:
            info["substeps"] = [
                _record_at(core.record_of(now), 0) for now in result.substeps[: int(result.substep_count[0])]
            ]
        return info

    # --- rendering ---------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array' or 'human' to make()")
            return None
        if self._ended is None:
            raise ResetNeeded("call reset() before render()")
        if self._renderer is None:
            from .rendering import SceneRenderer

            self._renderer = SceneRenderer(self.core.physics, self._render_settings)
        return self._renderer.render(self.render_mode, sim=0)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None  # ctypes pointers of the GL context do not pickle; a new one is made on demand
        return state


def _record_at(rec: dict[str, np.ndarray], i: int) -> dict[str, Any]:
    """Env i's per-control-step record as plain Python values and fresh arrays."""
    return {
        "time": float(rec["time"][i]),
        "force": rec["force"][i].copy(),
        "force_true": rec["force_true"][i].copy(),
        "force_desired": rec["force_desired"][i].copy(),
        "position": rec["position"][i].copy(),
        "position_desired": rec["position_desired"][i].copy(),
        "torque": rec["torque"][i].copy(),
        "contact": bool(rec["contact"][i]),
        "clipped": bool(rec["clipped"][i]),
    }
