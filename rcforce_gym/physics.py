"""Physics queries on N simulations of the arm and the wall, apart from any task logic.

:class:`ArmWallPhysics` steps N copies of ``assets/two_link_wall.xml`` on MuJoCo's batch executor
(:class:`mujoco.batch.Batch`: a C++ thread pool, the GIL released, bit-identical results at any
thread count).  Every query returns a fresh array with a leading simulation axis, in SI units in
the world frame: task-space vectors are (N, 2) arrays (x, y) in m, m/s or N, joint vectors (N, 2)
(shoulder, elbow) in rad, rad/s or N m, matrices (N, 2, 2).

**Every query describes the current state.**  ``mj_step`` runs its forward pass (sensors
included) first and integrates last, so after it ``sensordata`` describes the state *before* the
step and the other derived fields RK4's last stage (docs/design.md §1).  :meth:`ArmWallPhysics.step`
therefore asks the batch for ``stage=mjSTAGE_VEL`` after the last substep: MuJoCo's position and
velocity stages and their sensors (mj_fwdPosition, mj_sensorPos, mj_fwdVelocity, mj_sensorVel)
run once more at the new state.  That is the cheapest correct way: the acceleration stage, which
a full ``mj_forward`` would add, computes nothing that is read here (the wall force is a function
of the penetration, a position-stage quantity), and it would use controls that are not applied.
Measured: about 2 µs of the 13 µs of an RK4 step with it.

Quantities that MuJoCo does not batch come from closed-form functions of the current q and q̇
(:mod:`rcforce_gym.kinematics`: :func:`~rcforce_gym.kinematics.jacobian`, :func:`~rcforce_gym.kinematics.jacobian_dot_qdot`); tests hold them to MuJoCo's own ``mj_jacSite`` and
``mj_jacDot`` within 1e-9 after every step.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import NamedTuple

import mujoco
import numpy as np
from mujoco.batch import Batch

from ._jit import bind, jit
from .arm_model import LinkInertia, model_path
from .kinematics import arm_jacobians, jacobian, jacobian_dot_qdot

#: Height (m) of the wall frame's origin: where the regulation scenario's straight free-motion path
#: from (1, 1) to (1.5, 0.886) m crosses the nominal wall x0 = 1.2 m.  A tilted wall turns about it.
WALL_PIVOT_HEIGHT = 0.9544
#: Integrators the environment offers (MuJoCo's names).
INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

# MuJoCo warnings that mean the simulation went unstable (it resets its data silently on them)
_INSTABILITY_WARNINGS = sorted(
    int(getattr(mujoco.mjtWarning, f"mjWARN_BAD{w}")) for w in ("QACC", "QPOS", "QVEL", "CTRL")
)
# they are contiguous in mjtWarning: a range of indices selects them
assert _INSTABILITY_WARNINGS == list(range(_INSTABILITY_WARNINGS[0], _INSTABILITY_WARNINGS[-1] + 1))
_WARN_FIRST, _WARN_STOP = _INSTABILITY_WARNINGS[0], _INSTABILITY_WARNINGS[-1] + 1
_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
_STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)


class MujocoWarning(RuntimeWarning):
    """A warning MuJoCo raised (routed here instead of stdout and ``MUJOCO_LOG.TXT``)."""


def _route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to Python's ``warnings`` instead of stdout and a log file.

    MuJoCo otherwise prints each warning and appends it to ``MUJOCO_LOG.TXT`` in the working
    folder.  The handler is process-wide; it is installed only if none is set, so a user's own
    handler wins.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(lambda msg: warnings.warn(f"MuJoCo: {msg}", MujocoWarning, stacklevel=2))


_route_mujoco_warnings()


def default_threads() -> int:
    """Every core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class Measurement(NamedTuple):
    """What the joint encoders and the position sensors read (each (N, 2)), and the true wall force.

    Attributes:
        q: joint angles, rad.
        qdot: joint rates, rad/s.
        position: tip position, m.
        velocity: tip velocity, m/s.
        wall_force: force the tip exerts on the wall (true, noiseless), N; along the wall normal.
    """

    q: np.ndarray
    qdot: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    wall_force: np.ndarray


class Dynamics(NamedTuple):
    """The arm's dynamics at the current state (for the inverse-dynamics servo).

    Attributes:
        mass_matrix: M(q), (N, 2, 2), kg m².
        bias_torques: C(q, q̇) q̇ + G(q), (N, 2), N m.
        jacobian: J(q) of the tip, (N, 2, 2), m/rad.
        jacobian_dot_qdot: J̇ q̇, (N, 2), m/s².
    """

    mass_matrix: np.ndarray
    bias_torques: np.ndarray
    jacobian: np.ndarray
    jacobian_dot_qdot: np.ndarray


@jit
def mass_at(sparse_row, index):
    """One arm's M (as m00, m01, m11, kg m²) from MuJoCo's sparse inertia row and its dense index map."""
    return sparse_row[index[0]], sparse_row[index[1]], sparse_row[index[3]]


@jit
def sensors_at(sensordata_row, adr, stiffness, normal):
    """One arm's encoders, tip position and velocity sensors, and the wall force, from its sensor row.

    Returns q1, q2 (rad), q̇1, q̇2 (rad/s), x, y (m), ẋ, ẏ (m/s), f_x, f_y (N): the wall force
    ke d⁺ n of the penetration sensor d (m), along the wall normal n.
    """
    s, a = sensordata_row, adr
    magnitude = stiffness * max(s[a[4]], 0.0)
    return (
        s[a[0]],
        s[a[0] + 1],
        s[a[1]],
        s[a[1] + 1],
        s[a[2]],
        s[a[2] + 1],
        s[a[3]],
        s[a[3] + 1],
        magnitude * normal[0],
        magnitude * normal[1],
    )


@jit
def _stable(warning, qvel, baseline):
    """(N,) bool: no new instability warning since ``baseline`` (updated in place) and a finite q̇.

    A non-finite state shows in q̇ (q follows from q̇); NaN fails every comparison.
    """
    n = qvel.shape[0]
    ok = np.empty(n, dtype=np.bool_)
    for i in range(n):
        count = 0
        for w in range(_WARN_FIRST, _WARN_STOP):
            count += warning[i, w, 1]
        ok[i] = count == baseline[i] and abs(qvel[i, 0]) < np.inf and abs(qvel[i, 1]) < np.inf
        baseline[i] = count
    return ok


@jit
def _measure(sensordata, adr, stiffness, normal):
    n = sensordata.shape[0]
    out = np.empty((5, n, 2))
    for i in range(n):
        r = sensors_at(sensordata[i], adr, stiffness[i], normal[i])
        for j in range(5):
            out[j, i, 0], out[j, i, 1] = r[2 * j], r[2 * j + 1]
    return out


def _load_model(timestep: float, integrator: str) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_path(model_path())
    model.opt.timestep = timestep
    model.opt.integrator = INTEGRATORS[integrator]
    # the wall frame and its visual slab are turned per simulation: MuJoCo must not take them as
    # aligned with the world (a sameframe flag makes kinematics ignore a later site/geom quat)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "wall_frame")
    model.site_sameframe[site] = 0
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wall")
    model.geom_sameframe[geom] = 0
    return model


class ArmWallPhysics:
    """N simulations of the two-link arm and its compliant wall, stepped as one batch.

    Args:
        num_sims: N, the number of simulations.
        timestep: physics step, s (at most the control period; the environment chooses it).
        integrator: "RK4" (default), "Euler" or "implicitfast".
        nthread: threads of the batch executor; None = 1 for a single simulation, else every core.
    """

    def __init__(self, num_sims: int = 1, timestep: float = 0.001, integrator: str = "RK4", nthread: int | None = None):
        self.num_sims = int(num_sims)
        self.timestep = float(timestep)
        self.integrator = integrator
        self.nthread = int(nthread) if nthread is not None else (1 if self.num_sims == 1 else default_threads())
        self._build()
        n = self.num_sims
        self.wall_point = np.tile([1.2, WALL_PIVOT_HEIGHT], (n, 1))
        self.wall_normal = np.tile([1.0, 0.0], (n, 1))
        #: each wall's normal angle (rad) as it was set: a copy turns its wall by it, not by arctan2 of the normal
        self.wall_angle = np.zeros(n)
        self.wall_stiffness = np.full(n, 150.0)
        self.set_walls(None, self.wall_point, np.zeros(n), self.wall_stiffness)

    def _build(self) -> None:
        model = _load_model(self.timestep, self.integrator)
        self.model = model
        ids = lambda kind, name: mujoco.mj_name2id(model, kind, name)
        self._tip = ids(mujoco.mjtObj.mjOBJ_SITE, "tip")
        self._wall_site = ids(mujoco.mjtObj.mjOBJ_SITE, "wall_frame")
        self._wall_geom = ids(mujoco.mjtObj.mjOBJ_GEOM, "wall")
        self._wall_actuator = ids(mujoco.mjtObj.mjOBJ_ACTUATOR, "wall_spring")
        self._link1, self._link2 = ids(mujoco.mjtObj.mjOBJ_BODY, "link1"), ids(mujoco.mjtObj.mjOBJ_BODY, "link2")
        #: (l1, l2), m: the arm's link lengths, read from the model
        self.link_lengths = (float(model.body_pos[self._link2, 0]), float(model.site_pos[self._tip, 0]))
        # the visual slab's offset from the wall frame (its face lies on the plane)
        self._wall_geom_offset = model.geom_pos[self._wall_geom, :2] - model.site_pos[self._wall_site, :2]
        adr = lambda name: int(model.sensor_adr[ids(mujoco.mjtObj.mjOBJ_SENSOR, name)])
        self._s_q, self._s_qdot = adr("shoulder_pos"), adr("shoulder_vel")
        self._s_tip_pos, self._s_tip_vel = adr("tip_pos"), adr("tip_vel")
        self._s_depth = adr("wall_penetration")
        self._sensor_addresses = np.array([self._s_q, self._s_qdot, self._s_tip_pos, self._s_tip_vel, self._s_depth])

        self.batch = b = Batch(model, self.num_sims, nthread=self.nthread)
        self._warning_baseline = np.zeros(self.num_sims, dtype=np.int64)
        self._qpos, self._qvel, self._ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self._sensordata, self._qfrc_bias, self._sparse_mass = b.bind("sensordata"), b.bind("qfrc_bias"), b.bind("M")
        self._site_pos, self._site_quat = b.expand("site_pos"), b.expand("site_quat")
        self._geom_pos, self._geom_quat = b.expand("geom_pos"), b.expand("geom_quat")
        self._biasprm = b.expand("actuator_biasprm")
        # per-simulation body fields of set_links, expanded on its first call only
        self._body_fields: dict[str, np.ndarray] | None = None
        # the dense inertia from MuJoCo's sparse lower triangle (CSR rows of M_rownnz, M_colind)
        dense_to_sparse = np.zeros((model.nv, model.nv), dtype=np.int64)
        for row in range(model.nv):
            for k in range(model.M_rowadr[row], model.M_rowadr[row] + model.M_rownnz[row]):
                dense_to_sparse[row, model.M_colind[k]] = dense_to_sparse[model.M_colind[k], row] = k
        self._mass_index = dense_to_sparse.ravel()
        #: wall-clock seconds spent in MuJoCo's batch step since the batch was built (a benchmark's budget reads it)
        self.stepping_seconds = 0.0
        self._stable = bind(_stable, b.warning, self._qvel, self._warning_baseline)

    # --- pickling: the batch is a C++ object; its state rows and per-simulation fields travel ----
    def __getstate__(self):
        keep = ("num_sims", "timestep", "integrator", "nthread", "wall_point", "wall_normal", "wall_angle",
                "wall_stiffness")  # fmt: skip
        state = {k: getattr(self, k) for k in keep}
        state["rows"] = self.batch.state.copy()
        state["links"] = None if self._body_fields is None else self.link_inertia()
        return state

    def __setstate__(self, state):
        rows, links = state.pop("rows"), state.pop("links", None)
        self.__dict__.update(state)
        self._build()
        if "wall_angle" not in state:  # a pickle of before the angle was kept: its normal's angle, to an ulp
            self.wall_angle = np.arctan2(self.wall_normal[:, 1], self.wall_normal[:, 0])
        self.set_walls(None, self.wall_point, self.wall_angle.copy(), self.wall_stiffness)
        if links is not None:
            self.set_links(None, links)
        self.batch.state[:] = rows
        self.batch.forward(stage=_STAGE_VEL)

    # --- configuration -------------------------------------------------------------------------
    def set_walls(self, ids, point, normal_angle, stiffness) -> None:
        """Place the wall of simulations ``ids`` (None = all).

        Args:
            ids: simulation indices, or None for all.
            point: a point of the wall plane, (n, 2), m (its frame's origin).
            normal_angle: angle of the wall normal from +x about +z, (n,), rad (0: the paper's wall).
            stiffness: ke, (n,), N/m.
        """
        sel = slice(None) if ids is None else np.asarray(ids)
        angle = np.asarray(normal_angle, dtype=float)
        point = np.asarray(point, dtype=float)
        normal = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        quat = np.stack([np.cos(angle / 2), np.zeros_like(angle), np.zeros_like(angle), np.sin(angle / 2)], axis=-1)
        self._site_pos[sel, self._wall_site, :2] = point
        self._site_quat[sel, self._wall_site] = quat
        self._biasprm[sel, self._wall_actuator, 1] = -np.asarray(stiffness, dtype=float)
        # the visual slab keeps its place in the wall frame
        c, s = normal[..., 0:1], normal[..., 1:2]
        off = self._wall_geom_offset
        self._geom_pos[sel, self._wall_geom, :2] = point + np.concatenate(
            [c * off[0] - s * off[1], s * off[0] + c * off[1]], axis=-1
        )
        self._geom_quat[sel, self._wall_geom] = quat
        self.wall_point[sel] = point
        self.wall_normal[sel] = normal
        self.wall_angle[sel] = angle
        self.wall_stiffness[sel] = stiffness

    def set_links(self, ids, links: LinkInertia) -> None:
        """Give the links of simulations ``ids`` (None = all) the mass properties ``links`` (see :func:`rcforce_gym.arm_model.lumped_links`).

        Args:
            ids: simulation indices, or None for all.
            links: a :class:`LinkInertia` of (n,) arrays, one value per simulation of ``ids``, or of floats.

        Writes MuJoCo's per-simulation ``body_mass``, ``body_ipos`` (x = c) and ``body_inertia`` (y and
        z = I; x, about the link axis, keeps the MJCF's value), and ``body_subtreemass``; M and the
        bias are then recomputed at the current state.  The fields are expanded on the first call: a
        physics that never calls this steps on the shared model, as before.
        """
        if self._body_fields is None:
            names = ("body_mass", "body_ipos", "body_inertia", "body_subtreemass")
            self._body_fields = {name: self.batch.expand(name) for name in names}
        sel = slice(None) if ids is None else np.atleast_1d(np.asarray(ids, dtype=np.int64))
        n = self.num_sims if ids is None else sel.size
        values = LinkInertia(*(np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in links))
        for name, v in values._asdict().items():
            if not (np.all(np.isfinite(v)) and (name[0] == "c" or np.all(v > 0.0))):
                raise ValueError(f"links.{name} must be finite{'' if name[0] == 'c' else ' and > 0'}, got {v}")
        f = self._body_fields
        for body, (m, c, inertia) in ((self._link1, values[:3]), (self._link2, values[3:])):
            f["body_mass"][sel, body] = m
            f["body_ipos"][sel, body, 0] = c
            f["body_inertia"][sel, body, 1:] = inertia[:, None]
        # MuJoCo's mj_setConst (batch.set_const) would derive the subtree masses, but it also re-derives
        # the sameframe flags that _load_model clears, and a wall turned later would then be ignored
        subtree = f["body_mass"][sel].copy()
        for body in range(self.model.nbody - 1, 0, -1):
            subtree[:, self.model.body_parentid[body]] += subtree[:, body]
        f["body_subtreemass"][sel] = subtree
        self.batch.forward(None if ids is None else sel, stage=_STAGE_VEL)

    def link_inertia(self) -> LinkInertia:
        """The links' mass properties in the plant now, (N,) arrays read back from MuJoCo's model fields."""
        fields, n = self._body_fields or {}, self.num_sims
        mass, ipos, inertia = (
            fields.get(k, np.broadcast_to(getattr(self.model, k), (n, *getattr(self.model, k).shape)))
            for k in ("body_mass", "body_ipos", "body_inertia")
        )
        per_link = [(mass[:, b], ipos[:, b, 0], inertia[:, b, 2]) for b in (self._link1, self._link2)]
        return LinkInertia(*(a.copy() for a in per_link[0] + per_link[1]))

    def set_state(self, ids, qpos, qvel) -> None:
        """Reset simulations ``ids`` (None = all) to joint angles ``qpos`` and rates ``qvel`` (n, 2).

        Time, controls and warning counters restart from zero; every query is then current.
        """
        ids = None if ids is None else np.asarray(ids, dtype=np.int64)
        sel = slice(None) if ids is None else ids
        self.batch.reset(ids, stage=_STAGE_NONE)
        self._qpos[sel] = qpos
        self._qvel[sel] = qvel
        self.batch.forward(ids, stage=_STAGE_VEL)
        self._reset_warning_baseline()

    # --- stepping ----------------------------------------------------------------------------------
    def step(self, torque: np.ndarray, n_steps: int = 1, ids=None) -> np.ndarray:
        """Hold joint torques ``torque`` (N, 2), N m, for ``n_steps`` physics steps.

        Only simulations ``ids`` move (None = all).  Afterwards every query describes the new
        state (``stage=mjSTAGE_VEL``).  Returns (N,) bool: the simulation stayed finite and MuJoCo
        raised no instability warning (MuJoCo silently resets its data after a bad acceleration,
        so its counters are checked).  ``torque`` must be finite.
        """
        if ids is None:
            self._ctrl[:, :2] = torque
        else:
            self._ctrl[ids, :2] = torque[ids]
        began = time.perf_counter()
        self.batch.step(ids, nstep=n_steps, stage=_STAGE_VEL)
        self.stepping_seconds += time.perf_counter() - began
        return self._stable(self.batch.warning, self._qvel, self._warning_baseline)

    def _reset_warning_baseline(self) -> None:
        self._warning_baseline = np.add.reduce(self.batch.warning[:, _WARN_FIRST:_WARN_STOP, 1], axis=1).astype(
            np.int64
        )

    def warning_count(self) -> np.ndarray:
        """Number of MuJoCo warnings of any kind per simulation since its last ``set_state``, (N,)."""
        return self.batch.warning[:, :, 1].sum(axis=1)

    # --- queries (current state) ---------------------------------------------------------------
    @property
    def time(self) -> np.ndarray:
        """Simulated time of each simulation, (N,), s."""
        return self.batch.bind("time").copy()

    def joint_positions(self) -> np.ndarray:
        """q (N, 2), rad, from the joint position sensors."""
        return self._sensordata[:, self._s_q : self._s_q + 2].copy()

    def joint_velocities(self) -> np.ndarray:
        """q̇ (N, 2), rad/s, from the joint velocity sensors."""
        return self._sensordata[:, self._s_qdot : self._s_qdot + 2].copy()

    def tip_position(self) -> np.ndarray:
        """x (N, 2) of the end effector, m."""
        return self._sensordata[:, self._s_tip_pos : self._s_tip_pos + 2].copy()

    def tip_velocity(self) -> np.ndarray:
        """ẋ (N, 2) of the end effector, m/s."""
        return self._sensordata[:, self._s_tip_vel : self._s_tip_vel + 2].copy()

    def penetration(self) -> np.ndarray:
        """d (N,), m: how far the tip lies beyond the wall plane along its normal (< 0 in front)."""
        return self._sensordata[:, self._s_depth].copy()

    def wall_force(self) -> np.ndarray:
        """Force (N, 2), N, that the end effector exerts on the wall: ke d⁺ along the wall normal.

        This is MuJoCo's own wall force (the actuator's clamped affine bias −ke d, read here from
        its length at the current state rather than from ``actuator_force``, which only the
        acceleration stage computes).  Zero before contact and never pulling.
        """
        depth = self._sensordata[:, self._s_depth]
        return (self.wall_stiffness * np.maximum(depth, 0.0))[:, None] * self.wall_normal

    def measure(self) -> Measurement:
        """Everything the environment senses at the current state, as one :class:`Measurement`."""
        return Measurement(*_measure(self._sensordata, self._sensor_addresses, self.wall_stiffness, self.wall_normal))

    @property
    def sensordata(self) -> np.ndarray:
        """MuJoCo's sensor rows (N, nsensordata), live and read-only; read by kernels with :func:`sensors_at`."""
        return self._sensordata

    @property
    def sensor_addresses(self) -> np.ndarray:
        """Addresses in a sensor row of q, q̇, the tip position, its velocity and the penetration."""
        return self._sensor_addresses

    @property
    def sparse_mass(self) -> np.ndarray:
        """MuJoCo's sparse inertia rows (N, nM), live and read-only; read with :func:`mass_at`."""
        return self._sparse_mass

    @property
    def mass_index(self) -> np.ndarray:
        """Index map of the dense 2×2 inertia (row-major) into a sparse row."""
        return self._mass_index

    @property
    def bias(self) -> np.ndarray:
        """MuJoCo's C q̇ + G rows (N, 2), live and read-only."""
        return self._qfrc_bias

    def mass_matrix(self) -> np.ndarray:
        """Joint-space inertia M(q) (N, 2, 2), kg m², MuJoCo's (current at the new state)."""
        return self._sparse_mass[:, self._mass_index].reshape(self.num_sims, 2, 2)

    def bias_torques(self) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) (N, 2), N m: Coriolis, centrifugal and gravity torques (MuJoCo's)."""
        return self._qfrc_bias.copy()

    def jacobian(self, q: np.ndarray | None = None) -> np.ndarray:
        """Tip Jacobian J (N, 2, 2), m/rad, closed form at the current q (or at ``q``)."""
        return jacobian(self.joint_positions() if q is None else q, self.link_lengths)

    def jacobian_dot_qdot(self, q: np.ndarray | None = None, qdot: np.ndarray | None = None) -> np.ndarray:
        """J̇ q̇ (N, 2), m/s², closed form at the current state (or at ``q``, ``qdot``)."""
        q = self.joint_positions() if q is None else q
        qdot = self.joint_velocities() if qdot is None else qdot
        return jacobian_dot_qdot(q, qdot, self.link_lengths)

    def dynamics(self) -> Dynamics:
        """M, bias, J and J̇ q̇ at the current state."""
        jac, jdq = arm_jacobians(self.joint_positions(), self.joint_velocities(), *self.link_lengths)
        return Dynamics(self.mass_matrix(), self._qfrc_bias.copy(), jac, jdq)

    # --- one simulation as plain MuJoCo objects (rendering, debugging) -------------------------
    def mj_model(self, sim: int = 0, model: mujoco.MjModel | None = None) -> mujoco.MjModel:
        """Simulation ``sim``'s model with its own wall, for rendering or any mj_ function."""
        return self.batch.get_model(sim, model)

    def mj_data(
        self, sim: int = 0, data: mujoco.MjData | None = None, model: mujoco.MjModel | None = None
    ) -> mujoco.MjData:
        """Simulation ``sim``'s state as an MjData, its derived fields computed (mj_forward)."""
        data = self.batch.get_data(sim, data)
        mujoco.mj_forward(self.mj_model(sim) if model is None else model, data)
        return data
