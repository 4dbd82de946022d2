"""The told family: an approach-and-brake torque law told the episode, the ceiling's second kind of warm start.

The law knows what no evaluated controller does: the wall's place, normal and stiffness, the target force and
its profile, the true state (joint angles and rates, the tip's position and velocity, the true wall force) and
the drawn arm (the plant's own inertia and bias torques, its friction and torque constant).  Per control step
it asks the tip for an acceleration in the wall's frame and turns it into motor torques by the plant's inverse
dynamics (:func:`told_torques`):

- along the normal, a velocity loop (gain ``k_v``, 1/s) on a braking curve towards the penetration that holds
  the desired force, s* = fd / Ke (the target before contact is sensed): the desired normal speed is
  min(``v_approach``, sqrt(2 ``a_brake`` |e|), ``k_lin`` |e|) towards it, e the distance left from the state
  ``lead`` s ahead (the torque rate limit makes the brake lag), plus the target's own rate (ḟd / Ke);
- along the wall, the tip moves to ``tangent_offset`` m from its start's tangential place and stays there (the
  headline scores the normal force alone);
- the commanded joint rates are scaled down to ``speed_share`` of the rated speed;
- the wall's reaction (Jᵀ f), gravity, Coriolis, friction and the torque constant are compensated exactly.

Its parameters are searched per episode by CMA-ES (:func:`search_told`, the ``cma`` package, seeded: one run,
one result) on the benchmark's headline of the closed-loop run.  The run goes through the env's actuator stage
like any policy's (the torque and rate clamps, the rated speed's stop): its realized motor torques, replayed
open loop, reproduce its episode exactly, and are the refinement's warm start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cma
import numpy as np

from rcforce_gym import kinematics, physics
from rcforce_gym._jit import jit
from rcforce_gym.ceiling.replay import EpisodeReplay, Rollouts
from rcforce_gym.ceiling.search import knot_basis, knot_steps
from rcforce_gym.core import ContactForceCore
from rcforce_gym.measurement.metrics import touch_index

#: the law's parameters: name, low, high, whether searched on a log scale, and the unit
PARAMETERS = (
    ("v_approach", 0.5, 5.0, False, "m/s"),
    ("a_brake", 2.0, 200.0, True, "m/s^2"),
    ("k_lin", 5.0, 400.0, True, "1/s"),
    ("k_v", 10.0, 2000.0, True, "1/s"),
    ("lead", 0.0, 0.06, False, "s"),
    ("tangent_offset", -0.4, 0.4, False, "m"),
    ("speed_share", 0.6, 1.0, False, ""),
    ("k_t", 1.0, 800.0, True, "1/s"),
)
NAMES = tuple(p[0] for p in PARAMETERS)
#: where CMA-ES starts (in the parameters' units): a brisk approach, a firm brake
START = {"v_approach": 2.0, "a_brake": 20.0, "k_lin": 40.0, "k_v": 80.0, "lead": 0.01, "tangent_offset": 0.0,
         "speed_share": 0.8, "k_t": 40.0}  # fmt: skip
#: CMA-ES's initial step on the unit cube the parameters are mapped to, its population, and its seed
SIGMA0 = 0.25
POPULATION = 8
#: the told search's budget (closed-loop runs per episode) and the closed-loop refinement's
BUDGET = 2400
REFINE_BUDGET = 600
#: the search's runs: the impact's share of the episode (s after the start's contact), and how many of the
#: best it met run whole
PREFIX_AFTER_CONTACT = 0.5
#: where the start never touches the wall: when a search's runs are taken to touch it (s)
CONTACT_GUESS = 0.2
FINALISTS = 8
#: independent searches per episode, stepped together (the best of all kept: one CMA-ES alone ends in a local
#: optimum now and then)
RESTARTS = 2
#: the closed-loop refinement's knots (s, about the told law's own contact), CMA-ES's first step on them (m/s)
#: and its population
REFINE_OFFSETS = (-0.12, -0.08, -0.05, -0.03, -0.015, 0.0, 0.015, 0.03, 0.05, 0.075, 0.1, 0.14, 0.2, 0.3)
REFINE_SIGMA = 0.1
REFINE_POPULATION = 12
SEED = 20_240_601
#: the tangential loop: the speed along the wall towards its place (1/s times the distance, at most m/s)
TANGENT_GAIN = 10.0
TANGENT_SPEED = 0.5


def to_parameters(unit: np.ndarray) -> np.ndarray:
    """(K, P) parameters in their units from points of the unit cube (K, P) (log scale where :data:`PARAMETERS`
    says so)."""
    unit = np.clip(np.atleast_2d(np.asarray(unit, dtype=float)), 0.0, 1.0)
    out = np.empty_like(unit)
    for j, (_, lo, hi, log, _) in enumerate(PARAMETERS):
        out[:, j] = lo * (hi / lo) ** unit[:, j] if log else lo + (hi - lo) * unit[:, j]
    return out


def to_unit(params: np.ndarray) -> np.ndarray:
    """The inverse of :func:`to_parameters`."""
    params = np.atleast_2d(np.asarray(params, dtype=float))
    out = np.empty_like(params)
    for j, (_, lo, hi, log, _) in enumerate(PARAMETERS):
        out[:, j] = np.log(params[:, j] / lo) / np.log(hi / lo) if log else (params[:, j] - lo) / (hi - lo)
    return np.clip(out, 0.0, 1.0)


@jit
def told_torques(theta, u_ref, sensordata, adr, sparse_mass, mass_index, bias, l1, l2, wall_point, normal, stiffness,
                 force_target, time, touch, task, coulomb, coulomb_velocity, viscous, torque_constant, rated_speed,
                 offset, out):  # fmt: skip
    """The told law's motor torque commands ``out`` (K, 2), N m, for K copies of an episode, each with its own
    parameters ``theta`` (K, P: :data:`PARAMETERS`' order), tangential place ``u_ref`` (K,) m and offsets of
    its desired normal and tangential speeds at this step ``offset`` (K, 2) m/s, from the
    plant's true state (MuJoCo's sensor rows, sparse inertia and bias rows, link lengths l1, l2 m), the wall
    (a point, its unit normal, its stiffness N/m), the target force N, the control time s, the time the tip
    touched the wall (K,) s (< 0 before; set here at the touch: the true force's first step above 0) and the
    task's parameters (its force profile the headline scores from the touch on), and the drives (friction N m,
    rad/s, N m s/rad, the torque constant's fraction, the rated speed rad/s)."""
    for i in range(out.shape[0]):
        v_app, a_brake, k_lin, k_v = theta[i, 0], theta[i, 1], theta[i, 2], theta[i, 3]
        lead, share = theta[i, 4], theta[i, 6]
        q1, q2, qd1, qd2, px, py, vx, vy, f0, f1 = physics.sensors_at(sensordata[i], adr, stiffness[i], normal[i])
        n0, n1 = normal[i, 0], normal[i, 1]
        t0, t1 = -n1, n0
        dx, dy = px - wall_point[i, 0], py - wall_point[i, 1]
        s, sd = dx * n0 + dy * n1, vx * n0 + vy * n1
        u, ud = dx * t0 + dy * t1, vx * t0 + vy * t1
        ke = stiffness[i]
        if touch[i] < 0.0 and f0 * n0 + f1 * n1 > 0.0:  # the touch: the headline's clock starts
            touch[i] = time[i]
        ft, fd, fd_rate, fd_accel = force_target[i], force_target[i], 0.0, 0.0
        if touch[i] >= 0.0:  # the profile the headline scores: ft (1 + r sin(wf (t - t_touch)))
            wf, phase = 2.0 * math.pi * task[i, 3], 2.0 * math.pi * task[i, 3] * (time[i] - touch[i])
            fd = ft * (1.0 + task[i, 2] * math.sin(phase))
            fd_rate = ft * task[i, 2] * wf * math.cos(phase)
            fd_accel = -wf * wf * (fd - ft)
        s_star, sd_star = fd / ke, fd_rate / ke
        e = s_star - (s + lead * (sd - sd_star))
        v_n = sd_star + math.copysign(min(v_app, math.sqrt(2.0 * a_brake * abs(e)), k_lin * abs(e)), e)
        eu = u_ref[i] - u
        v_t = math.copysign(min(TANGENT_SPEED, TANGENT_GAIN * abs(eu)), eu)
        v_n, v_t = v_n + offset[i, 0], v_t + offset[i, 1]
        j00, j01, j10, j11, jd0, jd1 = kinematics.tip_jacobian_at(q1, q2, qd1, qd2, l1, l2)
        # the tip's speed per joint rate, along the normal and along the wall
        an0, an1, at0, at1 = n0 * j00 + n1 * j10, n0 * j01 + n1 * j11, t0 * j00 + t1 * j10, t0 * j01 + t1 * j11
        top = share * min(rated_speed[i, 0], rated_speed[i, 1])
        w0, w1 = _line_in_box(an0, an1, at0, at1, v_n, v_t, -top, top, -top, top)
        v_n, v_t = an0 * w0 + an1 * w1, at0 * w0 + at1 * w1  # within the joints' rated speed
        a_n = fd_accel / ke + k_v * (v_n - sd)
        a_t = theta[i, 7] * (v_t - ud)
        ax, ay = a_n * n0 + a_t * t0 - jd0, a_n * n1 + a_t * t1 - jd1
        det = j00 * j11 - j01 * j10
        qdd0, qdd1 = (j11 * ax - j01 * ay) / det, (j00 * ay - j10 * ax) / det
        m00, m01, m11 = physics.mass_at(sparse_mass[i], mass_index)
        # the plant's inverse dynamics: M q̈ + bias + Jᵀ f (the wall pushes back with −f), then the drives'
        # friction and torque constant; the actuator stage clamps each joint's command
        tau0 = m00 * qdd0 + m01 * qdd1 + bias[i, 0] + j00 * f0 + j10 * f1
        tau1 = m01 * qdd0 + m11 * qdd1 + bias[i, 1] + j01 * f0 + j11 * f1
        friction0 = coulomb[i, 0] * math.tanh(qd1 / coulomb_velocity[i, 0]) + viscous[i, 0] * qd1
        friction1 = coulomb[i, 1] * math.tanh(qd2 / coulomb_velocity[i, 1]) + viscous[i, 1] * qd2
        out[i, 0] = (tau0 + friction0) / torque_constant[i]
        out[i, 1] = (tau1 + friction1) / torque_constant[i]


@jit
def _line_in_box(a0, a1, b0, b1, y, z, lo0, hi0, lo1, hi1):
    """The point x of the box [lo0, hi0] × [lo1, hi1] with a·x = ``y`` and b·x nearest ``z``, a = (a0, a1) and
    b = (b0, b1) independent: the exact solution where it lies in the box; else on the line a·x = y, as near
    b·x = z as the box allows; where the line misses the box, its corner that brings a·x nearest ``y``."""
    det = a0 * b1 - a1 * b0
    x0, x1 = (b1 * y - a1 * z) / det, (a0 * z - b0 * y) / det
    if lo0 <= x0 <= hi0 and lo1 <= x1 <= hi1:
        return x0, x1
    norm = a0 * a0 + a1 * a1
    p0, p1, d0, d1 = a0 * y / norm, a1 * y / norm, -a1, a0  # the line: p + lam d
    lam_lo, lam_hi = -math.inf, math.inf
    for p, d, lo, hi in ((p0, d0, lo0, hi0), (p1, d1, lo1, hi1)):
        if d != 0.0:
            e0, e1 = (lo - p) / d, (hi - p) / d
            lam_lo, lam_hi = max(lam_lo, min(e0, e1)), min(lam_hi, max(e0, e1))
        elif not lo <= p <= hi:
            lam_lo, lam_hi = 1.0, 0.0
    if lam_lo > lam_hi:  # the corner of the largest a·x, or of the smallest
        up = y > a0 * 0.5 * (lo0 + hi0) + a1 * 0.5 * (lo1 + hi1)
        return (hi0 if (a0 > 0.0) == up else lo0), (hi1 if (a1 > 0.0) == up else lo1)
    slope = b0 * d0 + b1 * d1
    lam = (z - (b0 * p0 + b1 * p1)) / slope if slope != 0.0 else 0.5 * (lam_lo + lam_hi)
    lam = min(max(lam, lam_lo), lam_hi)
    return p0 + lam * d0, p1 + lam * d1


class ToldLaw:
    """The told law on a replay's core, K copies with their own parameters (K, P) in :data:`PARAMETERS`' units and,
    optionally, offsets of their desired normal and tangential speeds per control step (K, T, 2) m/s (the
    closed-loop refinement's correction, :func:`refine_told`): a closed-loop law for
    :meth:`rcforce_gym.ceiling.replay.EpisodeReplay.run_law`."""

    def __init__(self, params: np.ndarray, offsets: np.ndarray | None = None):
        self.params = np.ascontiguousarray(np.atleast_2d(np.asarray(params, dtype=float)))
        if self.params.shape[1] != len(PARAMETERS) or not np.isfinite(self.params).all():
            raise ValueError(f"params must be finite, shape (K, {len(PARAMETERS)}); got {self.params.shape}")
        k = len(self.params)
        self.offsets = None if offsets is None else np.asarray(offsets, dtype=float)
        if self.offsets is not None and (self.offsets.ndim != 3 or self.offsets.shape[0] != k
                                         or self.offsets.shape[2] != 2 or not np.isfinite(self.offsets).all()):  # fmt: skip
            raise ValueError(f"offsets must be finite, shape ({k}, T, 2) m/s; got {self.offsets.shape}")

    def start(self, core: ContactForceCore) -> None:
        """At the reset: the tangential place each copy moves to (its start's plus its offset)."""
        p = core.physics
        tip = p.tip_position()
        self._u_ref = np.ascontiguousarray(np.einsum("kj,kj->k", tip - p.wall_point, core.tangent) + self.params[:, 5])
        self._out = np.zeros((core.num_envs, 2))
        self._none = np.zeros((core.num_envs, 2))
        self._touch = np.full(core.num_envs, -1.0)
        # the episode's constants, as the kernel takes them
        e = core.ep
        self._episode = tuple(np.ascontiguousarray(a, dtype=float) for a in (
            core.params["force_target"], e["task"], e["coulomb"], e["coulomb_velocity"], e["viscous"],
            e["torque_constant"], e["rated_speed"]))  # fmt: skip

    def __call__(self, core: ContactForceCore, step: int) -> np.ndarray:
        """The motor torque commands (K, 2) N m at the core's current state, before control step ``step``."""
        p = core.physics
        offset = self._none
        if self.offsets is not None and step < self.offsets.shape[1]:
            offset = np.ascontiguousarray(self.offsets[:, step])
        target, task, coulomb, coulomb_velocity, viscous, torque_constant, rated_speed = self._episode
        told_torques(self.params, self._u_ref, p.sensordata, p.sensor_addresses, p.sparse_mass, p.mass_index, p.bias,
                     *p.link_lengths, p.wall_point, p.wall_normal, p.wall_stiffness, target,
                     np.ascontiguousarray(core.now["time"]), self._touch, task, coulomb, coulomb_velocity, viscous,
                     torque_constant, rated_speed, offset, self._out)  # fmt: skip
        return self._out


@dataclass
class ToldResult:
    """The told family's best on one episode: its parameters (in their units), its headline (N), its closed-loop
    run's realized motor torques (T, 2) N m and metrics, how many closed-loop runs the search took, and the best
    headline after each CMA-ES generation."""

    params: np.ndarray
    headline: float
    torques: np.ndarray
    metrics: dict
    runs: int
    history: list[float] = field(default_factory=list)


def run_told(replay: EpisodeReplay, params: np.ndarray, steps: int | None = None) -> Rollouts:
    """The told law closed loop on K copies of ``replay``'s episode, one per row of ``params`` (K, P) (its first
    ``steps`` control steps; default all)."""
    return replay.run_law(ToldLaw, params, steps)


def search_told(replay: EpisodeReplay, budget: int, seed: int = SEED, population: int = POPULATION,
                restarts: int = RESTARTS) -> ToldResult:  # fmt: skip
    """CMA-ES on the told law's parameters (the unit cube, :func:`to_parameters`) from :data:`START`, at most
    ``budget`` closed-loop runs of the episode; ``restarts`` independent searches (seeds ``seed``, ``seed`` + 1,
    ...) step together, one batch of the episode's copies per generation; seeded, so one run gives one result.

    A search scores a run of the episode's first :data:`PREFIX_AFTER_CONTACT` s after the start's contact (or
    after :data:`CONTACT_GUESS` where the start never touches): the impact, where the headline's error is
    (:meth:`EpisodeReplay.prefix_headlines`: the rest counted at zero error, a run that terminates scored
    exactly); the :data:`FINALISTS` best of each search run the whole episode, and the lowest benchmark
    headline among them all is the result."""
    least = restarts * (population + FINALISTS) + 1
    if int(budget) < least:
        raise ValueError(f"budget must be at least {least} (restarts x (population + finalists) + 1), got {budget}")
    x0 = to_unit(np.array([[START[n] for n in NAMES]]))[0]
    prefix = _prefix(replay, contact_step_of_run(replay, run_told(replay, to_parameters(x0))))
    options = {"bounds": [0.0, 1.0], "popsize": population, "verbose": -9, "tolfun": 1e-7, "tolx": 1e-6}
    searches = [cma.CMAEvolutionStrategy(x0, SIGMA0, {**options, "seed": int(seed) + j}) for j in range(restarts)]
    seen: list[list[tuple[float, np.ndarray]]] = [[] for _ in searches]
    runs, history, left = 1, [], int(budget) - 1 - restarts * FINALISTS
    while True:
        live = [j for j, es in enumerate(searches) if not es.stop()]
        if not live or runs - 1 + population * len(live) > left:
            break
        asked = {j: searches[j].ask() for j in live}
        xs = np.array([x for j in live for x in asked[j]])
        heads = replay.prefix_headlines(run_told(replay, to_parameters(xs), steps=prefix))
        runs += len(xs)
        for n, j in enumerate(live):
            mine = heads[n * population : (n + 1) * population]
            searches[j].tell(asked[j], [float(h) for h in mine])
            seen[j] = sorted([*seen[j], *zip(mine.tolist(), asked[j])], key=lambda e: e[0])[:FINALISTS]
        history.append(min(e[0][0] for e in seen if e))
    params = to_parameters(np.array([x0, *(np.asarray(x) for best in seen for _, x in best)]))
    full = run_told(replay, params)
    runs += len(params)
    heads = replay.headlines(full)
    k = int(np.argmin(heads))
    return ToldResult(params[k], float(heads[k]), replay.realized(full, k), replay.metrics(full, k), runs, history)


def _prefix(replay: EpisodeReplay, touch: int | None) -> int:
    """The control steps a search's run takes: :data:`PREFIX_AFTER_CONTACT` s past the contact step ``touch`` (past
    :data:`CONTACT_GUESS` without one), at most the episode."""
    touch = round(CONTACT_GUESS / replay.period) if touch is None else touch
    return min(replay.steps, touch + round(PREFIX_AFTER_CONTACT / replay.period))


def contact_step_of_run(replay: EpisodeReplay, run: Rollouts, k: int = 0) -> int | None:
    """The control step (0: the first) at which run ``k`` first touches the wall (the benchmark's touch:
    :func:`rcforce_gym.measurement.metrics.touch_index`), or None."""
    return touch_index(run.data[k, 1 : run.length[k], replay.force_columns] @ replay.normal)


def refine_told(replay: EpisodeReplay, told: ToldResult, budget: int, seed: int = SEED) -> ToldResult:
    """The told law's best, refined closed loop: CMA-ES on offsets of its desired normal and tangential speeds,
    piecewise linear on knots at :data:`REFINE_OFFSETS` about its own contact (:func:`~.search.knot_steps`: an
    early contact keeps every knot), its parameters kept; the law's feedback holds the force after whatever the
    offsets change at the impact.  Scored as :func:`search_told` scores (a prefix, then the finalists whole, the
    unrefined law among them), at most ``budget`` runs."""
    touch = contact_step_of_run(replay, replay.run(told.torques[None]))
    c = replay.steps // 2 if touch is None else touch
    knots = knot_steps(replay.steps, [c * replay.period + o for o in REFINE_OFFSETS], replay.period)
    basis = knot_basis(replay.steps, knots)
    m = basis.shape[1]
    prefix = _prefix(replay, touch)

    def law(rows: np.ndarray) -> ToldLaw:
        offsets = np.einsum("tm,kmj->ktj", basis, rows.reshape(len(rows), m, 2))
        return ToldLaw(np.repeat(told.params[None], len(rows), axis=0), offsets)

    es = cma.CMAEvolutionStrategy(np.zeros(2 * m), REFINE_SIGMA, {"popsize": REFINE_POPULATION, "seed": int(seed),
                                                                 "verbose": -9})  # fmt: skip
    seen: list[tuple[float, np.ndarray]] = []
    runs, history = 1, []
    while runs + REFINE_POPULATION + FINALISTS <= budget and not es.stop():
        xs = np.array(es.ask())
        heads = replay.prefix_headlines(replay.run_law(law, xs, prefix))
        runs += len(xs)
        es.tell(list(xs), [float(h) for h in heads])
        seen = sorted([*seen, *zip(heads.tolist(), xs)], key=lambda e: e[0])[:FINALISTS]
        history.append(seen[0][0])
    rows = np.array([np.zeros(2 * m), *(x for _, x in seen)])  # the unrefined law among the finalists
    full = replay.run_law(law, rows)
    heads = replay.headlines(full)
    k = int(np.argmin(heads))
    if heads[k] >= told.headline:
        return told
    return ToldResult(told.params, float(heads[k]), replay.realized(full, k), replay.metrics(full, k),
                      runs + len(rows), history)  # fmt: skip
