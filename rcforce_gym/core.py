"""The one simulation core of ContactForce-v0: N environments stepped together on arrays.

A value flows one way (docs/design.md §5): action → action map → force law → servo → MuJoCo →
sensor → observation, reward.  Every stage is a small module of pure array functions
(:mod:`.actions`, :mod:`.control`, :mod:`.physics`, :mod:`.sensor`, :mod:`.tasks`, :mod:`.reward`);
this module holds the per-env state and runs them in order.  The single env
(:class:`rcforce_gym.env.ContactForceEnv`) is this core with N = 1; the vector env and the SB3
adapter are views of it with any N: no step logic is written twice.

Per-env randomness: env i draws from its own ``numpy.random.Generator``, seeded at reset exactly as
Gymnasium seeds a single env, so env i of a batch reset with seed s replays the single env reset
with seed s + i, bit for bit.  Sensor noise is drawn from that generator in blocks of
``NOISE_BLOCK`` control steps per env, so a Python loop over envs runs once per block.

The per-env arithmetic runs in compiled kernels (:mod:`.kernels`): the controller (force law,
servo, torque limit) before MuJoCo's step and the observer (sensor, contact, references,
observation, reward, episode end) after it, on structured arrays with one record per env: ``now``
(what the last control step measured and computed), ``ep`` (the episode's derived parameters and
progress) and a per-step scratch record.  The observation's layout is :mod:`.observation`'s.
Everything handed out (observations, records) is a copy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from . import actions, control, sensor
from ._jit import bind
from .actuator import ACTUATORS
from .arm_model import GRAVITY, LinkInertia, arm_dynamics, lumped_links
from .config import EnvConfig
from .control import margin_table
from .episode import (
    EPISODE_PARAMETERS,
    PAIRED_PARAMETERS,
)
from .kernel_records import EPISODE_DTYPE, NOW_DTYPE, RECORD_COLUMNS, RECORD_WIDTH, STEP_DTYPE, dispatch
from .kernels import begin, controller, end, observer
from .kinematics import inverse_kinematics
from .observation import HISTORY_ENTRIES, drive_columns, observation_names
from .physics import WALL_PIVOT_HEIGHT, ArmWallPhysics
from .reset_options import EPISODE_KEYS, EpisodePlan, env_plans, episode_plan, episode_values, refuse_unknown
from .tasks import START_POSITION, TASKS, reference_target, wall_axes

#: Control steps of sensor noise drawn at once per env.
NOISE_BLOCK = 256
#: parameters whose None ("off") is kept as inf in the arrays
_OFF_IS_INF = ("force_filter_hz", "torque_limit")
_PAPER_GAINS = (control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI)


def split_records(rows: np.ndarray) -> dict[str, np.ndarray]:
    """Flat record rows (..., RECORD_WIDTH) as the record's fresh arrays: time (...), the 2-vectors (..., 2),
    contact and clipped bool (...)."""
    out = {}
    for key, cols in RECORD_COLUMNS.items():
        if key in ("contact", "clipped"):
            out[key] = rows[..., cols.start] > 0.5
        elif key == "time":
            out[key] = rows[..., 0].copy()
        else:
            out[key] = rows[..., cols].copy()
    return out


def _real_torques(torques, n: int) -> np.ndarray:
    """``torques`` as a float64 (n, 2) array of finite joint torques (N m), or ValueError saying what was given."""
    try:  # numpy would take a complex array with a warning (dropping its imaginary part), and no ragged nesting
        kind = np.asarray(torques).dtype.kind
    except ValueError:
        kind = "O"
    if kind not in "biuf":
        raise ValueError(f"torques must be real numbers (N m), a finite ({n}, 2) array; got {torques!r}")
    torques = np.asarray(torques, dtype=np.float64)
    if torques.shape != (n, 2) or not np.isfinite(torques).all():
        raise ValueError(f"torques must be real numbers (N m), a finite ({n}, 2) array; got shape {torques.shape}")
    return torques


@dataclass
class StepResult:
    """What :meth:`ContactForceCore.step` returns for the N envs: arrays of its own (views of the step's
    fresh per-env record, never reused by a later step).

    Attributes:
        observation: (N, n_obs) float32, fresh.
        reward: (N,) float64: the mean over the step's control steps of the per-control-step
            reward, plus the termination penalty on a terminating step.
        terminated, truncated, sim_unstable, unsafe_force, unsafe_speed: (N,) bool (``unsafe_speed``: a joint
            ran past the rated actuator's speed).
        reward_terms: (N, 4): force, position, torque, termination (they sum to ``reward``).
        substeps: a copy of the flat ``records`` after every control step executed, when recording
            was asked for (``ContactForceCore.record_of`` turns one into a record).
        substep_count: (N,) control steps each env executed in this step.
    """

    observation: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    sim_unstable: np.ndarray
    unsafe_force: np.ndarray
    unsafe_speed: np.ndarray
    reward_terms: np.ndarray
    substeps: list[np.ndarray] | None
    substep_count: np.ndarray


class ContactForceCore:
    """N environments of ContactForce-v0 on one batched simulation.

    Args:
        config: the validated arguments (:func:`rcforce_gym.config.make_config`).
        num_envs: N.
        nthread: threads of MuJoCo's batch executor; None = 1 for N = 1, else every core.
    """

    def __init__(
        self,
        config: EnvConfig,
        num_envs: int = 1,
        nthread: int | None = None,
        env_options: list[dict[str, Any]] | None = None,
    ):
        self.config = c = config
        self.num_envs = n = int(num_envs)
        self.env_options, self._env_plans = env_plans(c, env_options, self.num_envs)
        self.physics = ArmWallPhysics(n, c.physics_timestep, c.integrator, nthread)
        self.period = c.control_period
        #: the rated actuator (rcforce_gym.actuator.ACTUATORS), or None: ideal
        self.rating = ACTUATORS[c.actuator] if c.actuator is not None else None
        #: the arm the servo knows (the MJCF's links and the configured tool), as the kernels take it
        self.nominal_arm = lumped_links(1.0, c.tool_mass)
        self._arm = np.array([*self.nominal_arm, GRAVITY])
        self.torque_max = c.torque_action_max
        #: N m of a torque action of 1: the correction's scale on the servo, or the raw range
        self.torque_action_scale = self.torque_max if c.torque_base == "none" else c.torque_scale
        self.dispatch = dispatch(c)
        self._weights = c.reward_weights.as_array()
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.params: dict[str, np.ndarray] = {}  # the episode's physical parameters, (N,) or (N, 2)
        for key in EPISODE_KEYS:
            value = c.fixed[key]
            if key in PAIRED_PARAMETERS:
                self.params[key] = np.tile(np.asarray(value, dtype=float), (n, 1))
            elif key == "sensor_delay":
                self.params[key] = np.full(n, int(value), dtype=np.int64)
            elif key == "task":
                self.params[key] = np.full(n, value, dtype=object)
            elif key in _OFF_IS_INF:
                self.params[key] = np.full(n, np.inf if value is None else float(value))
            else:
                self.params[key] = np.full(n, float(value))
        self.start = np.tile(np.asarray(START_POSITION, dtype=float), (n, 1))
        self.sensor = sensor.SensorState.empty(n, EPISODE_PARAMETERS["sensor_delay"].high, NOISE_BLOCK)
        self.needs_reset = np.ones(n, dtype=bool)
        self.now = np.zeros(n, dtype=NOW_DTYPE)
        #: (N, RECORD_WIDTH) the latest control step's record of each env, flat (RECORD_COLUMNS)
        self.records = np.zeros((n, RECORD_WIDTH))
        self.ep = np.zeros(n, dtype=EPISODE_DTYPE)
        self.ep["gains"] = _PAPER_GAINS
        self.ep["end_after_touch"] = c.end_after_contact_steps
        self.ep["identify"] = c.observe_drive
        #: (N, k, 6) each env's last k control steps' sensed force and tip state, newest first (HISTORY_ENTRIES)
        self.history = np.zeros((n, c.observe_history, len(HISTORY_ENTRIES)))
        self._refresh_derived(np.arange(n))
        self._bind_kernel_arguments()

    def _bind_kernel_arguments(self) -> None:
        """The kernels' other arguments: live MuJoCo arrays, the sensor state and constants."""
        c, p, g, s = self.config, self.physics, self.config.position_gains, self.sensor
        self._control_args = (p.sparse_mass, p.mass_index, p.bias, *p.link_lengths, g.ka, g.kv, g.kp, self._arm,
                              self.period)  # fmt: skip
        self._observe_args = (
            p.sensordata,
            p.sensor_addresses,
            s.noise_block,
            s.noise_pos,
            s.filtered,
            s.delay_line,
            s.head,
        )
        self._observe_constants = (self.period, c.force_limit, self._weights, c.decide_at_contact, c.tare_force,
                                   self.history, self.rating is not None, p.sparse_mass, p.mass_index, p.bias,
                                   *p.link_lengths, GRAVITY)  # fmt: skip
        # the kernels' entry points for these arguments' types (no per-call type dispatch)
        n, example = self.num_envs, np.zeros(self.num_envs, dtype=STEP_DTYPE)
        self._all = np.ones(n, dtype=bool)
        self._begin = bind(begin, example, self._all, self.needs_reset, np.zeros((n, c.n_actions)), self.dispatch,
                           self.ep, c.residual_scale, self.torque_action_scale, g.ka, g.kv, g.kp)  # fmt: skip
        self._controller = bind(controller, self.dispatch, c.residual_scale, c.residual_contact_scale, self.now,
                                self.ep, example, *self._control_args)  # fmt: skip
        self._observer = bind(observer, False, self.now, self.records, self.ep, example, self._all,
                              *self._observe_args, *self._observe_constants)  # fmt: skip
        #: reward_mode "headline": the force term sums the frame skip's control steps (divided by the frame skip)
        self._force_steps = c.frame_skip if c.reward_weights.headline else 0
        self._end = bind(end, example, c.reward_weights.termination, self.needs_reset, self._force_steps)

    #: attributes rebuilt after unpickling: the batch's live arrays and compiled entry points
    _UNPICKLED = ("_control_args", "_observe_args", "_observe_constants", "_all", "_begin", "_controller", "_observer",
                  "_end")  # fmt: skip

    def __getstate__(self):
        state = self.__dict__.copy()
        for key in self._UNPICKLED:
            del state[key]  # the physics rebuilds its live arrays when unpickled; the kernels are bound again
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._bind_kernel_arguments()

    # --- views by name ----------------------------------------------------------------------------
    @property
    def normal(self) -> np.ndarray:
        """Each env's wall normal (N, 2)."""
        return self.ep["normal"]

    @property
    def tangent(self) -> np.ndarray:
        """Each env's wall tangent (N, 2)."""
        return self.ep["tangent"]

    @property
    def force_phase(self) -> np.ndarray:
        """(N,) bool: contact has been sensed in this episode."""
        return self.ep["force_phase"]

    @property
    def contact_time(self) -> np.ndarray:
        """(N,) s: when contact was first sensed (meaningful where ``force_phase``)."""
        return self.ep["contact_time"]

    @property
    def step_count(self) -> np.ndarray:
        """(N,) control steps since each env's reset."""
        return self.ep["step_count"]

    @property
    def gains(self) -> np.ndarray:
        """(N, 3) the gains-mode law's kfp, kfv, kfi."""
        return self.ep["gains"]

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of every observation entry: ``OBSERVATION_NAMES``, then with ``observe_loop`` the loop's,
        then with ``observe_history`` the history's (:func:`history_names`)."""
        c = self.config
        return observation_names(c.observe_loop, c.observe_history, c.observe_drive, c.n_actions)

    def observation(self) -> np.ndarray:
        """(N, n_obs) float32, a fresh copy: each env's latest observation (with ``observe_loop``, the
        loop's entries appended, then with ``observe_history`` the history, newest first, then with
        ``observe_drive`` the drive's entries, :data:`rcforce_gym.observation.DRIVE_OBSERVATION_NAMES`)."""
        c = self.config
        if not (c.observe_loop or c.observe_history or c.observe_drive):
            return self.now["obs"].copy()
        parts = [self.now["obs"]]
        if c.observe_loop:  # the loop's entries, from the episode's own parameters
            parts.append(np.column_stack((np.full(len(self.ep), self.period), self.ep["delay"], self.ep["alpha"])))
        if c.observe_history:
            parts.append(self.history.reshape(self.num_envs, -1))
        if c.observe_drive:
            parts += drive_columns(self.now, self.ep, c.n_actions)
        return np.concatenate(parts, axis=1, dtype=np.float32)

    # --- per-episode parameters ------------------------------------------------------------------
    def _refresh_derived(self, ids) -> None:
        """The kernels' per-episode values of envs ``ids``, from their physical parameters."""
        p, e = self.params, self.ep
        normal, tangent = wall_axes(p["wall_normal_angle"][ids])
        e["normal"][ids], e["tangent"][ids] = normal, tangent
        e["target"][ids] = reference_target(p["wall_normal_angle"][ids])
        e["force_target"][ids] = p["force_target"][ids]
        c = self.config
        # the contact level and the tare's band: the configured noise figure (v0: the episode's own noise)
        noise_figure = p["force_noise_std"][ids] if c.force_noise_rating is None else c.force_noise_rating
        e["tare_band"][ids] = sensor.NOISE_BAND * noise_figure
        e["contact_level"][ids] = c.contact_threshold + sensor.NOISE_BAND * noise_figure
        e["drift"][ids] = p["force_drift"][ids]
        self._refresh_actuator(ids)
        e["stiffness_estimate"][ids] = p["stiffness_estimate"][ids]
        e["wall_stiffness"][ids] = p["wall_stiffness"][ids]
        e["noise_std"][ids] = p["force_noise_std"][ids]
        e["bias"][ids] = p["force_bias"][ids]
        e["alpha"][ids] = sensor.filter_coefficient(p["force_filter_hz"][ids], self.period)
        e["delay"][ids] = p["sensor_delay"][ids]
        tasks_ = [TASKS[name] for name in p["task"][ids]]
        e["task"][ids] = [t.parameters for t in tasks_]
        e["episode_steps"][ids] = [round(t.duration * self.config.control_frequency) for t in tasks_]
        e["torque_limit"][ids] = p["torque_limit"][ids]
        if self.dispatch.margin:
            c = self.config
            for i in np.atleast_1d(ids):
                e["wf_top"][i] = margin_table(
                    e["stiffness_estimate"][i],
                    c.gains_stiffness_margin,
                    self.period,
                    int(e["delay"][i]),
                    e["alpha"][i],
                    c.position_gains,
                )
        self.noisy = p["force_noise_std"] > 0
        self.any_noise = bool(self.noisy.any())

    def _refresh_actuator(self, ids) -> None:
        """The actuator's per-episode values of envs ``ids`` (ideal: no rate limit, no friction), and with a
        rated one the plant's links: the episode's masses, payload and tool (the servo keeps the nominal)."""
        p, e, a = self.params, self.ep, self.rating
        if a is None:
            e["joint_limit"][ids] = p["torque_limit"][ids][:, None]
            e["rate_step"][ids], e["rated_speed"][ids], e["torque_constant"][ids] = np.inf, np.inf, 1.0
            e["coulomb"][ids], e["coulomb_velocity"][ids], e["viscous"][ids], e["tool_mass"][ids] = 0.0, 1.0, 0.0, 0.0
            return
        e["joint_limit"][ids] = np.minimum(np.asarray(a.torque_limit), p["torque_limit"][ids][:, None])
        e["rate_step"][ids] = a.torque_rate_limit * self.period
        e["rated_speed"][ids] = a.rated_speed
        e["torque_constant"][ids] = p["torque_constant_scale"][ids]
        e["coulomb"][ids] = np.asarray(a.coulomb_friction) * p["friction_scale"][ids][:, None]
        e["coulomb_velocity"][ids] = a.coulomb_velocity
        e["viscous"][ids] = np.asarray(a.viscous_friction) + p["viscous_friction"][ids][:, None]
        e["tool_mass"][ids] = self.config.tool_mass
        ids = np.atleast_1d(ids)
        links = [lumped_links(p["link_mass_scale"][i], self.config.tool_mass + p["payload"][i]) for i in ids]
        self.physics.set_links(ids, LinkInertia(*(np.array(v) for v in zip(*links))))

    def _set_base_gains(self, ids) -> None:
        """The "poles" base (residual or torque): the law of the gains action ``poles_base_action`` on each env's
        K̂e (and, with ``gains_stiffness_margin``, its loop's pole box), fixed for the episode."""
        c, g, e = self.config, self.config.position_gains, self.ep
        for i in np.atleast_1d(ids):
            top = e["wf_top"][i] if self.dispatch.margin else None
            e["gains"][i] = actions.action_to_pole_gains(
                c.poles_base_action, e["stiffness_estimate"][i], g.ka, g.kv, g.kp, top
            )

    # --- reset ------------------------------------------------------------------------------------
    def check_reset(self, ids=None, options: dict[str, Any] | None = None) -> list[EpisodePlan]:
        """The plans of a reset of envs ``ids`` (None = all) with ``options`` (see :meth:`reset`), every check of it
        done (ValueError naming the option) and nothing changed: a face checks a reset before it seeds."""
        ids = np.arange(self.num_envs) if ids is None else np.asarray(ids, dtype=np.int64)
        if not options:
            return [self._env_plans[i] for i in ids]
        options = dict(options)
        refuse_unknown(options, "reset options")
        return [episode_plan(self.config, self.env_options[i], options, int(i), self.num_envs, "reset options")
                for i in ids]  # fmt: skip

    def reset(self, ids=None, seeds=None, options: dict[str, Any] | None = None,
              plans: list[EpisodePlan] | None = None) -> None:  # fmt: skip
        """Start new episodes in envs ``ids`` (None = all); the results are in ``now``.

        Args:
            ids: env indices.
            seeds: None (each env's generator continues; a new one from OS entropy if it has none),
                or one int or None per env of ``ids``: that env's generator restarts from it.
            options: per-episode overrides of the physical parameters (keys of
                :data:`rcforce_gym.episode.EPISODE_PARAMETERS`, plus ``start_position`` and
                ``randomize``, which replaces the configuration's randomization for those envs), a
                scalar for every env or a sequence with one value per env of the whole batch.
                Validated like the constructor's arguments, and on the worst case of what they can draw;
                nothing changes if one is invalid.
            plans: :meth:`check_reset`'s plans of these ``ids`` and ``options``, where the caller checked them.
        """
        n = self.num_envs
        ids = np.arange(n) if ids is None else np.asarray(ids, dtype=np.int64)
        if plans is None:
            plans = self.check_reset(ids, options)
        # draw on new or saved generators, so that a failure leaves every env as it was
        rngs = list(self.rngs)
        for j, i in enumerate(ids):
            seed = None if seeds is None else seeds[j]
            if seed is not None or rngs[i] is None:
                rngs[i] = seeding.np_random(seed)[0]
        states = {int(i): rngs[i].bit_generator.state for i in ids}
        try:
            values, starts = zip(*(episode_values(self.config, rngs[i], plan) for i, plan in zip(ids, plans)))
            qpos = inverse_kinematics(np.array(starts))
        except ValueError:
            for i, state in states.items():
                rngs[i].bit_generator.state = state
            raise
        self.rngs = rngs
        p = self.params
        for key in EPISODE_KEYS:
            p[key][ids] = [np.inf if (key in _OFF_IS_INF and v[key] is None) else v[key] for v in values]
        self.start[ids] = starts
        self._refresh_derived(ids)
        point = np.stack([p["wall_position"][ids], np.full(len(ids), WALL_PIVOT_HEIGHT)], axis=-1)
        self.physics.set_walls(ids, point, p["wall_normal_angle"][ids], p["wall_stiffness"][ids])
        self.physics.set_state(ids, qpos, np.zeros((len(ids), 2)))
        e = self.ep
        step = np.zeros(n, dtype=STEP_DTYPE)
        if self.rating is not None:
            # the drives held the arm at rest: the nominal gravity torques, as far as their limits reach
            held = arm_dynamics(qpos, np.zeros_like(qpos), self.nominal_arm)[1]
            limit = e["joint_limit"][ids]
            e["motor"][ids] = np.minimum(np.maximum(held, -limit), limit)
            step["torque"][ids] = e["motor"][ids]  # the reset's record: the torque applied at rest
        e["step_count"][ids] = 0
        e["tare"][ids] = 0.0
        e["tare_count"][ids] = 0
        e["contact_time"][ids] = 0.0
        e["force_phase"][ids] = False
        e["gains"][ids] = _PAPER_GAINS
        if self.dispatch.episode_base_law:
            self._set_base_gains(ids)
        if self.config.law_base_gains is not None:  # a hybrid or impedance base: its gains, fixed
            e["gains"][ids] = self.config.law_base_gains
        self.sensor.noise_pos[ids] = NOISE_BLOCK  # a fresh block at the first noisy reading
        self.needs_reset[ids] = False
        # the first reading: the sensor settles on it
        step["active"][ids] = True
        step["ok"][ids] = True
        self._refill_noise(step["active"])
        self._observe(True, step, step["ok"].copy())  # a contiguous copy: the kernel's argument types

    # --- one control step -------------------------------------------------------------------------
    def _refill_noise(self, active: np.ndarray) -> None:
        """A new block of standard normals for every active noisy env that has used up its block."""
        if not self.any_noise:
            return
        s = self.sensor
        for i in np.flatnonzero(active & self.noisy & (s.noise_pos >= NOISE_BLOCK)):
            s.noise_block[i] = self.rngs[i].standard_normal((NOISE_BLOCK, 2))
            s.noise_pos[i] = 0

    def _control(self, step: np.ndarray) -> int:
        """The force laws and servos of the active envs; returns how many are active."""
        c = self.config
        return self._controller(self.dispatch, c.residual_scale, c.residual_contact_scale, self.now, self.ep, step,
                         *self._control_args)  # fmt: skip

    def _observe(self, resetting: bool, step: np.ndarray, physics_ok: np.ndarray) -> bool:
        return self._observer(resetting, self.now, self.records, self.ep, step, physics_ok, *self._observe_args,
                              *self._observe_constants)  # fmt: skip

    def record_of(self, records: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The per-control-step record (``RECORD_KEYS``) of flat ``records`` (default: the latest), fresh arrays."""
        return split_records(self.records if records is None else records)

    def step(self, action: np.ndarray, record: bool = False, skip: np.ndarray | None = None,
             on_control_step: Callable[[np.ndarray], None] | None = None,
             torques: np.ndarray | None = None) -> StepResult:  # fmt: skip
        """Advance every env by ``frame_skip`` control steps under ``action`` (N, n_act).

        ``action`` must be finite (the faces validate it); values outside [−1, 1] are clipped and
        flagged.  An env that ends within the frame skip stops there.  Envs whose episode has
        ended must be reset before they step again.  Envs in the mask ``skip`` (N,) do not move:
        their observation stays and their reward is 0 (a vector env's autoreset step).
        With ``record`` the result holds a copy of the flat ``records`` after every control step; a
        recorder that reads them in place passes ``on_control_step``, called with them after each.
        ``torques`` (N, 2) N m, float64, raw torque mode only (``action_mode="torque"``, ``torque_base="none"``):
        the joint torque commands themselves, in place of the action's (a replay drives them exactly, not
        rounded through the action's scale); the actuator stage still limits them.
        """
        c, n = self.config, self.num_envs
        if torques is not None:  # checked before anything moves
            torques = _real_torques(torques, n)
            if not (self.dispatch.action_sets_torque and not self.dispatch.servo_runs):
                raise ValueError("torques needs action_mode='torque' with torque_base='none' (raw joint torques)")
        stepping = self._all if skip is None else ~np.asarray(skip, dtype=bool)
        step = np.zeros(n, dtype=STEP_DTYPE)
        g = c.position_gains
        action = np.ascontiguousarray(action, dtype=np.float64)
        if self._begin(step, stepping, self.needs_reset, action, self.dispatch, self.ep, c.residual_scale,
                       self.torque_action_scale, g.ka, g.kv, g.kp):  # fmt: skip
            raise RuntimeError(
                f"envs {np.flatnonzero(self.needs_reset & stepping).tolist()} must be reset before they step"
            )
        if torques is not None:
            step["torque_command"] = torques
        substeps = [] if record else None
        for _ in range(c.frame_skip):
            active_count = self._control(step)
            active = step["active"]
            ok = self.physics.step(step["applied"], c.substeps, None if active_count == n else np.flatnonzero(active))
            self._refill_noise(active)
            running = self._observe(False, step, ok)
            if substeps is not None:
                substeps.append(self.records.copy())
            if on_control_step is not None:  # a recorder reads the record rows in place
                on_control_step(self.records)
            if not running:
                break
        self._end(step, c.reward_weights.termination, self.needs_reset, self._force_steps)
        return StepResult(self.observation(), step["reward"], step["terminated"], step["truncated"], step["unstable"],
                          step["unsafe"], step["overspeed"], step["reward_terms"], substeps, step["count"])  # fmt: skip
