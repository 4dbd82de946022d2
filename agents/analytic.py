"""The paper's analytic force laws as policies (docs/design.md §2).

They read only the observation, by the environment's ``observation_names``, and act through the
environment's public action mapping (``v_to_action``, ``gains_to_action``).  All act in
``residual`` mode with the paper's full-range input (``residual_base="none"``: v of eq. 7 up to
3e4 N; :data:`ENV_KWARGS`); ``ReactionCompensation`` with constant gains can also act in
``gains`` mode (either parametrization), where the environment applies the same law.
:class:`StablePoles` acts in ``gains`` mode only: RC's law with poles placed on the loop it runs.
:class:`BoundedReactionCompensation` and :class:`BoundedTorqueReactionCompensation` are measuring
instruments, not baselines: RC's law clipped to the from-scratch agents' bounded actions.
"""

from __future__ import annotations

import warnings

import mujoco
import numpy as np

from rcforce_gym import control, kinematics, sensor
from rcforce_gym.actions import GAIN_RANGES
from rcforce_gym.presets import DEFAULT_ID, PAPER_ID, PRESETS, STABLE_GAINS_ID

from .base import Policy

#: Parallel gains (CF m/N, CI m/(N s)): the best of ``python -m rcforce_gym.tuning`` on the regulation
#: scenario (17 x 17 log grid, CF 1e-5..0.1, CI 1e-4..1; objective overshoot/100 + |ef(tc+1 s)|/fd
#: = 0.617: overshoot 58.7 %, |ef| 0.59 N one second after contact).  Grid: agents/tuning_grids/parallel.csv.
PARALLEL_CF, PARALLEL_CI = 10**-1.25, 10**-1.0
#: The nominal wall stiffness (N/m) every analytic policy assumes unless told otherwise.
NOMINAL_STIFFNESS = 150.0
#: The env arguments the analytic policies act through (residual mode, the paper's full-range v):
#: the registered ``ContactForcePaper-v0``.
ENV_KWARGS = PRESETS[PAPER_ID].interface()


class StabilityWarning(UserWarning):
    """Gains outside the stability bound of docs/design.md §2."""


class AnalyticPolicy(Policy):
    """The base of the analytic laws: they act through the paper's interface (:data:`ENV_KWARGS`) and
    refuse an env of another action mode or residual base."""

    env_id = PAPER_ID
    #: the residual bases a policy of this class may act through (the paper's full-range v only)
    residual_bases = ("none",)
    residual_interface = "the paper's full-range v (up to 3e4 N)"

    def __init__(self, env):
        base = getattr(env, "unwrapped", env)
        self._env = base
        if base.action_mode != self.action_mode:
            raise ValueError(
                f"{type(self).__name__} acts in {self.action_mode!r} mode but the environment's action_mode is "
                f"{base.action_mode!r}; make the env with gymnasium.make({self.env_id!r})"
            )
        if self.action_mode == "residual" and base.config.residual_base not in self.residual_bases:
            raise ValueError(
                f"{type(self).__name__} commands {self.residual_interface}, but the env's residual_base is "
                f"{base.config.residual_base!r}; make the env with gymnasium.make({self.env_id!r}) "
                f"(residual_base={self.residual_bases[0]!r})"
            )
        self._idx = {n: i for i, n in enumerate(base.observation_names)}
        self._columns: dict[tuple[str, ...], np.ndarray] = {}  # names -> indices, built once per tuple

    def _obs(self, observation, *names):
        """Columns of ``observation`` (..., n_obs) by name, as float64 arrays (..., len(names))."""
        cols = self._columns.get(names)
        if cols is None:
            cols = self._columns[names] = np.array([self._idx[n] for n in names], dtype=np.intp)
        return np.asarray(observation, dtype=np.float64)[..., cols]

    def _position_errors(self, o) -> tuple[np.ndarray, np.ndarray]:
        """The tip's position error xd − x (m) and velocity error ẋd − ẋ (m/s), each (N, 2)."""
        return (
            self._obs(o, "x_des", "y_des") - self._obs(o, "x", "y"),
            self._obs(o, "x_dot_des", "y_dot_des") - self._obs(o, "x_dot", "y_dot"),
        )

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        # a law that diverges (an admittance out of its range) overflows: the env ends that episode
        # (the action saturates below and the force or the joint rates go out of bounds), quietly
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            action = self.v_to_action(self.v(np.asarray(observation, dtype=np.float64)))
        if not np.isfinite(action).all():
            # a diverged law (v infinite or NaN) saturates instead of handing the env a non-finite
            # action: the env clips and flags it, and the episode ends as the law makes it end
            action = np.nan_to_num(action, nan=0.0, posinf=2.0, neginf=-2.0)
        return action, state

    @staticmethod
    def _batch(observation) -> tuple[np.ndarray, tuple[int, ...]]:
        """``observation`` as a (N, n_obs) batch, and the leading shape to give the result back."""
        o = np.asarray(observation, dtype=np.float64)
        return o.reshape(-1, o.shape[-1]), o.shape[:-1]

    def v_to_action(self, v):
        return self._env.v_to_action(v)

    def v(self, observation) -> np.ndarray:
        """The force law's v (N), shape (..., 2)."""
        raise NotImplementedError


class PositionOnly(AnalyticPolicy):
    """Plain inverse-dynamics position control with full compensation: v = 0."""

    name = "position_only"

    def v(self, observation):
        return np.zeros(np.shape(observation)[:-1] + (2,))


class Parallel(AnalyticPolicy):
    """Chiaverini–Sciavicco parallel force/position control in the paper's loop.

    v = Kp (CF ef + CI ∫ef): the PI force action shifts the position reference by
    CF ef + CI ∫ef (m).  The parallel scheme uses no stiffness estimate.

    Args:
        env: the environment (residual mode).
        cf: proportional force gain CF, m/N.
        ci: integral force gain CI, m/(N s).
    """

    name = "parallel"

    def __init__(self, env, cf: float = PARALLEL_CF, ci: float = PARALLEL_CI):
        super().__init__(env)
        if not (np.isfinite(cf) and cf >= 0 and np.isfinite(ci) and ci > 0):
            raise ValueError(f"Parallel needs cf >= 0 (m/N) and ci > 0 (m/(N s)), got cf={cf!r}, ci={ci!r}")
        self.cf, self.ci = float(cf), float(ci)

    def v(self, observation):
        ef = self._obs(observation, "ef_x", "ef_y")
        int_ef = self._obs(observation, "int_ef_x", "int_ef_y")
        return control.parallel_v(ef, int_ef, self.cf, self.ci, self._env.position_gains)


class ReactionCompensation(AnalyticPolicy):
    """The paper's reaction-compensation force law (eq. 8 with the switch σ).

    v = kfp ef + kfv σ (ḟd − K̂e ẋ) + kfi ∫ef, σ = 1 − exp(−(f/0.5 N)²) per direction.

    Args:
        env: the environment, in ``residual`` mode (the policy computes v) or ``gains`` mode
            (the policy sends its constant gains; the environment applies the law with its own
            ``stiffness_estimate``, which must then equal this policy's).
        kfp: force proportional gain (1).  Paper: 1000.
        kfv: force damping gain (s).  Paper: 5.
        kfi: force integral gain (1/s).  Paper: 6000.
        stiffness_estimate: K̂e (N/m), the law's estimate of the wall stiffness; default 150.

    Warns:
        StabilityWarning: if kfi exceeds the stability bound of docs/design.md §2 for K̂e, or if the
            loop sampled at the environment's control rate (with its sensor delay and filter) is
            unstable (:func:`rcforce_gym.control.sampled_force_loop_poles`).
    """

    name = "reaction_compensation"
    stiffness_estimate_in = "policy"
    #: the modes it acts in: the env's if it is one of them, else the first (and the env is refused)
    action_modes = ("residual", "gains")

    def __init__(
        self,
        env,
        kfp: float = control.PAPER_KFP,
        kfv: float = control.PAPER_KFV,
        kfi: float = control.PAPER_KFI,
        stiffness_estimate: float = NOMINAL_STIFFNESS,
    ):
        base = getattr(env, "unwrapped", env)
        self.action_mode = base.action_mode if base.action_mode in self.action_modes else self.action_modes[0]
        super().__init__(env)
        for name, g in (("kfp", kfp), ("kfv", kfv), ("kfi", kfi), ("stiffness_estimate", stiffness_estimate)):
            if not (np.isfinite(g) and g > 0):
                raise ValueError(f"ReactionCompensation: {name} must be finite and > 0, got {g!r}")
        self.kfp, self.kfv, self.kfi = float(kfp), float(kfv), float(kfi)
        self.stiffness_estimate = float(stiffness_estimate)
        self._gains_of = None  # the gains as (N,) arrays for the batch size last seen
        self._warn_if_unstable(base)
        if self.action_mode == "gains":
            if not np.isclose(base.stiffness_estimate, self.stiffness_estimate, rtol=1e-12):
                raise ValueError(
                    f"in gains mode the environment applies the law with its own stiffness_estimate "
                    f"({base.stiffness_estimate:g} N/m), not this policy's ({self.stiffness_estimate:g} N/m); make the "
                    "env with stiffness_estimate equal to the policy's"
                )
            if base.config.gains_parametrization == "paper":
                for name, g, (lo, hi) in zip(("kfp", "kfv", "kfi"), (kfp, kfv, kfi), GAIN_RANGES):
                    if not lo <= g <= hi:
                        raise ValueError(f"gains mode: {name} must be in [{lo:g}, {hi:g}], got {g:g}")
            self._gains_action = base.gains_to_action([self.kfp, self.kfv, self.kfi])
            if np.any(np.abs(self._gains_action) > 1.0 + 1e-9):
                raise ValueError(
                    f"gains ({self.kfp:g}, {self.kfv:g}, {self.kfi:g}) place poles outside the poles parametrization's "
                    f"ranges (action {np.round(self._gains_action, 3).tolist()}); make the env with "
                    "gains_parametrization='paper'"
                )

    def _warn_if_unstable(self, env) -> None:
        """StabilityWarning if the gains fail the continuous bound, or the loop as sampled at the env's rate."""
        g = env.position_gains
        bound = control.max_stable_kfi(self.kfp, self.kfv, self.stiffness_estimate, g)
        if self.kfi >= bound:
            warnings.warn(
                f"kfi = {self.kfi:g} 1/s is outside the stability bound kfi < (kv + ke kfv)(kp + ke kfp)/(ka ke) "
                f"= {bound:g} 1/s (docs/design.md §2, ke = K̂e = {self.stiffness_estimate:g} N/m): the force will diverge",
                StabilityWarning,
                stacklevel=3,
            )
            return
        fixed = env.config.fixed
        period = env.control_period
        delay, cutoff = fixed["sensor_delay"], fixed["force_filter_hz"]
        alpha = 1.0 if cutoff is None else float(sensor.filter_coefficient(cutoff, period))
        poles = control.sampled_force_loop_poles(
            self.kfp,
            self.kfv,
            self.kfi,
            self.stiffness_estimate,
            period,
            gains=g,
            sensor_delay=delay,
            filter_alpha=alpha,
        )
        radius = float(np.max(np.abs(poles)))
        if radius >= 1.0:
            longest = control.max_stable_period(
                self.kfp, self.kfv, self.kfi, self.stiffness_estimate, gains=g, sensor_delay=delay, filter_hz=cutoff
            )
            need = f"a control rate above {1.0 / longest:.0f} Hz" if longest > 0 else "a faster sensor"
            continuous = control.force_dynamics_poles(self.kfp, self.kfv, self.kfi, self.stiffness_estimate, g)
            sensing = f", a sensor delay of {delay} steps" if delay else ""
            sensing += f", a {cutoff:g} Hz sensor low-pass" if cutoff is not None else ""
            warnings.warn(
                f"at {1.0 / period:g} Hz (control period {1000 * period:g} ms{sensing}) these gains' force loop, sampled "
                f"once per period with the torque held, is unstable: a pole at |z| = {radius:.3f} > 1 "
                f"(rcforce_gym.control.sampled_force_loop_poles, K̂e = {self.stiffness_estimate:g} N/m; their "
                f"continuous poles, of magnitude {np.round(np.sort(np.abs(continuous)), 1).tolist()} 1/s, are too fast "
                f"for the sampling). They need {need}.",
                StabilityWarning,
                stacklevel=3,
            )

    def env_kwargs(self):
        kw = dict(ENV_KWARGS) if self.action_mode == "residual" else {"action_mode": "gains"}
        if self.action_mode == "gains":
            kw["stiffness_estimate"] = self.stiffness_estimate
        return kw

    #: the observation columns the law reads, gathered in one indexing per call
    LAW_INPUTS = ("ef_x", "ef_y", "int_ef_x", "int_ef_y", "f_dot_des_x", "f_dot_des_y", "x_dot", "y_dot", "f_x", "f_y")

    def v(self, observation):
        o, lead = self._batch(observation)
        x = self._obs(o, *self.LAW_INPUTS)
        n = o.shape[0]
        if self._gains_of is None or self._gains_of[0].shape[0] != n:
            self._gains_of = [np.full(n, g) for g in (self.kfp, self.kfv, self.kfi, self.stiffness_estimate)]
        v = control.reaction_compensation_v(x[:, 0:2], x[:, 2:4], x[:, 4:6], x[:, 6:8], x[:, 8:10], *self._gains_of)
        return v.reshape(lead + (2,))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self.action_mode == "gains":
            shape = np.shape(observation)[:-1] + (3,)
            return np.broadcast_to(self._gains_action, shape).copy(), state
        return super().predict(observation, state, episode_start, deterministic)


#: The env arguments :class:`BoundedReactionCompensation` acts through: the from-scratch residual's
#: own action (v = s a, s = ``residual_scale``; ``ppo_residual`` trains at 100 N and frame_skip 5)
BOUNDED_ENV_KWARGS = {"action_mode": "residual", "residual_base": "position"}


class BoundedReactionCompensation(ReactionCompensation):
    """RC's law sent through the from-scratch residual's bounded action: a measuring instrument.

    The env is made with :data:`BOUNDED_ENV_KWARGS`: v = s a, a in [−1, 1], s = ``residual_scale``
    (N), held for the env's ``frame_skip``, the action space the from-scratch residual agent
    (``ppo_residual``) learns in.  The policy computes the law exactly as
    :class:`ReactionCompensation` does and sends clip(v / s, −1, 1), so its error is what a law of
    RC's family with these gains can reach in that space (``benchmarks/replacement_ceiling.py``
    sweeps the gains, s and frame_skip).  With s = 3e4 N and frame_skip 1 it is RC itself (RC's
    full-range input also saturates at 3e4 N).  Same arguments as :class:`ReactionCompensation`;
    residual mode only.
    """

    name = "bounded_reaction_compensation"
    env_id = DEFAULT_ID
    action_modes = ("residual",)
    residual_bases = ("position",)
    residual_interface = "the from-scratch residual's bounded v = s a"

    def v_to_action(self, v):
        # the space's bound is the point: saturate here, so the env never flags a clipped action
        return np.clip(self._env.v_to_action(v), -1.0, 1.0)

    def env_kwargs(self):
        return dict(BOUNDED_ENV_KWARGS)


#: The env arguments :class:`BoundedTorqueReactionCompensation` acts through: the from-scratch torque
#: agent's own action (τ = τ_servo(v = 0) + s_τ a, s_τ = ``torque_scale``; ``ppo_torque``: 50 N m,
#: frame_skip 10)
BOUNDED_TORQUE_ENV_KWARGS = {"action_mode": "torque", "torque_base": "servo"}


class BoundedTorqueReactionCompensation(ReactionCompensation):
    """RC's law sent through the from-scratch torque agent's action: a measuring instrument.

    The env is made with :data:`BOUNDED_TORQUE_ENV_KWARGS`: τ = τ_servo(v = 0) + s_τ a, a in
    [−1, 1], s_τ = ``torque_scale`` (N m), held for ``frame_skip`` control steps.  The servo maps v
    to joint torques linearly, τ_servo(v) − τ_servo(0) = M(q) J(q)⁻¹ v / ka (servo_at, away from
    the singularity), so the policy computes RC's v, turns it into that torque difference with the
    arm's model at the observed q (M from its MuJoCo model, J from its link lengths) and sends
    clip(Δτ / s_τ, −1, 1): RC's law clipped to the torque space, per joint.  With s_τ large and
    frame_skip 1 it is RC.  Same arguments as :class:`ReactionCompensation`; torque mode only.
    """

    name = "bounded_torque_reaction_compensation"
    env_id = DEFAULT_ID
    action_modes = ("torque",)

    def __init__(self, env, *args, **kwargs):
        super().__init__(env, *args, **kwargs)
        if self._env.config.torque_base != "servo":
            raise ValueError(
                f"BoundedTorqueReactionCompensation adds its torque to the servo's at v = 0, but the env's torque_base "
                f"is {self._env.config.torque_base!r}; make the env with {BOUNDED_TORQUE_ENV_KWARGS}"
            )
        arm = self._env.core.physics
        self._links = arm.link_lengths
        # a planar two-link arm's inertia: m00 = i0 + 2 i1 cos q2, m01 = i2 + i1 cos q2, m11 = i2
        model = arm.mj_model()
        data = mujoco.MjData(model)
        dense = np.zeros((2, model.nv, model.nv))
        for k, q2 in enumerate((0.0, 0.5 * np.pi)):
            data.qpos[:] = 0.0
            data.qpos[1] = q2
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, dense[k])
        self._inertia = (dense[1][0, 0], 0.5 * (dense[0][0, 0] - dense[1][0, 0]), dense[1][1, 1])

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) (N, 2, 2), kg m², of the arm at joint angles q (N, 2), rad."""
        i0, i1, i2 = self._inertia
        c = np.cos(q[:, 1])
        m = np.empty((q.shape[0], 2, 2))
        m[:, 0, 0], m[:, 0, 1], m[:, 1, 1] = i0 + 2.0 * i1 * c, i2 + i1 * c, i2
        m[:, 1, 0] = m[:, 0, 1]
        return m

    def torque_of(self, observation) -> np.ndarray:
        """Δτ = M J⁻¹ v / ka (N, 2), N m: the joint torques by which RC's v moves the servo's."""
        o, lead = self._batch(observation)
        q = self._obs(o, "q1", "q2")
        accel = self.v(o) / self._env.position_gains.ka  # the commanded tip acceleration v adds, m/s²
        qddot = np.linalg.solve(kinematics.jacobian(q, self._links), accel[..., None])[..., 0]
        return np.einsum("nij,nj->ni", self.mass_matrix(q), qddot).reshape(lead + (2,))

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        action = np.clip(self._env.torque_to_action(self.torque_of(observation)), -1.0, 1.0)
        return np.nan_to_num(action, nan=0.0), state

    def env_kwargs(self):
        return dict(BOUNDED_TORQUE_ENV_KWARGS)


#: The gains action of :class:`StablePoles`: ζ 1.2, p 1.5 1/s, ωf at the top of the margin box
FASTEST_STABLE_POLES = (1.0, 1.0, -0.3)
#: The env arguments :class:`StablePoles` acts through: the gains mode's pole box, with ωf's top
#: the fastest law stable on the episode's own sampled loop for walls from K̂e to 8 K̂e
STABLE_POLES_ENV_KWARGS = PRESETS[STABLE_GAINS_ID].interface()


class StablePoles(Policy):
    """RC's law (eq. 7) by pole placement: one constant gains action in the stability-aware box.

    The gains follow from poles on the estimated wall K̂e (:mod:`rcforce_gym.actions`): ζ and p
    fixed, ωf at the top of what the episode's own loop (control period, sensor delay, filter,
    which any implementation knows) keeps stable on walls up to 8 K̂e (``gains_stiffness_margin``).
    The default action (1, 1, −0.3) is the box's fastest corner at ζ 1.2, p 1.5 1/s: on the clean
    1 kHz loop ωf = 475 rad/s, under the evaluation's realistic sensor 50 rad/s.  It is also the base law of
    the shipped residual and torque corrections (``poles_base_action``), so it is what their
    learning is measured against.  No learning and no state: the environment applies the law.

    Args:
        env: the environment, made with :data:`STABLE_POLES_ENV_KWARGS` (gains mode, poles, margin).
        action: the gains action (a0 → ωf, a1 → ζ, a2 → p), each in [−1, 1].
    """

    name = "stable_poles"
    action_mode = "gains"
    env_id = STABLE_GAINS_ID
    sends_one_action = True  # its constant poles action: the env applies the law
    stiffness_estimate_in = "env"

    def __init__(self, env, action=FASTEST_STABLE_POLES):
        base = getattr(env, "unwrapped", env)
        c = base.config
        if base.action_mode != "gains" or c.gains_parametrization != "poles" or c.gains_stiffness_margin is None:
            raise ValueError(
                f"StablePoles sends a poles action in the stability-aware box: make the env with gymnasium.make("
                f"{STABLE_GAINS_ID!r}) (got action_mode={base.action_mode!r}, gains_parametrization="
                f"{c.gains_parametrization!r}, gains_stiffness_margin={c.gains_stiffness_margin!r})"
            )
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,) or not np.all(np.abs(a) <= 1.0):
            raise ValueError(f"action must be 3 numbers in [-1, 1] (a gains action), got {action!r}")
        self.action = a.astype(np.float32)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        o = np.asarray(observation)
        return (np.tile(self.action, (o.shape[0], 1)) if o.ndim == 2 else self.action.copy()), state
