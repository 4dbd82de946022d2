"""The compiled per-control-step kernels of the core.

Each control step runs four kernels (:mod:`._jit`), each a loop over the N envs that calls the
stage modules' per-env helpers (:mod:`.actions`, :mod:`.control`, :mod:`.physics`, :mod:`.sensor`,
:mod:`.tasks`, :mod:`.reward`): :func:`begin` maps the action once per step, :func:`controller`
(force law, servo, torque limit) runs before MuJoCo's step, :func:`observer` (sensor, contact,
references, observation, reward, episode end) after it, and :func:`end` sums the step's results.
The state they work on lives in structured arrays, one record per env (:mod:`.kernel_records`: ``now``,
``ep`` and a per-step scratch record).  A kernel writes an env's record only while that env runs, so an
env that has stopped keeps its last observation.  The kernels read named switches
(:class:`rcforce_gym.kernel_records.Dispatch`), never a mode's name.
"""

from __future__ import annotations

import numpy as np

from . import (
    actions,
    actuator,
    arm_model,
    control,
    identification,
    kernel_records,
    kinematics,
    law_bases,
    physics,
    reward,
    sensor,
    tasks,
)
from ._jit import jit, stage
from .observation import (
    OBS_CONTACT,
    OBS_EF,
    OBS_F,
    OBS_F_DES,
    OBS_F_DOT_DES,
    OBS_INT_EF,
    OBS_Q,
    OBS_Q_DOT,
    OBS_X,
    OBS_X_DDOT_DES,
    OBS_X_DES,
    OBS_X_DOT,
    OBS_X_DOT_DES,
)

#: Joint rate (rad/s) above which the simulation counts as unstable and the episode ends.
MAX_JOINT_RATE = 200.0


@jit
def begin(step, stepping, needs_reset, action, d, ep, residual_scale, torque_scale, ka, kv, kp):
    """Per env that steps: the action clipped into [−1, 1] (and flagged) and mapped to its command
    (:mod:`rcforce_gym.actions`, switched by the :class:`Dispatch` ``d``): v or its correction
    (residual, N), the law's gains (gains, into ``ep``) or joint torques or their correction (torque,
    N m).  A correction of a law is scaled by contact, so :func:`controller` applies its scale.
    Returns the number of stepping envs that must be reset first; where there are any, it changes
    nothing."""
    n = step.shape[0]
    waiting = 0
    for i in range(n):
        if stepping[i] and needs_reset[i]:
            waiting += 1
    if waiting:
        return waiting
    a = np.empty(3)
    for i in range(n):
        r = step[i]
        r.active = stepping[i]
        if not stepping[i]:
            continue
        clipped = False
        for k in range(action.shape[1]):
            a[k] = action[i, k]
            if a[k] > 1.0 or a[k] < -1.0:
                clipped = True
                a[k] = min(max(a[k], -1.0), 1.0)
        r.clipped_action = clipped
        for k in range(action.shape[1]):  # what the drive observation reports as the last action
            ep[i].last_action[k] = a[k]
        if d.action_sets_v:
            for k in range(2):
                if d.v_full_range:
                    r.v[k] = actions.action_to_v_at(a[k])
                elif d.v_corrects_law:  # scaled with σ in controller
                    r.v[k] = a[k]
                else:
                    r.v[k] = residual_scale * a[k]
        elif d.action_sets_gains:
            e = ep[i]
            if d.gains_by_poles and d.margin:
                e.gains[0], e.gains[1], e.gains[2] = actions.margin_pole_gains_at(
                    a[0], a[1], a[2], e.stiffness_estimate, ka, kv, kp, e.wf_top
                )
            elif d.gains_by_poles:
                e.gains[0], e.gains[1], e.gains[2] = actions.pole_gains_at(
                    a[0], a[1], a[2], e.stiffness_estimate, ka, kv, kp
                )
            elif d.rated_gains:
                for k in range(3):
                    e.gains[k] = actions.rated_gain_at(k, a[k])
            else:
                for k in range(3):
                    e.gains[k] = actions.gain_at(k, a[k])
        elif d.action_sets_torque:
            for k in range(2):
                r.torque_command[k] = torque_scale * a[k]
    return 0


@jit
def end(step, termination_penalty, needs_reset, force_steps):
    """The step's results per env, into ``step``: terminated (unstable, unsafe or past the rated speed), truncated (and not
    terminated), the reward terms (the mean of each term over the control steps executed, and the
    termination penalty; with ``force_steps`` > 0, ``reward_mode="headline"``, the force term's sum over the
    frame skip's ``force_steps`` steps, so that the episode's return sums every control step's alike) and the
    reward, their sum."""
    for i in range(step.shape[0]):
        r = step[i]
        r.terminated = r.unstable or r.unsafe or r.overspeed
        r.truncated = r.truncated and not r.terminated
        count = max(r.count, 1)
        for j in range(3):
            r.reward_terms[j] = r.terms[j] / count
        if force_steps > 0:
            r.reward_terms[0] = r.terms[0] / force_steps
        r.reward_terms[3] = -termination_penalty if r.terminated else 0.0
        r.reward = r.reward_terms[0] + r.reward_terms[1] + r.reward_terms[2] + r.reward_terms[3]
        if r.terminated or r.truncated:
            needs_reset[i] = True


@jit
def controller(
    d, residual_scale, contact_scale, now, ep, step, sparse_mass, mass_index, bias, l1, l2, ka, kv, kp, arm, period
):
    """Before MuJoCo's step: each active env's force law, servo and torque limit (switched by ``d``).

    v is the residual's command; or, where the law runs, the reaction-compensation law of the
    paper's gains or the episode's (``ep.gains``), to which a residual correction adds its action
    times a scale that grows from ``residual_scale`` to ``contact_scale`` with each direction's
    contact switch σ; or 0.  The servo turns v into torques (unless the action is raw torques), a
    torque action adds to them, and the env's torque limit clips them.  Writes ``step.torque``
    (N m), ``step.clipped`` and ``step.ok`` (False for a non-finite torque, which is then zeroed:
    that env ends unstable).

    With a rated actuator (``d.rated``) the servo's inverse dynamics is the nominal arm's (``arm``: m1,
    c1, I1, m2, c2, I2 and g of :func:`rcforce_gym.arm_model.arm_dynamics_at`), not the plant's, and the
    actuator stage (:mod:`rcforce_gym.actuator`) limits the torque and its rate per joint and writes the
    torque the joints apply (``step.applied``: the drive's torque constant, friction); else the joints
    apply ``step.torque``.  With ``d.governed`` (``rated_authority``) v and a torque correction keep the
    fraction :func:`_rated_authority` of themselves (``period``: the control period, s).
    """
    active = 0
    for i in range(now.shape[0]):
        r = step[i]
        if not r.active:
            continue
        active += 1
        x, e = now[i], ep[i]
        base_clipped = False
        if d.law_runs:
            # the reaction-compensation law, from the observation the agent receives (float32)
            o = x.obs
            if d.law_gains_of_episode:
                kfp, kfv, kfi = e.gains[0], e.gains[1], e.gains[2]
            else:
                kfp, kfv, kfi = control.PAPER_KFP, control.PAPER_KFV, control.PAPER_KFI
            int0, int1 = float(o[OBS_INT_EF]), float(o[OBS_INT_EF + 1])
            if d.bumpless:  # the integral term is Σ kfi ef T: a change of kfi moves v continuously
                int0, int1, kfi = x.law_integral[0], x.law_integral[1], 1.0
            v0, v1 = control.reaction_compensation_at(
                float(o[OBS_EF]),
                float(o[OBS_EF + 1]),
                int0,
                int1,
                float(o[OBS_F_DOT_DES]),
                float(o[OBS_F_DOT_DES + 1]),
                float(o[OBS_X_DOT]),
                float(o[OBS_X_DOT + 1]),
                float(o[OBS_F]),
                float(o[OBS_F + 1]),
                kfp,
                kfv,
                kfi,
                e.stiffness_estimate,
            )
            if d.v_corrects_law:  # the residual's correction on the law, scaled up along loaded directions (σ)
                s0 = residual_scale + control.contact_switch_at(float(o[OBS_F])) * (contact_scale - residual_scale)
                s1 = residual_scale + control.contact_switch_at(float(o[OBS_F + 1])) * (contact_scale - residual_scale)
                r.v_law[0], r.v_law[1] = v0 + s0 * r.v[0], v1 + s1 * r.v[1]
            else:
                r.v_law[0], r.v_law[1] = v0, v1
        elif d.hybrid_base or d.impedance_base:  # a classic baseline's law, as it sends v, every control period
            base_clipped = law_bases.classic_base_at(x, e, r, d.hybrid_base, ka, kv, kp)
        else:
            r.v_law[0], r.v_law[1] = r.v[0], r.v[1]  # the residual's v, or 0 in torque mode
        t0 = t1 = 0.0
        authority = 1.0
        if d.servo_runs:
            u0, u1 = control.commanded_acceleration_at(
                x.position, x.velocity, x.xd, x.xd_dot, x.xd_ddot, r.v_law, ka, kv, kp
            )
            if d.rated:  # the servo knows the nominal arm only
                m00, m01, m11, b0, b1 = arm_model.arm_dynamics_at(
                    x.q[0], x.q[1], x.qdot[0], x.qdot[1], arm[0], arm[1], arm[2], arm[3], arm[4], arm[5], l1, arm[6]
                )
            else:  # the plant's own M and bias, which are the nominal arm's
                m00, m01, m11 = physics.mass_at(sparse_mass[i], mass_index)
                b0, b1 = bias[i, 0], bias[i, 1]
            j00, j01, j10, j11, jd0, jd1 = kinematics.tip_jacobian_at(x.q[0], x.q[1], x.qdot[0], x.qdot[1], l1, l2)
            t0, t1 = control.servo_at(
                m00, m01, m11, b0, b1, j00, j01, j10, j11, jd0, jd1, u0, u1, x.sensed[0], x.sensed[1]
            )
            if d.governed:  # rated_authority: the action keeps what the drive can take back in time
                authority = _rated_authority(x, e, r, m00, m01, m11, b0, b1, j00, j01, j10, j11, t0, t1, ka, period)
                if authority < 1.0:
                    r.v_law[0], r.v_law[1] = authority * r.v_law[0], authority * r.v_law[1]
                    u0, u1 = control.commanded_acceleration_at(
                        x.position, x.velocity, x.xd, x.xd_dot, x.xd_ddot, r.v_law, ka, kv, kp
                    )
                    t0, t1 = control.servo_at(
                        m00, m01, m11, b0, b1, j00, j01, j10, j11, jd0, jd1, u0, u1, x.sensed[0], x.sensed[1]
                    )
            if d.hybrid_base or d.impedance_base:  # the correction: from the sensed contact on, within the rated speed
                g = law_bases.correction_authority_at(
                    x, e, r, m00, m01, m11, b0, b1, j00, j01, j10, j11, t0, t1, period
                )
                t0 += g * r.torque_command[0]
                t1 += g * r.torque_command[1]
        if d.action_sets_torque and not (d.hybrid_base or d.impedance_base):
            t0 += authority * r.torque_command[0]
            t1 += authority * r.torque_command[1]
        r.ok = abs(t0) < np.inf and abs(t1) < np.inf
        if d.rated and r.ok:
            m0 = actuator.motor_torque_at(t0, e.motor[0], e.joint_limit[0], e.rate_step)
            m1 = actuator.motor_torque_at(t1, e.motor[1], e.joint_limit[1], e.rate_step)
            r.clipped = r.clipped_action or base_clipped or m0 != t0 or m1 != t1
            e.motor[0], e.motor[1] = m0, m1
            r.torque[0], r.torque[1] = m0, m1
            for k in range(2):
                r.applied[k] = actuator.joint_torque_at(
                    r.torque[k], x.qdot[k], e.torque_constant, e.coulomb[k], e.coulomb_velocity[k], e.viscous[k]
                )
        else:
            limit = e.torque_limit
            r.clipped = r.clipped_action or base_clipped or abs(t0) > limit or abs(t1) > limit
            if r.ok:
                r.torque[0], r.torque[1] = min(max(t0, -limit), limit), min(max(t1, -limit), limit)
            else:
                r.torque[0] = r.torque[1] = 0.0
            r.applied[0], r.applied[1] = r.torque[0], r.torque[1]
    return active


@stage
def _rated_authority(x, e, r, m00, m01, m11, b0, b1, j00, j01, j10, j11, t0, t1, ka, period):
    """The fraction of v (``r.v_law``) and of the torque correction (``r.torque_command``) that the action keeps
    on rated drives (:func:`rcforce_gym.actions.rated_authority_at`), at the observed joint speeds: the torques
    it adds are the servo's share of v (M J⁻¹ Ka⁻¹ v, the servo's own inverse) and the correction, on the
    servo's own torques (t0, t1, N m, the servo's with v, less v's share), whose acceleration is
    M⁻¹ (τ − b − Jᵀ f) on the servo's model (bias b0, b1 N m, the sensed force)."""
    tv0, tv1 = control.servo_at(m00, m01, m11, 0.0, 0.0, j00, j01, j10, j11, 0.0, 0.0, r.v_law[0] / ka,
                                r.v_law[1] / ka, 0.0, 0.0)  # fmt: skip
    s0, s1 = t0 - tv0, t1 - tv1
    h0 = s0 - b0 - (j00 * x.sensed[0] + j10 * x.sensed[1])
    h1 = s1 - b1 - (j01 * x.sensed[0] + j11 * x.sensed[1])
    det = m00 * m11 - m01 * m01
    o = x.obs
    return actions.rated_authority_at((float(o[OBS_Q_DOT]), float(o[OBS_Q_DOT + 1])), (m00, m01, m11),
                                      ((m11 * h0 - m01 * h1) / det, (m00 * h1 - m01 * h0) / det), (s0, s1),
                                      (tv0 + r.torque_command[0], tv1 + r.torque_command[1]),
                                      (e.motor[0], e.motor[1]), (e.joint_limit[0], e.joint_limit[1]), e.rate_step,
                                      period, (e.rated_speed[0], e.rated_speed[1]))  # fmt: skip


@stage
def _fill_history(history, i, s0, s1, px, py, vx, vy):
    """At a reset every lag of env i's history holds its first measurement."""
    for j in range(history.shape[1]):
        h = history[i, j]
        h[0], h[1], h[2], h[3], h[4], h[5] = s0, s1, px, py, vx, vy


@stage
def _tool_load(i, r, e, q1, q2, qd1, qd2, f0, f1, sparse_mass, mass_index, bias, l1, l2, gravity):
    """The tool's load on the sensor (N, 2 values) at the sample: its weight and the force that
    accelerates it, m (a − g), with a the tip's acceleration at this instant under the torque the
    joints held over the period, from the plant's own dynamics (M q̈ = τ − bias − Jᵀ f_wall)."""
    m00, m01, m11 = physics.mass_at(sparse_mass[i], mass_index)
    j00, j01, j10, j11, jd0, jd1 = kinematics.tip_jacobian_at(q1, q2, qd1, qd2, l1, l2)
    # the wall pushes the tip back: −f, through Jᵀ
    h0 = r.applied[0] - bias[i, 0] - (j00 * f0 + j10 * f1)
    h1 = r.applied[1] - bias[i, 1] - (j01 * f0 + j11 * f1)
    det = m00 * m11 - m01 * m01
    qdd0, qdd1 = (m11 * h0 - m01 * h1) / det, (m00 * h1 - m01 * h0) / det
    a0, a1 = j00 * qdd0 + j01 * qdd1 + jd0, j10 * qdd0 + j11 * qdd1 + jd1
    return e.tool_mass * a0, e.tool_mass * (a1 + gravity)


@stage
def _write_observation(resetting, x, e, period):
    """The observation (``x.obs``, the layout of :mod:`.observation`) from the measurement and the
    references; ∫ef and the bumpless law's integral advance one control period (at a reset they start
    at 0)."""
    o = x.obs
    for k in range(2):
        ef = x.fd[k] - x.sensed[k]
        x.integral[k] = 0.0 if resetting else x.integral[k] + ef * period
        # the bumpless integral term Σ kfi ef T, with the gains of the step that produced ef
        x.law_integral[k] = 0.0 if resetting else x.law_integral[k] + e.gains[2] * ef * period
        o[OBS_Q + k] = (x.q[k] + np.pi) % (2.0 * np.pi) - np.pi  # wrapped to [−π, π)
        o[OBS_Q_DOT + k], o[OBS_X + k], o[OBS_X_DOT + k] = x.qdot[k], x.position[k], x.velocity[k]
        o[OBS_X_DES + k], o[OBS_X_DOT_DES + k], o[OBS_X_DDOT_DES + k] = x.xd[k], x.xd_dot[k], x.xd_ddot[k]
        o[OBS_F + k], o[OBS_F_DES + k], o[OBS_F_DOT_DES + k] = x.sensed[k], x.fd[k], x.fd_dot[k]
        o[OBS_EF + k], o[OBS_INT_EF + k] = ef, x.integral[k]
    o[OBS_CONTACT] = 1.0 if x.contact else 0.0


@stage
def _score(r, x, e, f0, f1, px, py, weights, force_limit, period):
    """The control step's reward terms, added to ``r.terms``, and ``r.unsafe``: both from the true force
    (f0, f1), N, in the wall's frame, and the tangential error of the tip (px, py), m.  With
    ``reward_mode="headline"`` the force term is the headline's error on each step after the touch, against the
    task's force profile started there (period: the control period, s)."""
    normal_force = f0 * e.normal[0] + f1 * e.normal[1]
    if weights[10] > 0.0 and e.touched and e.step_count > e.touch_step:
        tau = (e.step_count - e.touch_step) * period
        reference = e.force_target * (1.0 + e.task[2] * np.sin(2.0 * np.pi * e.task[3] * tau))
        r.terms[0] += reward.headline_error_at(reference, normal_force, weights)
    elif weights[10] > 0.0 and not e.touched:  # before the touch each step costs ρ of the target's (see reward)
        r.terms[0] += reward.headline_lost_at(e.force_target, weights[12], weights)
    goal = x.fd_normal if e.force_phase else e.force_target  # before contact: the target
    e_t = (x.xd[0] - px) * e.tangent[0] + (x.xd[1] - py) * e.tangent[1]
    terms = reward.reward_terms_at(
        normal_force, goal, e.force_target, e_t, r.torque[0], r.torque[1], e.force_phase, weights
    )
    for j in range(3):
        r.terms[j] += terms[j]
    r.count += 1
    r.unsafe = normal_force > force_limit


@jit
def observer(
    resetting,
    now,
    records,
    ep,
    step,
    physics_ok,
    sensordata,
    adr,
    noise_block,
    noise_pos,
    filtered,
    delay_line,
    head,
    period,
    force_limit,
    weights,
    decide_at_contact,
    tare,
    history,
    rated,
    sparse_mass,
    mass_index,
    bias,
    l1,
    l2,
    gravity,
):
    """After MuJoCo's step: each active env's measurement, sensor, contact, references, observation,
    reward and episode end.  At a reset (``resetting``) the sensor settles and nothing advances.

    ``physics_ok`` (N,) is False where MuJoCo went unstable; ``head`` (N,) each env's newest delay-line
    entry (per env: an env that stops within a step keeps its own).  With ``decide_at_contact`` an env
    that first senses contact stops stepping for this step.  With ``tare`` the readings are tared: until
    contact each env averages its readings that read no load (``ep.tare``, at most the episode's band,
    ``ep.tare_band`` = :data:`rcforce_gym.sensor.NOISE_BAND` times the configured noise figure, above the
    offset) and subtracts that mean from every reading.
    ``history`` (N, k, 6) holds each env's last k sensed forces and tip states, newest first
    (``HISTORY_ENTRIES``); at a reset every lag holds the first measurement.

    The sensor's offset is ``ep.bias + ep.drift t``.  With a rated actuator (``rated``): a joint faster
    than its rated speed ends the episode as unsafe, and a tool beyond the sensor loads it
    (:func:`_tool_load`, from the plant: ``sparse_mass``, ``bias``, link lengths, ``gravity``); the
    pipeline removes the tool's load as the controller can know it, its mass times (the tip's mean
    acceleration over the period, from its velocity readings, − g), sample by sample, so that the
    correction passes the sensor's filter and delay with the reading it corrects; then the tare.
    Returns whether any env is still active.
    """
    any_active = False
    for i in range(now.shape[0]):
        r = step[i]
        if not r.active:
            continue
        x, e = now[i], ep[i]
        q1, q2, qd1, qd2, px, py, vx, vy, f0, f1 = physics.sensors_at(sensordata[i], adr, e.wall_stiffness, e.normal)
        if not resetting and not (r.ok and physics_ok[i] and abs(qd1) < MAX_JOINT_RATE and abs(qd2) < MAX_JOINT_RATE):
            r.unstable = True  # this env keeps its last (finite) record
            r.active = False
            if weights[10] > 0.0:
                reward.headline_lost(r, e, True, weights)
            continue
        lags = history.shape[1]
        if lags > 0 and not resetting:  # the previous step's measurement moves into the history
            for j in range(lags - 1, 0, -1):
                for m in range(6):
                    history[i, j, m] = history[i, j - 1, m]
            h = history[i, 0]
            h[0], h[1], h[2], h[3] = x.sensed[0], x.sensed[1], x.position[0], x.position[1]
            h[4], h[5] = x.velocity[0], x.velocity[1]
        x_vx, x_vy = x.velocity[0], x.velocity[1]  # the previous reading, for the tool's mean acceleration
        x.q[0], x.q[1], x.qdot[0], x.qdot[1] = q1, q2, qd1, qd2
        x.position[0], x.position[1], x.velocity[0], x.velocity[1] = px, py, vx, vy
        x.wall_force[0], x.wall_force[1] = f0, f1
        l0, l1_ = 0.0, 0.0  # the tool's true load on the sensor, and the part the pipeline removes
        c0, c1 = 0.0, 0.0
        if rated and e.tool_mass > 0.0:
            if resetting:  # the arm is held at rest
                l0, l1_ = 0.0, e.tool_mass * gravity
            else:
                l0, l1_ = _tool_load(i, r, e, q1, q2, qd1, qd2, f0, f1, sparse_mass, mass_index, bias, l1, l2,
                                     gravity)  # fmt: skip
                c0 = e.tool_mass * (vx - x_vx) / period
                c1 = e.tool_mass * (vy - x_vy) / period
            c1 += e.tool_mass * gravity
        t_sample = 0.0 if resetting else (e.step_count + 1) * period
        b0, b1 = e.bias[0] + e.drift[0] * t_sample, e.bias[1] + e.drift[1] * t_sample
        # the pipeline's removal of the nominal tool's load at each sample goes through the sensor's filter and
        # delay with the reading it corrects (both are linear: the same as filtering and delaying the correction)
        if resetting:
            s0, s1 = sensor.settle_at(
                i, f0 + l0 - c0, f1 + l1_ - c1, b0, b1, e.noise_std, noise_block, noise_pos, filtered, delay_line
            )
        else:
            head[i] = (head[i] + 1) % delay_line.shape[1]
            s0, s1 = sensor.sense_at(
                i,
                f0 + l0 - c0,
                f1 + l1_ - c1,
                b0,
                b1,
                e.noise_std,
                e.alpha,
                e.delay,
                noise_block,
                noise_pos,
                filtered,
                delay_line,
                head[i],
            )
            e.step_count += 1
        if tare:
            s0, s1 = sensor.tare_at(e, s0, s1)
        # the sensed force's rate over the period (0 at a reset)
        x.force_rate[0] = 0.0 if resetting else (s0 - x.sensed[0]) / period
        x.force_rate[1] = 0.0 if resetting else (s1 - x.sensed[1]) / period
        x.sensed[0], x.sensed[1] = s0, s1
        t = e.step_count * period
        x.time = t
        first_contact = sensor.detect_contact_at(x, e, t)
        identification.track_at(resetting, x, e, px, f0 * e.normal[0] + f1 * e.normal[1], s0)
        x.fd_normal = tasks.references_at(
            t,
            e.contact_time,
            e.force_phase,
            e.force_target,
            e.target,
            e.normal,
            e.tangent,
            e.task,
            x.xd,
            x.xd_dot,
            x.xd_ddot,
            x.fd,
            x.fd_dot,
        )
        _write_observation(resetting, x, e, period)
        x.torque[0], x.torque[1], x.clipped = r.torque[0], r.torque[1], r.clipped
        kernel_records.write_record_at(records[i], x, t)
        if resetting:
            _fill_history(history, i, s0, s1, px, py, vx, vy)
            continue
        _score(r, x, e, f0, f1, px, py, weights, force_limit, period)
        if rated and (abs(qd1) > e.rated_speed[0] or abs(qd2) > e.rated_speed[1]):
            r.overspeed = True  # past the drive's rated speed: the arm's safety stop ends the episode
        r.truncated = e.step_count >= e.episode_steps or (
            e.touched and e.end_after_touch >= 0 and e.step_count - e.touch_step >= e.end_after_touch
        )
        if weights[10] > 0.0 and (r.unsafe or r.overspeed or (r.truncated and not e.touched)):
            reward.headline_lost(r, e, r.unsafe or r.overspeed, weights)
        r.active = not (r.unsafe or r.overspeed or r.truncated or (decide_at_contact and first_contact))
        any_active = any_active or r.active
    return any_active
