"""ContactForce-v0: the environment class (task logic, actions, reward) over :mod:`.physics`."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from . import control
from .physics import ArmWallPhysics
from .tasks import START_POSITION, TARGET_POSITION, TASKS

#: Control period (s): the policy acts, the force law runs and an observation is made every 1 ms.
CONTROL_PERIOD = 0.001
#: Link lengths (m), design.md §1; used for inverse kinematics of the start pose and reach checks.
LINK_LENGTHS = (1.0, 1.0)
#: The wall must lie beyond the start (x = 1 m) and within this reach (m) at the contact height.
MIN_WALL_POSITION = 1.02
MAX_REACH_X = 1.75

#: Largest |v| (N) in residual mode; the paper's law peaks near 2.0e4 N on the default scenario.
RESIDUAL_V_MAX = 3.0e4
#: Scale (N) of the residual mapping's linear region around v = 0 (see ``action_to_v``).
RESIDUAL_V_SOFT = 20.0
#: Largest |τ| (N m) in torque mode when ``torque_limit`` is None.
TORQUE_ACTION_MAX = 100.0
#: Gains mode ranges (kfp (1), kfv (s), kfi (1/s)): a decade either side of the paper's gains,
#: log-uniform, so action 0 is the paper's (1000, 5, 6000).
GAIN_RANGES = ((100.0, 1.0e4), (0.5, 50.0), (600.0, 6.0e4))

#: Default ranges of ``randomize=True`` (see :class:`Randomization`).
DEFAULT_RANDOMIZATION = dict(
    wall_position=(1.1, 1.25),
    wall_stiffness=(50.0, 600.0),
    force_target=(10.0, 20.0),
    start_offset=0.05,
    force_noise_std=(0.0, 0.05),
)

OBSERVATION_NAMES = (
    "q1", "q2",                      # joint angles, rad
    "q1_dot", "q2_dot",              # joint rates, rad/s
    "x", "y",                        # tip position, m
    "x_dot", "y_dot",                # tip velocity, m/s
    "x_des", "y_des",                # desired tip position, m
    "x_dot_des", "y_dot_des",        # desired tip velocity, m/s
    "x_ddot_des", "y_ddot_des",      # desired tip acceleration, m/s²
    "f_x", "f_y",                    # sensed force on the wall, N
    "f_des_x", "f_des_y",            # desired force, N
    "f_dot_des_x", "f_dot_des_y",    # desired force rate, N/s
    "ef_x", "ef_y",                  # force error fd − f, N
    "int_ef_x", "int_ef_y",          # ∫ ef dt since the start, N s
    "contact",                       # 1 while a contact force is sensed, else 0
)  # fmt: skip

#: Joint rate (rad/s) above which the simulation counts as unstable and the episode ends.
MAX_JOINT_RATE = 200.0
#: Range (N) of the force sensor per axis; readings saturate there, as a real F/T sensor's do.
SENSOR_RANGE = 1.0e4
#: Largest target force (N) the environment accepts.
MAX_FORCE_TARGET = 1000.0


def _bounds(*pairs):
    return {name: rng for names, rng in pairs for name in names}


#: Observation bounds and why they hold: angles are wrapped to [−π, π]; joint rates end the episode
#: above 200 rad/s, so the tip speed is below l1·200 + l2·400 = 600 m/s; positions lie within the
#: 2 m reach; the references are those of the tasks; the sensor saturates at ±1e4 N; fd is at most
#: 1.25 × 1000 N and ḟd at most 2π × 250 N/s; ∫ef over 4 s of |ef| ≤ 1.2e4 N stays below 1e5 N s.
OBSERVATION_BOUNDS = _bounds(
    (("q1", "q2"), (-np.pi, np.pi)),
    (("q1_dot", "q2_dot"), (-MAX_JOINT_RATE, MAX_JOINT_RATE)),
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
)

REWARD_TERMS = ("force", "position", "torque", "termination")


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the dense reward (see :class:`ContactForceEnv`)."""

    force: float = 0.6
    force_scale: float = 2.0  #: N
    position: float = 0.3
    position_scale: float = 0.02  #: m
    position_range: float = 0.2  #: m
    torque: float = 0.1
    torque_scale: float = 200.0  #: N m
    termination: float = 50.0


@dataclass(frozen=True)
class Randomization:
    """Ranges drawn uniformly at every reset when ``randomize`` is set.

    Attributes:
        wall_position: (low, high) of x0, m.
        wall_stiffness: (low, high) of ke, N/m.
        force_target: (low, high) of the target force, N.
        start_offset: half-width of a square around (1, 1) m where the tip starts, m.
        force_noise_std: (low, high) of the sensor noise standard deviation, N.
    """

    wall_position: tuple[float, float] = DEFAULT_RANDOMIZATION["wall_position"]
    wall_stiffness: tuple[float, float] = DEFAULT_RANDOMIZATION["wall_stiffness"]
    force_target: tuple[float, float] = DEFAULT_RANDOMIZATION["force_target"]
    start_offset: float = DEFAULT_RANDOMIZATION["start_offset"]
    force_noise_std: tuple[float, float] = DEFAULT_RANDOMIZATION["force_noise_std"]


def inverse_kinematics(tip: tuple[float, float]) -> np.ndarray:
    """Joint angles (rad) that put the tip at ``tip`` (m), elbow-down branch (q2 > 0)."""
    l1, l2 = LINK_LENGTHS
    x, y = tip
    c2 = (x * x + y * y - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if not -1.0 < c2 < 1.0:
        raise ValueError(f"tip position {tip} m is outside the arm's reach ({abs(l1 - l2)}, {l1 + l2}) m")
    q2 = np.arccos(c2)
    q1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2])


def _check_range(name: str, value: float, low: float, high: float, low_open=True, high_open=True) -> float:
    """Return float(value) or raise ValueError naming the argument and its valid range."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = np.isfinite(v) or (high == np.inf and v == np.inf and not high_open)
    ok = ok and (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        lb, rb = "(" if low_open else "[", ")" if high_open else "]"
        raise ValueError(f"{name} must be in {lb}{low}, {high}{rb}, got {value!r}")
    return v


class ContactForceEnv(gym.Env):
    """Two-link arm against a compliant wall: regulate the contact force while tracking position.

    ## Description

    The planar two-link rotational arm of Tanner & Kyriakopoulos, "Position and Force Control by
    Reaction Compensation" (§3.1): links of 1 m and 1 kg (uniform rods), base at the origin,
    gravity along −y.  Its tip starts at rest at (1, 1) m, moves towards (1.5, 0.886) m and meets
    a compliant wall at x = x0 (1.2 m) whose reaction is the paper's massless linear spring
    f = ke (x − x0)⁺ (150 N/m), computed by MuJoCo inside its own step.  Once a contact force is
    sensed the desired force switches from 0 to its target (20 N) along the wall normal; the
    tip must keep tracking its reference along the wall.

    The environment contains the paper's inverse-dynamics position loop (eqs. 2–5, Ka = 1 kg,
    Kv = 20 N s/m, Kp = 100 N/m) as a servo that runs at every 0.5 ms physics step, and the
    partial reaction compensation h = f + Λ Ka⁻¹ v that makes the error dynamics
    Ka ëp + Kv ėp + Kp ep = −v (design.md §2).  The policy acts every 1 ms control step
    (``frame_skip`` control steps per ``step``).

    ## Action Space

    ``Box(-1, 1, float32)`` in every mode; public methods map it to physical commands:

    | mode | shape | meaning | mapping |
    |---|---|---|---|
    | ``"residual"`` | (2,) | v of eq. 7 (N), x and y | ``action_to_v``: v = v_s sinh(a asinh(v_max/v_s)), v_s = 20 N, v_max = 3e4 N; a = 0 is v = 0 (pure position control with full compensation) |
    | ``"torque"`` | (2,) | joint torques (N m) | ``action_to_torque``: τ = a τ_max, τ_max = ``torque_limit`` or 100 N m |
    | ``"gains"`` | (3,) | kfp (1), kfv (s), kfi (1/s) | ``action_to_gains``: log-uniform on [100, 1e4] × [0.5, 50] × [600, 6e4]; a = 0 is the paper's (1000, 5, 6000) |

    In ``"gains"`` mode the environment applies the reaction-compensation law
    v = kfp ef + kfv σ (ḟd − K̂e ẋ) + kfi ∫ef at every control step with the latest gains and
    ``stiffness_estimate`` K̂e, computed from the very observation vector the agent receives.
    The inverse maps (``v_to_action``, ``torque_to_action``, ``gains_to_action``) let analytic
    policies work in physical units.  Actions outside [−1, 1] are clipped and flagged in
    ``info["clipped"]``; a non-finite action raises ``ValueError`` and changes nothing.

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
    | 14–15 | f_x, f_y: sensed force the tip exerts on the wall (with sensor noise) | N |
    | 16–17 | f_des_x, f_des_y | N |
    | 18–19 | f_dot_des_x, f_dot_des_y | N/s |
    | 20–21 | ef_x, ef_y = fd − f | N |
    | 22–23 | int_ef_x, int_ef_y = ∫ ef dt (rectangle rule, 1 ms) | N s |
    | 24 | contact: 1 while the sensed normal force exceeds the contact threshold | – |

    Every entry has a finite physical bound (``OBSERVATION_BOUNDS`` says why each holds): angles
    are wrapped to [−π, π], the force sensor saturates at ±1e4 N.

    ## Rewards

    r = reward_force + reward_position + reward_torque + reward_termination, each in ``info``:

    - ``reward_force`` = 0.3 / (1 + (e_f / 2 N)²) + 0.3 / (1 + (e_f / f_target)²), e_f = f_goal − f_x
      with the true normal force; f_goal is fd after contact and the target force before it, so
      staying off the wall is not free, and the wide kernel rewards approaching it.
    - ``reward_position`` = 0.3 [1 / (1 + (e_t / 0.02 m)²) − min(|e_t| / 0.2 m, 1)], e_t = y_des − y,
      the error along the wall: a kernel for precision and a linear cost that keeps a gradient far
      from the reference (without it an agent in residual mode learned to leave the reference).
    - ``reward_torque`` = −0.1 u / (1 + u), u = (‖τ‖ / 200 N m)²: bounded, so a brief impact
      transient costs little and sustained large torque costs up to 0.1 per step.
    - ``reward_termination`` = −50 on the step that ends the episode for an unsafe force or an
      unstable simulation, else 0.

    Per-step reward lies in [−50.4, 0.9].

    ## Starting State

    At rest, tip at (1, 1) m, elbow-down branch (q = (0, π/2) rad).  With ``randomize`` the tip
    starts uniformly within ±``start_offset`` m of (1, 1) and the wall, stiffness, target force
    and sensor noise are drawn from their ranges at every reset.

    ## Info

    Every step: ``time`` (s), ``force`` (sensed) and ``force_true`` (N, 2-vectors), ``force_desired``
    (N), ``position`` and ``position_desired`` (m), ``torque`` (N m), ``contact``, ``contact_time``
    (s or None), ``clipped``, ``sim_unstable``, ``unsafe_force``, the episode's ``wall_position``,
    ``wall_stiffness`` and ``force_target``, ``gains`` (gains mode), and ``reward_<term>`` for each
    reward term (they sum to the reward).  With ``frame_skip > 1``, ``substeps`` lists the record
    of every 1 ms control step of the ``step`` (time, forces, positions, torque, contact, clipped).

    ## Episode End

    - Truncation at the task's length: 2 s (regulation) or 4 s (tracking) of 1 ms control steps.
    - Termination when the true normal force exceeds ``force_limit`` (``info["unsafe_force"]``)
      or the simulation is unstable (``info["sim_unstable"]``: a non-finite state or torque,
      a joint rate above 200 rad/s, or a MuJoCo instability warning).  The observation returned
      then is the last finite one; no NaN ever reaches an observation or a reward.

    ## Arguments

    | argument | default | unit | valid | meaning |
    |---|---|---|---|---|
    | ``action_mode`` | ``"residual"`` | – | "residual", "torque", "gains" | what the action commands |
    | ``task`` | ``"regulation"`` | – | "regulation", "tracking" | scenario (design.md §3) |
    | ``wall_position`` | 1.2 | m | (1.02, 1.75 − force_target/wall_stiffness) | x0 of the wall plane |
    | ``wall_stiffness`` | 150.0 | N/m | (0, 1e5] | ke of the wall |
    | ``stiffness_estimate`` | None | N/m | (0, 1e5] | K̂e of the gains-mode law; None = ``wall_stiffness`` |
    | ``force_target`` | 20.0 | N | (0, min(force_limit, 1000)) | desired contact force |
    | ``frame_skip`` | 1 | control steps | 1 … 100 | control steps per ``step`` |
    | ``torque_limit`` | None | N m | (0, ∞) or None | symmetric actuator saturation; None = ideal |
    | ``force_noise_std`` | 0.0 | N | [0, 10] | std of white Gaussian sensor noise per axis |
    | ``randomize`` | False | – | False, True or dict of :class:`Randomization` fields | per-reset randomization |
    | ``force_limit`` | 200.0 | N | (0, ∞] | unsafe normal force: terminates the episode |
    | ``contact_threshold`` | 0.1 | N | (0, force_target) | sensed normal force above which contact is sensed, plus 3 noise std |
    | ``render_mode`` | None | – | None, "rgb_array", "human" | rendering |
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 50}

    def __init__(
        self,
        action_mode: str = "residual",
        task: str = "regulation",
        wall_position: float = 1.2,
        wall_stiffness: float = 150.0,
        stiffness_estimate: float | None = None,
        force_target: float = 20.0,
        frame_skip: int = 1,
        torque_limit: float | None = None,
        force_noise_std: float = 0.0,
        randomize: bool | dict = False,
        force_limit: float = 200.0,
        contact_threshold: float = 0.1,
        render_mode: str | None = None,
    ):
        if action_mode not in ("residual", "torque", "gains"):
            raise ValueError(f"action_mode must be one of 'residual', 'torque', 'gains', got {action_mode!r}")
        if task not in TASKS:
            raise ValueError(f"task must be one of {sorted(TASKS)}, got {task!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}")
        self.action_mode = action_mode
        self.task = TASKS[task]
        self.force_limit = _check_range("force_limit", force_limit, 0.0, np.inf, high_open=False)
        self.wall_stiffness = _check_range("wall_stiffness", wall_stiffness, 0.0, 1e5, high_open=False)
        self.force_target = _check_range("force_target", force_target, 0.0, min(self.force_limit, MAX_FORCE_TARGET))
        self.wall_position = _check_range(
            "wall_position", wall_position, MIN_WALL_POSITION, MAX_REACH_X - self.force_target / self.wall_stiffness
        )
        self.stiffness_estimate = (
            self.wall_stiffness
            if stiffness_estimate is None
            else _check_range("stiffness_estimate", stiffness_estimate, 0.0, 1e5, high_open=False)
        )
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or not 1 <= frame_skip <= 100:
            raise ValueError(f"frame_skip must be an integer in [1, 100], got {frame_skip!r}")
        self.frame_skip = int(frame_skip)
        self.torque_limit = None if torque_limit is None else _check_range("torque_limit", torque_limit, 0.0, np.inf)
        self.force_noise_std = _check_range("force_noise_std", force_noise_std, 0.0, 10.0, low_open=False, high_open=False)
        self.contact_threshold = _check_range("contact_threshold", contact_threshold, 0.0, self.force_target)
        self.randomization = self._parse_randomize(randomize)
        self.render_mode = render_mode
        self.reward_weights = RewardWeights()
        self.position_gains = control.PositionGains()

        self.physics = ArmWallPhysics(self.wall_position, self.wall_stiffness)
        self._servo_steps = int(round(CONTROL_PERIOD / self.physics.timestep))
        self._episode_steps = int(round(self.task.duration / CONTROL_PERIOD))
        self.observation_names = OBSERVATION_NAMES
        self._obs_index = {n: i for i, n in enumerate(OBSERVATION_NAMES)}
        self.observation_space = self._make_observation_space()
        n_act = 3 if action_mode == "gains" else 2
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self._renderer = None
        self._reset_episode_state()

    # --- argument handling -------------------------------------------------------------------------
    def _parse_randomize(self, randomize) -> Randomization | None:
        if randomize is False or randomize is None:
            return None
        if randomize is True:
            r = Randomization()
        elif isinstance(randomize, dict):
            unknown = set(randomize) - set(Randomization.__dataclass_fields__)
            if unknown:
                raise ValueError(
                    f"randomize has unknown keys {sorted(unknown)}; valid keys: {sorted(Randomization.__dataclass_fields__)}"
                )
            r = Randomization(**{**asdict(Randomization()), **randomize})
        else:
            raise ValueError(f"randomize must be False, True or a dict of ranges, got {randomize!r}")
        for name in ("wall_position", "wall_stiffness", "force_target", "force_noise_std"):
            lo, hi = getattr(r, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise ValueError(f"randomize['{name}'] must be a finite (low, high) with low <= high, got {(lo, hi)}")
        _check_range("randomize['wall_stiffness'] low", r.wall_stiffness[0], 0.0, 1e5, high_open=False)
        _check_range("randomize['force_target'] low", r.force_target[0], 0.0, min(self.force_limit, MAX_FORCE_TARGET))
        _check_range("randomize['force_target'] high", r.force_target[1], 0.0, min(self.force_limit, MAX_FORCE_TARGET))
        _check_range("randomize['force_noise_std'] low", r.force_noise_std[0], 0.0, 10.0, low_open=False)
        _check_range("randomize['force_noise_std'] high", r.force_noise_std[1], 0.0, 10.0, low_open=False, high_open=False)
        _check_range("randomize['start_offset']", r.start_offset, 0.0, 0.2, low_open=False)
        _check_range("randomize['wall_position'] low", r.wall_position[0], MIN_WALL_POSITION + r.start_offset, np.inf)
        worst = r.wall_position[1] + r.force_target[1] / r.wall_stiffness[0]
        if worst >= MAX_REACH_X:
            raise ValueError(
                "randomize: wall_position high + force_target high / wall_stiffness low must be < "
                f"{MAX_REACH_X} m (the arm's reach at the contact height), got {worst:.3f} m"
            )
        return r

    def _make_observation_space(self) -> spaces.Box:
        """Finite physical bounds, each one a guarantee (see OBSERVATION_BOUNDS)."""
        low = np.array([OBSERVATION_BOUNDS[n][0] for n in OBSERVATION_NAMES], dtype=np.float32)
        high = np.array([OBSERVATION_BOUNDS[n][1] for n in OBSERVATION_NAMES], dtype=np.float32)
        return spaces.Box(low, high, dtype=np.float32)

    # --- action mappings (public: analytic policies act in physical units through them) -----------
    def action_to_v(self, action) -> np.ndarray:
        """Residual action in [−1, 1]² → v (N): v = v_s sinh(a asinh(v_max / v_s))."""
        k = np.arcsinh(RESIDUAL_V_MAX / RESIDUAL_V_SOFT)
        return RESIDUAL_V_SOFT * np.sinh(np.asarray(action, dtype=float) * k)

    def v_to_action(self, v) -> np.ndarray:
        """Inverse of :meth:`action_to_v`; |v| > 3e4 N maps outside [−1, 1] (and is clipped)."""
        k = np.arcsinh(RESIDUAL_V_MAX / RESIDUAL_V_SOFT)
        return np.arcsinh(np.asarray(v, dtype=float) / RESIDUAL_V_SOFT) / k

    @property
    def torque_action_max(self) -> float:
        """τ (N m) of a torque action of 1: ``torque_limit`` or 100 N m."""
        return self.torque_limit if self.torque_limit is not None else TORQUE_ACTION_MAX

    def action_to_torque(self, action) -> np.ndarray:
        """Torque action in [−1, 1]² → joint torques (N m)."""
        return np.asarray(action, dtype=float) * self.torque_action_max

    def torque_to_action(self, torque) -> np.ndarray:
        """Inverse of :meth:`action_to_torque`."""
        return np.asarray(torque, dtype=float) / self.torque_action_max

    def action_to_gains(self, action) -> np.ndarray:
        """Gains action in [−1, 1]³ → (kfp, kfv, kfi), log-uniform on ``GAIN_RANGES``."""
        lo, hi = np.log(np.array(GAIN_RANGES)).T
        return np.exp(lo + (np.asarray(action, dtype=float) + 1.0) * 0.5 * (hi - lo))

    def gains_to_action(self, gains) -> np.ndarray:
        """Inverse of :meth:`action_to_gains`; gains must be positive."""
        lo, hi = np.log(np.array(GAIN_RANGES)).T
        return 2.0 * (np.log(np.asarray(gains, dtype=float)) - lo) / (hi - lo) - 1.0

    # --- gymnasium API -----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = np.array(START_POSITION)
        self._wall_position, self._wall_stiffness = self.wall_position, self.wall_stiffness
        self._force_target, self._noise_std = self.force_target, self.force_noise_std
        if self.randomization is not None:
            r, rng = self.randomization, self.np_random
            self._wall_position = float(rng.uniform(*r.wall_position))
            self._wall_stiffness = float(rng.uniform(*r.wall_stiffness))
            self._force_target = float(rng.uniform(*r.force_target))
            self._noise_std = float(rng.uniform(*r.force_noise_std))
            start = start + rng.uniform(-r.start_offset, r.start_offset, size=2)
        self.physics.set_wall(self._wall_position, self._wall_stiffness)
        self.physics.set_state(inverse_kinematics(tuple(start)), np.zeros(2))
        self._reset_episode_state()
        self._measure()
        self._last_obs = self._observation()
        return self._last_obs.copy(), self._info(np.zeros(2), False, self._zero_rewards())

    def _reset_episode_state(self):
        self._step_count = 0
        self._contact_time = None
        self._force_error_integral = np.zeros(2)
        self._gains = np.array([control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI])

    def step(self, action):
        action = self._validate_action(action)
        clipped = bool(np.any(np.abs(action) > 1.0))
        action = np.clip(action, -1.0, 1.0)
        if self.action_mode == "residual":
            v_command = self.action_to_v(action)
        elif self.action_mode == "gains":
            self._gains = self.action_to_gains(action)
        else:
            joint_torque = self.action_to_torque(action)

        stable, unsafe = True, False
        torque = np.zeros(2)
        rewards = self._zero_rewards()
        substeps = [] if self.frame_skip > 1 else None
        for _ in range(self.frame_skip):
            if self.action_mode == "gains":
                v_command = self._gains_law_v(self._last_obs)
            for _ in range(self._servo_steps):
                if self.action_mode == "torque":
                    torque = joint_torque
                else:
                    torque = self._servo_torque(v_command)
                if self.torque_limit is not None:
                    clipped |= bool(np.any(np.abs(torque) > self.torque_limit))
                    torque = np.clip(torque, -self.torque_limit, self.torque_limit)
                if not np.all(np.isfinite(torque)):
                    stable = False
                    break
                stable = self.physics.step(torque) and float(np.abs(self.physics.data.qvel).max()) < MAX_JOINT_RATE
                if not stable:
                    break
            if not stable:
                break
            self._step_count += 1
            self._measure()
            self._last_obs = self._observation()
            unsafe = self._true_force[0] > self.force_limit
            step_rewards = self._rewards(torque)
            for k in rewards:
                rewards[k] += step_rewards[k]
            if substeps is not None:
                substeps.append(self._info(torque, clipped, step_rewards, brief=True))
            if unsafe or self._step_count >= self._episode_steps:
                break  # a frame_skip that does not divide the episode ends it on time
        terminated = unsafe or not stable
        if terminated:
            rewards["termination"] = -self.reward_weights.termination
            torque = np.where(np.isfinite(torque), torque, 0.0)
        truncated = (not terminated) and self._step_count >= self._episode_steps
        reward = float(sum(rewards.values()))
        info = self._info(torque, clipped, rewards)
        if not stable:
            # MuJoCo may have reset or poisoned its data: report the last finite measurement
            info["position"] = self._last_position.copy()
        info["sim_unstable"] = not stable
        info["unsafe_force"] = bool(unsafe)
        if substeps:
            info["substeps"] = substeps
        if self.render_mode == "human":
            self.render()
        return self._last_obs.copy(), reward, bool(terminated), bool(truncated), info

    def _validate_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be a numeric array of shape {self.action_space.shape}, got {action!r}") from None
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape} in {self.action_mode!r} mode, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {a}; the environment's state is unchanged")
        return a

    # --- the control pipeline ---------------------------------------------------------------------
    def _measure(self):
        """Sense the wall force, update contact, references, force error and its integral."""
        p = self.physics
        self._last_position = p.tip_position()
        self._true_force = p.wall_force()
        noise = self.np_random.normal(0.0, self._noise_std, size=2) if self._noise_std > 0 else np.zeros(2)
        self._sensed_force = np.clip(self._true_force + noise, -SENSOR_RANGE, SENSOR_RANGE)
        t = self._step_count * CONTROL_PERIOD
        self._contact = bool(self._sensed_force[0] > self.contact_threshold + 3.0 * self._noise_std)
        if self._contact and self._contact_time is None:
            self._contact_time = t
        self._x_des, self._xdot_des, self._xddot_des = self.task.motion_reference(t, TARGET_POSITION)
        self._f_des, self._fdot_des = self.task.force_reference(t, self._contact_time, self._force_target)
        self._force_error = self._f_des - self._sensed_force
        self._force_error_integral = self._force_error_integral + self._force_error * CONTROL_PERIOD

    def _observation(self) -> np.ndarray:
        p = self.physics
        angles = np.mod(p.joint_positions() + np.pi, 2.0 * np.pi) - np.pi
        parts = (
            angles, p.joint_velocities(), self._last_position, p.tip_velocity(),
            self._x_des, self._xdot_des, self._xddot_des, self._sensed_force, self._f_des,
            self._fdot_des, self._force_error, self._force_error_integral, [float(self._contact)],
        )  # fmt: skip
        return np.concatenate(parts).astype(np.float32)

    def _gains_law_v(self, obs: np.ndarray) -> np.ndarray:
        """The reaction-compensation law of the gains mode, from the agent's own observation."""
        o = obs.astype(np.float64)
        i = self._obs_index
        f = o[i["f_x"] : i["f_y"] + 1]
        return control.reaction_compensation_v(
            o[i["ef_x"] : i["ef_y"] + 1],
            o[i["int_ef_x"] : i["int_ef_y"] + 1],
            o[i["f_dot_des_x"] : i["f_dot_des_y"] + 1],
            o[i["x_dot"] : i["y_dot"] + 1],
            control.contact_switch(f),
            *self._gains,
            self.stiffness_estimate,
        )

    def _servo_torque(self, v: np.ndarray) -> np.ndarray:
        """The inverse-dynamics position loop with partial compensation, at the physics rate."""
        p = self.physics
        mass, jac = p.mass_matrix(), p.jacobian()
        accel = control.task_space_acceleration(
            self._x_des, self._xdot_des, self._xddot_des, p.tip_position(), p.tip_velocity(), self.position_gains
        )
        h = control.compensation_force(self._sensed_force, v, mass, jac, self.position_gains)
        return control.inverse_dynamics_torque(mass, p.bias_torques(), jac, p.jacobian_dot_qdot(), accel, h)

    # --- reward and info ---------------------------------------------------------------------------
    def _zero_rewards(self) -> dict[str, float]:
        return {k: 0.0 for k in REWARD_TERMS}

    def _rewards(self, torque: np.ndarray) -> dict[str, float]:
        w = self.reward_weights
        goal = self._f_des[0] if self._contact_time is not None else self._force_target
        e_f = (goal - self._true_force[0]) / w.force_scale
        e_f_wide = (goal - self._true_force[0]) / self._force_target
        e_t = (self._x_des[1] - self._last_position[1]) / w.position_scale
        u = float(np.sum(np.square(torque))) / w.torque_scale**2
        return {
            # a 2 N kernel for precision and one as wide as the target force, which rewards
            # approaching the wall from afar (before contact e_f is the whole target)
            "force": float(w.force * 0.5 * (1.0 / (1.0 + e_f * e_f) + 1.0 / (1.0 + e_f_wide * e_f_wide))),
            # a kernel for precision plus a linear cost (clipped at 0.2 m) that keeps a gradient
            # far from the reference, so that an agent cannot trade the wall direction for force
            "position": float(w.position * (1.0 / (1.0 + e_t * e_t) - min(abs(e_t) * w.position_scale / w.position_range, 1.0))),
            "torque": float(-w.torque * u / (1.0 + u)),
            "termination": 0.0,
        }

    def _info(self, torque, clipped: bool, rewards: dict[str, float], brief: bool = False) -> dict[str, Any]:
        """The step's info; ``brief`` gives only the per-control-step record of ``info["substeps"]``."""
        info = {
            "time": self._step_count * CONTROL_PERIOD,
            "force": self._sensed_force.copy(),
            "force_true": self._true_force.copy(),
            "force_desired": self._f_des.copy(),
            "position": self._last_position.copy(),
            "position_desired": self._x_des.copy(),
            "torque": np.asarray(torque, dtype=float).copy(),
            "contact": bool(self._contact),
            "clipped": bool(clipped),
        }
        if brief:
            return info
        info |= {
            "contact_time": self._contact_time,
            "sim_unstable": False,
            "unsafe_force": False,
            "wall_position": self._wall_position,
            "wall_stiffness": self._wall_stiffness,
            "force_target": self._force_target,
        }
        if self.action_mode == "gains":
            info["gains"] = self._gains.copy()
        info.update({f"reward_{k}": v for k, v in rewards.items()})
        return info

    # --- rendering ---------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array' or 'human' to make()")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._renderer = MujocoRenderer(
                self.physics.model, self.physics.data, width=640, height=480, camera_name="side_view"
            )
        viewer = self._renderer._get_viewer(self.render_mode)
        force = float(self._true_force[0])
        if force > 1e-3:
            # the wall's reaction on the tip, along −x: 2.5 cm of arrow per newton
            tip = np.append(self.physics.tip_position(), 0.05)
            rot = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).ravel()  # geom z along −x
            viewer.add_marker(
                type=mujoco.mjtGeom.mjGEOM_ARROW, pos=tip, mat=rot,
                size=np.array([0.02, 0.02, 0.025 * force]), rgba=np.array([0.9, 0.1, 0.1, 1.0]),
            )  # fmt: skip
        return self._renderer.render(self.render_mode)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
