"""ContactForce-v0, one environment: the core (:mod:`.core`) with N = 1 behind Gymnasium's ``Env`` API."""

from __future__ import annotations

import inspect
from textwrap import indent
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from . import arguments
from .actions import mappings_table
from .actuator import has_torque_limit
from .arguments import arguments_table
from .core import StepResult
from .faces import GymnasiumFace, single_spaces
from .reward import REWARD_TERMS
from .spaces import validate_actions


class ContactForceEnv(GymnasiumFace, gym.Env):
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
    h = f + Λ Ka⁻¹ v that makes the error dynamics Ka ëp + Kv ėp + Kp ep = −v (docs/design.md §2).
    The policy, the force law, the force sensor and the servo all run once per control step
    (``control_frequency``, 1 kHz by default); the servo's torque is held over the step (a digital
    controller's zero-order hold) while MuJoCo integrates it with RK4 in physics steps of at most
    1 ms.  Every measurement describes the state after the physics step (docs/design.md §1).
    ``frame_skip`` control steps make one ``step``; with ``decide_at_contact`` the step in which
    contact is first sensed ends at that control step (it executes fewer), so that an agent
    deciding every few milliseconds meets the impact with a decision taken at it.

    ## Action Space

    ``Box(-1, 1, float32)`` in every mode.  The defaults are made for learners: a uniformly random
    action explores without ending the episode on the nominal wall of the ideal arm; on a rated arm
    only with ``rated_authority``, which fits the action's authority to its drives (the v1 presets:
    the table under the registered ids says what a random policy does on each).  The paper's exact semantics
    stay available (``residual_base="none"``, ``gains_parametrization="paper"``,
    ``torque_base="none"``), and the analytic policies use them.

    ACTION_TABLE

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

    | index | name | unit | source (what a real controller has) |
    |---|---|---|---|
    | 0–1 | q1, q2 (joint angles, wrapped to [−π, π]) | rad | the joint encoders |
    | 2–3 | q1_dot, q2_dot | rad/s | the joint encoders |
    | 4–5 | x, y (tip) | m | the encoders through the arm's kinematics (link lengths: configuration) |
    | 6–7 | x_dot, y_dot | m/s | the same |
    | 8–9 | x_des, y_des | m | the task's reference (configuration) |
    | 10–11 | x_dot_des, y_dot_des | m/s | the same |
    | 12–13 | x_ddot_des, y_ddot_des | m/s² | the same |
    | 14–15 | f_x, f_y: the force sensor's reading of the force the tip exerts on the wall | N | the F/T sensor through its pipeline |
    | 16–17 | f_des_x, f_des_y | N | the task's reference, switched on at the sensed contact |
    | 18–19 | f_dot_des_x, f_dot_des_y | N/s | the same |
    | 20–21 | ef_x, ef_y = fd − f (sensed) | N | computed from the two above |
    | 22–23 | int_ef_x, int_ef_y = ∫ ef dt (rectangle rule, one control period) | N s | computed |
    | 24 | contact: 1 while the sensed normal force exceeds the contact level | – | the reading against the configured level |
    | 25 | control_period (``observe_loop=True`` only) | s | configuration |
    | 26 | sensor_delay (``observe_loop=True`` only) | control steps | configuration (the bus) |
    | 27 | filter_alpha = 1 − exp(−2π ``force_filter_hz`` T), 1 without a filter (``observe_loop=True`` only) | – | configuration (the filter setting) |
    | then | tau_1, tau_2: the drives' torque commands of the last control period, after their limits (``observe_drive=True`` only, after the loop's and the history's entries) | N m | the drive's own command (what the controller sent, as the drive's rate and torque limits passed it: both are the drive's datasheet values) |
    | then | last_action_0 … last_action_{n−1}: the last action, clipped to [−1, 1] (``observe_drive=True``) | – | the controller's own output |
    | then | f_dot_x, f_dot_y: the sensed force's change over the last control period, over the period (``observe_drive=True``) | N/s | the F/T sensor's last two readings |
    | then | time_since_contact: since the sensed contact, 0 before, held at 0.25 s (``TIME_SINCE_CONTACT_CAP``: the hold beyond looks alike) (``observe_drive=True``) | s | the controller's clock and its contact detection |
    | then | stiffness_identified: the wall's stiffness fitted online, the configured K̂e until the fit is ready (``observe_drive=True``) | N/m | the adaptive anchor's least-squares fit (its lag capped at 15 steps) (``rcforce_gym.identification``) of the sensed f_x against the tip's x one sensor lag earlier (the delay and the filter's group delay: configuration), from 1 N on, ready after 20 samples over 0.5 mm |

    No entry reads a per-episode hidden draw (the wall, the offset, its drift, the noise, the payload,
    the link masses, the friction, the torque constant) other than through the plant's response and the
    sensor's reading; the contact level is the configured threshold plus ``NOISE_BAND`` times the
    sensor's rated noise (``force_noise_rating``; without it, v0's rule: the episode's noise).
    ``observe_history`` appends the past control steps' f, x and ẋ: the same sources.  The sensor
    pipeline: the reading (the wall force, with a rated arm's tool the tool's weight and inertia, the
    offset ``force_bias + force_drift t``, white noise, saturation), low-pass, delay; with a tool, less
    the nominal tool's load from the measured motion; with ``tare_force``, less the tare (the tared reading
    stays within the sensor's range: a saturated reading less a negative offset reads the range).

    The force, ef and ∫ef come from the force sensor model (bias, noise, saturation at ±1e4 N,
    low-pass, delay: see ``rcforce_gym.sensor``); the reward and the metrics use the true force.
    Every entry has a finite physical bound (``OBSERVATION_BOUNDS`` says why each holds).
    ``observe_loop=True`` appends the controller's own loop (entries 25–27): what any
    implementation knows of itself, not of the wall, the noise or the bias.  A fixed law that
    beats RC on a clean 1 kHz loop never touches the wall on the 500 Hz delayed, filtered, biased
    one, so an agent that trains on both needs to tell them apart.

    ## Rewards

    Per control step, r = r_force + r_position + r_torque (``rcforce_gym.reward``), in [−0.4, 0.9]
    by default ([−0.4 − w (c / 2 N)², 0.9] with the quadratic term below; with ``reward_mode="headline"`` r_force
    reaches −(c_h / 2 N)² = −400 a control step, and a termination's lost steps add up to −(steps left) ×
    min(target, c_h)² / (2 N)² / ``frame_skip`` on its last step):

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

    ``reward_mode="headline"`` (the classic corrections' presets, ``ContactForceTorqueHybrid-v0`` and
    ``ContactForceTorqueImpedance-v0``) replaces r_force by the benchmark's own score: −min(|e_h|, c_h)² / (2 N)² on
    every control step after the touch (the first with a true contact force, the headline's clock), e_h the true
    normal force's error against the task's force profile started at the touch, c_h = ``reward_headline_cap`` (40 N);
    before the touch each step costs ``reward_headline_approach`` ρ = 0.1 of the target's squared error (a discounted
    return would otherwise pay for touching late); a termination costs each step the headline would still score at
    its target, an episode that ends untouched the target over the scored length. Its force term is the **sum** over
    the step's control steps over ``frame_skip`` (not their mean), so that an episode's summed force term ×
    ``frame_skip`` × (2 N)² is minus the headline's squared error summed over its scored steps, less ρ target² per
    step before the touch (tests/test_reward_headline.py). ``end_after_contact``
    (training only, never set by the evaluation) ends an episode that long after its touch.

    The reward of a ``step`` is the **mean** over the control steps it executed, so its range
    does not depend on ``frame_skip``; on the step that ends the episode for an unsafe
    force or an unstable simulation, ``reward_termination`` = −50 is added.  The terms are in
    ``info`` and sum to the reward.

    ## Starting State

    At rest, tip at (1, 1) m, elbow-down branch (q = (0, π/2) rad).  ``randomize`` draws the keys
    it names (or a default set) at every reset; ``reset(options=...)`` overrides any per-episode
    parameter for one episode (``wall_position``, ``wall_stiffness``, ``stiffness_estimate``,
    ``force_target``, ``force_noise_std``, ``force_bias``, ``force_drift``, ``sensor_delay``,
    ``force_filter_hz``, the rated arm's ``payload``, ``link_mass_scale``, ``friction_scale``,
    ``viscous_friction`` and ``torque_constant_scale``, ``start_position``), validated like the
    constructor's arguments and on the worst case of what they can draw (every start in front of every
    wall, friction that cannot reverse a joint, ...), so that a reset either is refused at once or never
    fails; a refused reset changes nothing, the env's generator neither.

    ## The rated arm

    ``actuator="franka_research_3"`` (``rcforce_gym.actuator``) puts rated joint drives between the servo
    and MuJoCo: per-joint torque limits (87 N m), a torque rate limit (1000 N m/s), Coulomb and viscous
    friction, the drives' torque constant, and a rated speed (2.62 rad/s) past which the episode ends
    (``info["unsafe_speed"]``).  The servo's inverse dynamics then uses the nominal arm (the MJCF's links
    and the configured ``tool_mass``), while the plant may carry a per-episode ``payload``, scaled links,
    friction and torque constant (``randomize`` draws them).  ``tool_mass`` puts a tool beyond the force
    sensor, which reads its weight and inertia; the sensor pipeline removes them as the controller can
    know them (the nominal tool times the tip's acceleration from its velocity readings).  The sensor's
    offset drifts (``force_drift``), and ``force_noise_rating`` sets the contact level and the tare's
    band from a datasheet noise figure instead of the episode's noise.  ``ContactForceRated-v0`` is the
    default interface on it; docs/benchmark.md, "The rated arm", gives each value's source.

    ## Info

    Every step: ``time`` (s), ``force`` (sensed) and ``force_true`` (N, 2-vectors), ``force_desired``
    (N), ``position`` and ``position_desired`` (m), ``torque`` (N m; at a reset the torque the drives
    hold the arm with: a rated arm's nominal gravity torques within its limits, an ideal actuator's 0),
    ``contact``, ``contact_time``
    (s or None), ``clipped``, ``joint_velocity`` (rad/s), ``sim_unstable``, ``unsafe_force``,
    ``unsafe_speed``, the episode's ``wall_position``, ``wall_stiffness``, ``wall_normal``,
    ``force_target``, ``episode_duration`` (s), ``force_profile`` (the task's force sinusoid: ratio, Hz) and per-joint ``torque_limit`` (N m; absent for ideal
    actuators), ``gains``
    (gains mode), and
    ``reward_<term>`` for each reward term (they sum to the reward).  With ``frame_skip > 1``,
    ``substeps`` lists the record of every control step of the ``step`` (time, forces, positions,
    torque, contact, clipped).

    ## Episode End

    - Truncation at the task's length: 2 s (regulation) or 4 s (tracking) of control steps.
    - Termination when the true normal force exceeds ``force_limit`` (``info["unsafe_force"]``), a
      joint of a rated actuator runs past its rated speed (``info["unsafe_speed"]``), or the simulation
      is unstable (``info["sim_unstable"]``: a non-finite state or torque,
      a joint rate above 200 rad/s, or a MuJoCo instability warning).  The observation returned
      then is the last finite one; no NaN ever reaches an observation or a reward.
    - ``step`` after the end (or before the first ``reset``) raises ``gymnasium.error.ResetNeeded``.

    ## Arguments

    Every argument is a keyword of ``gymnasium.make``, defined once in
    :data:`rcforce_gym.arguments.ARGUMENTS` (this table is printed from it); the registered
    presets (``rcforce_gym.presets``) set some of them.

    ARGUMENT_TABLE

    ``randomize=True`` draws the wall position (1.1–1.25 m), stiffness (50–600 N/m), target force
    (10–20 N), start (±5 cm) and sensor noise (0–0.05 N); a dict draws only the keys it names
    (any of ``rcforce_gym.episode.RANDOMIZABLE``: add ``force_bias``, ``sensor_delay``,
    ``force_filter_hz``, ...).  The gains-mode law keeps ``stiffness_estimate`` (default: the
    constructor's ``wall_stiffness``) whatever wall is drawn.

    ## Version History

    ``ContactForce-v0`` and each preset of ``rcforce_gym.presets`` started at v0.  A preset whose dynamics,
    action map, reward or observation change gets a new version, so that a result or an agent always names
    the environment it was made on: its old id goes to ``rcforce_gym.presets.RETIRED``, and
    ``gymnasium.make`` of it raises ``gymnasium.error.DeprecatedEnv`` naming the successor, or, where shipped
    agents and the evaluation act through it, stays registered beside it (Gymnasium then warns that it is out
    of date).  A new preset, or a new argument whose default keeps the behaviour, needs no new version.

    * v0: initial version: the paper's two-link arm against a compliant wall on MuJoCo, the regulation
      and tracking tasks, the residual, gains and torque action modes, the observation and the dense
      reward above, and the presets of the registered ids.  Later arguments whose defaults keep v0's
      behaviour: the rated arm (``actuator``, ``tool_mass``, the plant's draws), the sensor's
      ``force_drift`` and ``force_noise_rating``; a new id: ``ContactForceRated-v0``.
    * v1 of the learner presets (``ContactForceRated-v1``, ``ContactForceStableGains-v1``,
      ``ContactForceGains-v1``, ``ContactForceResidualPoles-v1``, ``ContactForceTorquePoles-v1``,
      ``ContactForceResidual-v1``, ``ContactForceMemory-v1``, ``ContactForceOracle-v1``,
      ``ContactForceTorque-v1``), beside their v0: on the rated arm a uniformly random action ended every
      episode of each v0 at the rated speed (0 of 20, after a median 0.09–0.48 s), and survives on each v1
      (20 of 20).  The action's authority fits the rated drives (``rated_authority=True``): v and a torque
      correction keep what the drive can take back before the rated speed, and raw torques span the drive's
      rating (87 N m, not 100 N m, whose top 13 % always clipped); the gains boxes are stable up to 32 K̂e, not
      8 (the rated arm's tuned box: the faster laws of the 8 K̂e box meet the drives' rate limit on stiffer
      walls); the poles bases are the stable-poles law tuned on the rated arm, (−0.9, 1, 0) in the box up to
      32 K̂e, not the box's fastest corner (which the drives' rate limit turns into a limit cycle).  On ideal
      drives ``ContactForceResidual-v1``, ``ContactForceTorque-v1`` and ``ContactForceOracle-v1`` act as their
      v0, bit for bit.  ``ContactForce-v0`` itself keeps v0 (``rated_authority`` is off by default): its
      defaults with the v1 map on the rated arm are ``ContactForceRated-v1``.
    * ``ContactForceAdaptive-v1``: the adaptive anchor's interface, its raw gains on a rated arm on the ranges
      its drives hold (``gains_parametrization="rated"``: kfp 0.5–1e3, kfv 0.05–5 s, kfi 1–1e4 1/s); v0's
      are the paper's, whose floors (kfp 100, kfv 0.5 s, kfi 600 1/s) ended every development episode of the
      anchor at the rated speed.  On ideal drives it acts as v0, bit for bit.
    * New ids (v0), new arguments whose defaults keep every id's behaviour: ``ContactForceTorqueHybrid-v0`` and
      ``ContactForceTorqueImpedance-v0`` (``torque_base="hybrid"`` / ``"impedance"``: a ±8 N m correction of the
      tuned classic law, which runs in the kernel as its baseline does; ``observe_drive``; ``reward_mode=
      "headline"``); ``end_after_contact`` (training only).
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "render_fps": 1000}  # noqa: RUF012 (Gymnasium's convention)

    def __init__(self, render_mode: str | None = None, **kwargs: Any):
        self._setup("ContactForceEnv", kwargs, render_mode)
        c = self.config
        self.task = c.task
        self.frame_skip = c.frame_skip
        self.torque_limit = c.torque_limit
        self.force_limit = c.force_limit
        self.contact_threshold = c.contact_threshold
        self.reward_weights = c.reward_weights
        self.observation_space, self.action_space = single_spaces(c)
        self._ended = None  # None before the first reset, else whether the episode has ended
        self._action_shape, self._record_substeps = self.action_space.shape, self.frame_skip > 1
        self._episode_info: dict[str, Any] = {}  # the info entries fixed for an episode, set at its reset

    # --- properties users expect ---------------------------------------------------------------
    @property
    def physics(self):
        """The :class:`rcforce_gym.physics.ArmWallPhysics` behind this env (one simulation)."""
        return self.core.physics

    # --- gymnasium API -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        plans = self.core.check_reset(options=options)  # a refused reset changes nothing, the generator neither
        super().reset(seed=seed)
        self.core.rngs[0] = self.np_random  # the core draws from the env's own generator
        self.core.reset(options=options, plans=plans)
        self._ended = False
        p = self.core.params
        self._episode_info = {"wall_position": float(p["wall_position"][0]),
                              "wall_stiffness": float(p["wall_stiffness"][0]),
                              "force_target": float(p["force_target"][0]),
                              "episode_duration": float(self.core.ep["episode_steps"][0] * self.core.period),
                              # the force profile (ratio, frequency Hz) the headline scores from the touch on
                              "force_profile": tuple(float(x) for x in self.core.ep["task"][0, 2:4])}  # fmt: skip
        limit = self.core.ep["joint_limit"][0]
        if has_torque_limit(limit):  # per-joint torque limits (N m); ideal actuators have none
            self._episode_info["torque_limit"] = tuple(limit.tolist())
        return self.core.observation()[0], self._info(None)

    def step(self, action):
        if self._ended is None:
            raise ResetNeeded("call reset() before step()")
        if self._ended:
            raise ResetNeeded("the episode has ended (terminated or truncated): call reset() before step()")
        a = validate_actions(action, self._action_shape, self.action_mode)
        result = self.core.step(a[None], record=self._record_substeps)
        terminated, truncated = bool(result.terminated[0]), bool(result.truncated[0])
        self._ended = terminated or truncated
        info = self._info(result)
        if self.render_mode == "human":
            self.render()
        return result.observation[0], float(result.reward[0]), terminated, truncated, info

    def _info(self, result: StepResult | None) -> dict[str, Any]:
        core = self.core
        info = _record_of(core.records[0].copy())
        e = core.ep[0]
        info["contact_time"] = float(e["contact_time"]) if e["force_phase"] else None
        info["sim_unstable"] = bool(result is not None and result.sim_unstable[0])
        info["unsafe_force"] = bool(result is not None and result.unsafe_force[0])
        info["unsafe_speed"] = bool(result is not None and result.unsafe_speed[0])
        info.update(self._episode_info)
        info["wall_normal"] = e["normal"].copy()
        if self.action_mode == "gains":
            info["gains"] = e["gains"].copy()
        info.update(zip(_REWARD_KEYS, _NO_TERMS if result is None else result.reward_terms[0].tolist()))
        if result is not None and result.substeps:
            info["substeps"] = [_record_of(rows[0]) for rows in result.substeps[: int(result.substep_count[0])]]
        return info

    # --- rendering ---------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array' or 'human' to make()")
            return None
        return self._render_frames(self._ended is not None, (0,))[0]

    def close(self):
        self._close_renderer()


ContactForceEnv.__doc__ = ContactForceEnv.__doc__.replace(
    "ACTION_TABLE", indent(mappings_table(), "    ").lstrip()
).replace("ARGUMENT_TABLE", indent(arguments_table(), "    ").lstrip())
ContactForceEnv.__init__.__signature__ = arguments.signature(
    inspect.Parameter("render_mode", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None)
)


_REWARD_KEYS = tuple(f"reward_{k}" for k in REWARD_TERMS)
_NO_TERMS = (0.0,) * len(REWARD_TERMS)


def _record_of(row: np.ndarray) -> dict[str, Any]:
    """The per-control-step record of one env's fresh copy of its flat record row (``rcforce_gym.kernel_records.RECORD_COLUMNS``):
    plain Python values, and arrays that are views of that copy (nobody else holds it)."""
    return {
        "time": float(row[0]),
        "force": row[1:3],
        "force_true": row[3:5],
        "force_desired": row[5:7],
        "position": row[7:9],
        "position_desired": row[9:11],
        "torque": row[11:13],
        "contact": bool(row[13]),
        "clipped": bool(row[14]),
        "joint_velocity": row[15:17],
    }
