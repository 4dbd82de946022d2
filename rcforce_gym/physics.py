"""Physics queries on the MuJoCo model of the arm and the wall, apart from any task logic.

Every quantity is in SI units in the world frame of ``assets/two_link_wall.xml``: the arm moves in
the x-y plane, so task-space vectors are 2-vectors (x, y) in m, m/s or N and joint vectors are
(shoulder, elbow) in rad, rad/s or N m.  Every method returns a fresh array, never a view of
``MjData``.
"""

from __future__ import annotations

from importlib import resources

import mujoco
import numpy as np

MODEL_FILE = "two_link_wall.xml"

#: Distance (m) from the wall plane to the spring's anchor along the wall normal, as in the XML.
ANCHOR_DISTANCE = 1.0e5
#: Height (m) of the anchor; the tangential leak of the wall force is |y - ANCHOR_HEIGHT| / L0.
ANCHOR_HEIGHT = 0.886

# MuJoCo warnings that mean the simulation went unstable (it resets its data silently on them)
_BADQACC, _BADQPOS, _BADQVEL, _BADCTRL = (
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADCTRL),
)


def model_path() -> str:
    """Path of the packaged MJCF file."""
    return str(resources.files("rcforce_gym") / "assets" / MODEL_FILE)


class ArmWallPhysics:
    """The two-link arm and the compliant wall: state, kinematics, dynamics and the wall force.

    Args:
        wall_position: x0 of the wall plane, m.
        wall_stiffness: ke of the wall spring, N/m.
    """

    def __init__(self, wall_position: float = 1.2, wall_stiffness: float = 150.0):
        self.model = mujoco.MjModel.from_xml_path(model_path())
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._tip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")
        self._anchor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "wall_anchor")
        self._spring = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "wall_spring")
        self._link2 = m.site_bodyid[self._tip]
        self._wall_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "wall")
        self._wall_geom_offset = m.geom_pos[self._wall_geom, 0] - 1.2
        adr = lambda name: m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)]
        self._s_qpos, self._s_qvel = adr("shoulder_pos"), adr("shoulder_vel")
        self._s_tip_pos, self._s_tip_vel = adr("tip_pos"), adr("tip_vel")
        self._s_spring = adr("wall_spring_length")
        self.timestep = float(m.opt.timestep)
        self._jacp = np.zeros((3, m.nv))  # scratch for mj_jacSite / mj_jacDot
        self._full_mass = np.zeros((m.nv, m.nv))
        self.set_wall(wall_position, wall_stiffness)

    # --- configuration -------------------------------------------------------------------------
    def set_wall(self, position: float, stiffness: float) -> None:
        """Move the wall plane to x = ``position`` (m) and set its stiffness (N/m)."""
        m = self.model
        m.site_pos[self._anchor] = (position + ANCHOR_DISTANCE, ANCHOR_HEIGHT, 0.0)
        m.tendon_stiffness[self._spring] = stiffness
        m.geom_pos[self._wall_geom, 0] = position + self._wall_geom_offset
        self.wall_position = float(position)
        self.wall_stiffness = float(stiffness)

    def set_state(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Set joint angles (rad) and rates (rad/s), clear controls and warnings, recompute."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos
        self.data.qvel[:] = qvel
        mujoco.mj_forward(self.model, self.data)

    def step(self, torque: np.ndarray, n_steps: int = 1) -> bool:
        """Hold joint torques ``torque`` (N m) for ``n_steps`` physics steps.

        Returns True if the simulation stayed finite and MuJoCo raised no instability warning
        (MuJoCo silently resets its data after a bad acceleration, so its counters are checked).
        """
        d = self.data
        before = self._instability_warnings()
        d.ctrl[:] = torque
        for _ in range(n_steps):
            mujoco.mj_step(self.model, d)
        finite = bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())
        return finite and self._instability_warnings() == before

    def _instability_warnings(self) -> int:
        w = self.data.warning
        return w[_BADQACC].number + w[_BADQPOS].number + w[_BADQVEL].number + w[_BADCTRL].number

    def warning_count(self) -> int:
        """Total number of MuJoCo warnings of any kind since the last ``set_state``."""
        return int(sum(self.data.warning[i].number for i in range(mujoco.mjtWarning.mjNWARNING)))

    # --- state and kinematics ------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    def joint_positions(self) -> np.ndarray:
        """q (rad), from the joint position sensors."""
        return self.data.sensordata[self._s_qpos : self._s_qpos + 2].copy()

    def joint_velocities(self) -> np.ndarray:
        """q̇ (rad/s), from the joint velocity sensors."""
        return self.data.sensordata[self._s_qvel : self._s_qvel + 2].copy()

    def tip_position(self) -> np.ndarray:
        """x = (x, y) of the end effector (m)."""
        return self.data.sensordata[self._s_tip_pos : self._s_tip_pos + 2].copy()

    def tip_velocity(self) -> np.ndarray:
        """ẋ of the end effector (m/s)."""
        return self.data.sensordata[self._s_tip_vel : self._s_tip_vel + 2].copy()

    def jacobian(self) -> np.ndarray:
        """Task Jacobian J (2x2, m/rad) of the tip: ẋ = J q̇."""
        mujoco.mj_jacSite(self.model, self.data, self._jacp, None, self._tip)
        return self._jacp[:2].copy()

    def jacobian_dot_qdot(self) -> np.ndarray:
        """J̇ q̇ (m/s²): the tip acceleration at zero joint acceleration."""
        mujoco.mj_jacDot(self.model, self.data, self._jacp, None, self.data.site_xpos[self._tip], self._link2)
        return self._jacp[:2] @ self.data.qvel

    # --- dynamics -------------------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        """Joint-space inertia M(q) (2x2, kg m²)."""
        mujoco.mj_fullM(self.model, self.data, self._full_mass)
        return self._full_mass.copy()

    def bias_torques(self) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) (N m): Coriolis, centrifugal and gravity torques."""
        return self.data.qfrc_bias.copy()

    # --- the wall -----------------------------------------------------------------------------
    def wall_force(self) -> np.ndarray:
        """Force (N) the end effector exerts on the wall, from the spring-length sensor.

        The magnitude is MuJoCo's own passive spring force ke·(L0 − L)⁺ and the direction is the
        tendon's (from the tip to the anchor, +x within 1e-5 rad).  Positive x means pushing.
        Zero before contact and never pulling.
        """
        m = self.model
        length = self.data.sensordata[self._s_spring]
        rest = m.tendon_lengthspring[self._spring, 0]
        magnitude = m.tendon_stiffness[self._spring] * max(0.0, rest - length)
        direction = self.data.site_xpos[self._anchor, :2] - self.data.site_xpos[self._tip, :2]
        return magnitude * direction / np.linalg.norm(direction)
