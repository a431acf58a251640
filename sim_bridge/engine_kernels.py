"""The trot controller, the foothold programs, the cost and the failure test for a batch of simulations,
compiled with numba: the per-tick arithmetic of :class:`sim_bridge.engine.RolloutEngine`.

Each function loops over the batch's active members and does, for each, exactly what the serial
controller (``sim_bridge.controller.TrotController``) does for one robot, in the same order and with
the same floating-point operations (numba compiles without fast-math; ``math`` functions are the C
library's, as in Python). Nothing couples the members: a member's numbers do not depend on the batch
size or on its position in the batch. The force distribution's normal equations are formed
with the same BLAS calls as the serial path's numpy makes (``dgemm``, ``dgemv``: numpy's own OpenBLAS,
passed in by :mod:`sim_bridge.engine`), so that their rounding is the same too.

Layout: arrays are indexed ``[member, ...]``; MuJoCo's fields come from ``mujoco.batch.Batch.bind``.
The index and parameter arrays are built by :mod:`sim_bridge.engine` (its ``_Layout``), which also
documents each column of the packed parameter vectors (``P_*`` / ``F_*`` below).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .robot import leg_ik

# ---- controller parameters (one float64 vector, engine._controller_vector)
C_DT, C_NOMINAL_H, C_CONTACT_THR, C_LATE_LIFTOFF, C_EARLY_TD, C_STAND_S, C_SLIP = 0, 1, 2, 3, 4, 5, 6
C_W_T0, C_W_T1, C_W_MIN, C_STRIDE_G = 7, 8, 9, 10
C_CYC_A, C_CYC_B, C_DUTY_A, C_DUTY_B, C_ADAPT_V = 11, 12, 13, 14, 15
C_OFFSETS = 16  # 4: touchdown phase offsets
C_KP, C_KD, C_KFF, C_KPR, C_KDR, C_KFFR = 20, 23, 26, 29, 32, 35  # 3 each
C_APEX_H, C_APEX_PH, C_HEAD_END, C_LAT_START, C_LAT_SPAN = 38, 39, 40, 41, 42
C_SW_KP, C_SW_KD = 43, 46  # 3 each (HAA, HFE, KFE)
C_LOST_DEPTH, C_QD_MAX = 49, 50
C_MU, C_FMIN, C_S, C_REG = 51, 52, 53, 59  # S: 6
C_CMD_MAX, C_CMD_RATE = 60, 63  # 3 each
C_L0, C_L1, C_L2, C_FOOT_R = 66, 67, 68, 69
C_KNEE = 70  # 4
C_MASS, C_G, C_TERRAIN = 74, 75, 76
C_ACT_TMAX, C_ACT_INV_V0, C_ACT_ALPHA, C_ACT_ON = 77, 78, 79, 80
C_VSMALL = 81
C_CYC_REST, C_DUTY_REST = 82, 83  # the rest values themselves (a + b exp(0) may round differently)
C_LATERAL = 84  # 4: the hip flexion joint's signed sideways offset per leg (Robot.hip_lateral_m)
C_RIGHT, C_FORE = 88, 92  # 4 each: 1.0 for the right legs / the fore legs (Robot.right_legs, fore_legs)
C_COM_OFF = 96  # 2: the CoM target's offset from the torso origin, heading frame (ControllerParameters.balance_com)
C_SIZE = 98

# ---- cost and failure parameters (one float64 vector, engine._cost_vector)
K_W = 0  # 8 weights: energy, command, height, orientation, joint_position, joint_velocity, power, failure
K_FAIL_PER_S, K_NOMINAL_H, K_HIP_R, K_QD_MAX, K_P_MAX = 8, 9, 10, 11, 12
K_CENTRE, K_HALF = 13, 25  # 12 each
K_TORSO_N, K_MIN_H, K_TILT, K_MAX_V, K_UPRIGHT_R22 = 37, 38, 39, 40, 41
K_SIZE = 42

# ---- foothold programs: one float64 row per member (engine.Program.row)
P_GX, P_GY, P_CLAMP_IP = 0, 1, 2
P_S1, P_S1_OUT, P_S1_FF, P_S1_FH, P_S1_CLAMP = 3, 4, 5, 6, 7
P_LEARNED, P_LEARNED_DIRECT, P_LEARNED_CLAMP = 8, 9, 10
P_S2, P_S2_OUT, P_S2_FF, P_S2_FH, P_S2_CLAMP = 11, 12, 13, 14, 15
P_CORR, P_RANDOM, P_RANDOM_CLAMP, P_RANDOM_MIRROR = 16, 17, 18, 19
P_LEARNED_MIRROR = 20  # the learned map works in the left legs' frame: mirror the right legs' features and y
P_TRIM, P_TRIM_GAIN, P_TRIM_GAIN_Y, P_TRIM_ERROR, P_TRIM_LIMIT = 21, 22, 23, 24, 25  # VelocityTrimPolicy, outermost
# DisturbanceGatedPolicy (inside the trim): the gate's band and its quiet rule (an IP rule, stance offset or not)
P_GATE, P_GATE_LOW, P_GATE_HIGH, P_Q_GX, P_Q_GY, P_Q_CLAMP_IP = 26, 27, 28, 29, 30, 31
P_Q_S, P_Q_OUT, P_Q_FF, P_Q_FH, P_Q_S_CLAMP = 32, 33, 34, 35, 36
P_GATE_HOLD = 37  # DisturbanceGatedPolicy.hold_s (0: no hold)
P_SIZE = 38
#: per-member state of the policy (``policy_state`` arrays, n x 4): the velocity trim's time of its last advance (NaN:
#: not started) and integrals of the clipped velocity error (heading frame x, y); the gate's time of the last
#: query at which it was fully open (NaN: none; DisturbanceGatedPolicy._held)
T_LAST, T_IX, T_IY, T_GATE_FULL = 0, 1, 2, 3

# ---- failure codes (engine.FAILURE_REASONS)
F_NONE, F_DIVERGED, F_TORSO, F_LOW, F_TILT = 0, 1, 2, 3, 4
SUPPORT, SWING, SEARCHING = 0, 1, 2
# event counters, sim_bridge.controller.EVENT_NAMES order
E_LIFTOFF, E_TOUCHDOWN, E_EARLY, E_LATE_TD, E_LATE_LO, E_LOST, E_SLIP = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _clamp(v, c):
    return min(max(v, -c), c)


@njit(cache=True)
def gait_reset(i, cycle_phase, c, gphase, gcycle, gduty, gadapt, in_stance, stance_ph, swing_ph):
    gphase[i] = (cycle_phase - 1e-9) % 1.0
    gcycle[i] = c[C_CYC_REST]
    gduty[i] = c[C_DUTY_REST]
    gadapt[i] = 0.0
    _gait_legs(i, c, gphase, gduty, in_stance, stance_ph, swing_ph)


@njit(cache=True)
def _gait_legs(i, c, gphase, gduty, in_stance, stance_ph, swing_ph):
    d = gduty[i]
    phase = gphase[i]
    for leg in range(4):
        lp = (phase - c[C_OFFSETS + leg]) % 1.0
        if lp < d:
            in_stance[i, leg] = True
            stance_ph[i, leg] = lp / d
            swing_ph[i, leg] = 0.0
        else:
            in_stance[i, leg] = False
            stance_ph[i, leg] = 1.0
            swing_ph[i, leg] = min((lp - d) / (1.0 - d), 1.0)


@njit(cache=True)
def pre(ids, c, prog, corr, corr_first, corr_n, rnd, n_rnd,
        xmat, xpos, site_xpos, sensordata, qpos, qvel, qfrc_bias, time,
        base_body, hip_body, foot_site, touch_adr, joint_qpos, joint_dof,
        ticks, gphase, gcycle, gduty, gadapt, in_stance, stance_ph, swing_ph, cmd_target, cmd_current,
        prev_stance, liftoff_off, target, early, late, grounded_prev, mode, events, next_event, swing_event,
        meas_r, meas_base, meas_att, meas_hip, meas_hipv, meas_foot, meas_q, meas_qd, meas_bias, grounded,
        command, twist, query, foothold, support, mirror_signs, q_x, q_pos, policy_state, gate):
    """Measure, command and gait, the leg state machine up to the foothold queries, the footholds of the
    rule-based part of every member's program (and, behind a gate, the quiet rule's foothold and the gate
    in ``gate[i, leg]``: x, y, g), and for the members with a learned part the queried
    legs' 12 features (the paper's X, mirrored for the right legs where the map wants it), packed into
    ``q_x`` (row ``q_pos[i, leg]``; the caller evaluates the map between :func:`pre` and :func:`post`),
    and the velocity trim's integral advanced at the tick's first query (VelocityTrimPolicy.advance).
    Returns the number of rows packed."""
    dt = c[C_DT]
    nq = 0
    for i in ids:
        # ---- measure (TrotController._measure)
        b = base_body
        r00 = xmat[i, b, 0]; r01 = xmat[i, b, 1]; r02 = xmat[i, b, 2]
        r10 = xmat[i, b, 3]; r11 = xmat[i, b, 4]; r12 = xmat[i, b, 5]
        r20 = xmat[i, b, 6]; r21 = xmat[i, b, 7]; r22 = xmat[i, b, 8]
        for k in range(9):
            meas_r[i, k] = xmat[i, b, k]
        px = qpos[i, 0]; py = qpos[i, 1]; pz = qpos[i, 2]
        vx = qvel[i, 0]; vy = qvel[i, 1]; vz = qvel[i, 2]
        wbx = qvel[i, 3]; wby = qvel[i, 4]; wbz = qvel[i, 5]
        wwx = r00 * wbx + r01 * wby + r02 * wbz
        wwy = r10 * wbx + r11 * wby + r12 * wbz
        wwz = r20 * wbx + r21 * wby + r22 * wbz
        roll = math.atan2(r21, r22)
        pitch = -math.asin(max(-1.0, min(1.0, r20)))
        yaw = math.atan2(r10, r00)
        cy = math.cos(yaw)
        sy = math.sin(yaw)
        meas_base[i, 0] = px; meas_base[i, 1] = py; meas_base[i, 2] = pz
        meas_base[i, 3] = vx; meas_base[i, 4] = vy; meas_base[i, 5] = vz
        meas_base[i, 6] = wbx; meas_base[i, 7] = wby; meas_base[i, 8] = wbz
        meas_base[i, 9] = wwx; meas_base[i, 10] = wwy; meas_base[i, 11] = wwz
        meas_att[i, 0] = roll; meas_att[i, 1] = pitch; meas_att[i, 2] = yaw
        meas_att[i, 3] = cy; meas_att[i, 4] = sy
        thr = c[C_CONTACT_THR]
        for leg in range(4):
            hb = hip_body[leg]
            fs = foot_site[leg]
            hx = xpos[i, hb, 0]; hy = xpos[i, hb, 1]; hz = xpos[i, hb, 2]
            meas_hip[i, leg, 0] = hx; meas_hip[i, leg, 1] = hy; meas_hip[i, leg, 2] = hz
            for k in range(3):
                meas_foot[i, leg, k] = site_xpos[i, fs, k]
            grounded[i, leg] = sensordata[i, touch_adr[leg]] >= thr
            rx = hx - px; ry = hy - py; rz = hz - pz
            meas_hipv[i, leg, 0] = vx + wwy * rz - wwz * ry
            meas_hipv[i, leg, 1] = vy + wwz * rx - wwx * rz
            meas_hipv[i, leg, 2] = vz + wwx * ry - wwy * rx
        for j in range(12):
            meas_q[i, j] = qpos[i, joint_qpos[j]]
            meas_qd[i, j] = qvel[i, joint_dof[j]]
            meas_bias[i, j] = qfrc_bias[i, joint_dof[j]]
        # ---- command and gait (TrotController._command_and_gait)
        standing = ticks[i] * dt < c[C_STAND_S]
        if standing:
            for leg in range(4):
                in_stance[i, leg] = True
                stance_ph[i, leg] = 0.0
                swing_ph[i, leg] = 0.0
            command[i, 0] = 0.0; command[i, 1] = 0.0; command[i, 2] = 0.0
            for leg in range(4):
                grounded[i, leg] = True
        else:
            for k in range(3):
                step = c[C_CMD_RATE + k] * dt
                d = cmd_target[i, k] - cmd_current[i, k]
                cmd_current[i, k] += max(-step, min(step, d))
            cvx = cmd_current[i, 0]; cvy = cmd_current[i, 1]
            speed = math.hypot(cvx, cvy)
            if speed != gadapt[i]:
                v = min(abs(speed), c[C_ADAPT_V])
                gcycle[i] = c[C_CYC_A] + c[C_CYC_B] * math.exp(-v)
                gduty[i] = c[C_DUTY_A] + c[C_DUTY_B] * math.exp(-v)
                gadapt[i] = speed
            gphase[i] = (gphase[i] + dt / gcycle[i]) % 1.0
            _gait_legs(i, c, gphase, gduty, in_stance, stance_ph, swing_ph)
            command[i, 0] = cmd_current[i, 0]; command[i, 1] = cmd_current[i, 1]
            command[i, 2] = cmd_current[i, 2]
        cvx = command[i, 0]; cvy = command[i, 1]; cwz = command[i, 2]
        # ---- the policy's view (TrotController._fill_policy_state)
        vbx = r00 * vx + r10 * vy + r20 * vz
        vby = r01 * vx + r11 * vy + r21 * vz
        vbz = r02 * vx + r12 * vy + r22 * vz
        twist[i, 0] = vbx; twist[i, 1] = vby; twist[i, 2] = vbz
        twist[i, 3] = wbx; twist[i, 4] = wby; twist[i, 5] = wbz
        base_height = pz - c[C_TERRAIN]
        stance_dur = gduty[i] * gcycle[i]
        # ---- leg state machine, first part (TrotController._leg_state_machine)
        ground_z = c[C_TERRAIN] + c[C_FOOT_R]
        for leg in range(4):
            query[i, leg] = False
            support[i, leg] = False
            g = grounded[i, leg]
            if in_stance[i, leg]:
                if not prev_stance[i, leg]:  # planned touchdown now
                    if not early[i, leg]:
                        if g:
                            events[i, E_TOUCHDOWN] += 1
                        else:
                            events[i, E_LATE_TD] += 1
                    early[i, leg] = False
                elif grounded_prev[i, leg] and not g and mode[i, leg] == SUPPORT:
                    events[i, E_LOST] += 1
                if g:
                    mode[i, leg] = SUPPORT
                    support[i, leg] = True
                else:
                    mode[i, leg] = SEARCHING
                    target[i, leg, 2] = ground_z - c[C_LOST_DEPTH]
                continue
            phi = swing_ph[i, leg]
            if prev_stance[i, leg]:  # planned lift-off now
                events[i, E_LIFTOFF] += 1
                swing_event[i, leg] = next_event[i]
                next_event[i] += 1
                dx = meas_foot[i, leg, 0] - meas_hip[i, leg, 0]
                dy = meas_foot[i, leg, 1] - meas_hip[i, leg, 1]
                liftoff_off[i, leg, 0] = cy * dx + sy * dy
                liftoff_off[i, leg, 1] = -sy * dx + cy * dy
                for k in range(3):
                    target[i, leg, k] = meas_foot[i, leg, k]
                early[i, leg] = False
                late[i, leg] = False
            if early[i, leg] or (g and phi > c[C_EARLY_TD]):
                if not early[i, leg]:
                    events[i, E_EARLY] += 1
                    early[i, leg] = True
                if g:
                    mode[i, leg] = SUPPORT
                    support[i, leg] = True
                else:
                    mode[i, leg] = SEARCHING
                    target[i, leg, 2] = ground_z - c[C_LOST_DEPTH]
                continue
            mode[i, leg] = SWING
            query[i, leg] = True
            # the rule-based program (sim_bridge.footholds: InvertedPendulumPolicy, StanceOffsetPolicy)
            p = prog[i]
            if p[P_TRIM] != 0.0:  # VelocityTrimPolicy.advance (a no-op after the tick's first query)
                _trim_advance(policy_state, i, time[i], vx, vy, cy, sy, cvx, cvy, p[P_TRIM_GAIN], p[P_TRIM_GAIN_Y],
                              p[P_TRIM_ERROR], p[P_TRIM_LIMIT])
            vrx = 0.5 * (meas_hipv[i, leg, 0] + vx)
            vry = 0.5 * (meas_hipv[i, leg, 1] + vy)
            vhx = cy * vrx + sy * vry
            vhy = -sy * vrx + cy * vry
            h = max(meas_hip[i, leg, 2] - c[C_TERRAIN], 0.0)
            t_pend = math.sqrt(h / c[C_G])
            half_stance = 0.5 * stance_dur
            ax, ay = _ip_rule(cvx, cvy, vhx, vhy, half_stance, t_pend, p[P_GX], p[P_GY], p[P_CLAMP_IP])
            if p[P_S1] != 0.0:
                ax, ay = _offset(ax, ay, c[C_RIGHT + leg] != 0.0, c[C_FORE + leg] != 0.0, p[P_S1_OUT], p[P_S1_FF],
                                 p[P_S1_FH], p[P_S1_CLAMP])
            foothold[i, leg, 0] = ax
            foothold[i, leg, 1] = ay
            if p[P_GATE] != 0.0:  # DisturbanceGatedPolicy: its quiet rule's foothold and g (the blend in post)
                ex = vhx - cvx
                ey = vhy - cvy
                gg = (math.sqrt(ex * ex + ey * ey) - p[P_GATE_LOW]) / (p[P_GATE_HIGH] - p[P_GATE_LOW])
                gg = min(max(gg, 0.0), 1.0)
                if p[P_GATE_HOLD] > 0.0:  # DisturbanceGatedPolicy._held
                    t = time[i]
                    if gg >= 1.0:
                        policy_state[i, T_GATE_FULL] = t
                    else:
                        full = policy_state[i, T_GATE_FULL]
                        if full <= t <= full + p[P_GATE_HOLD]:
                            gg = 1.0
                        elif t < full:
                            policy_state[i, T_GATE_FULL] = math.nan
                qx, qy = _ip_rule(cvx, cvy, vhx, vhy, half_stance, t_pend, p[P_Q_GX], p[P_Q_GY], p[P_Q_CLAMP_IP])
                if p[P_Q_S] != 0.0:
                    qx, qy = _offset(qx, qy, c[C_RIGHT + leg] != 0.0, c[C_FORE + leg] != 0.0, p[P_Q_OUT],
                                     p[P_Q_FF], p[P_Q_FH], p[P_Q_S_CLAMP])
                gate[i, leg, 0] = qx
                gate[i, leg, 1] = qy
                gate[i, leg, 2] = gg
            if p[P_LEARNED] != 0.0:  # the paper's 12 features (FootholdState.features)
                x = q_x[nq]
                x[0] = vbx; x[1] = vby; x[2] = vbz; x[3] = wbx; x[4] = wby; x[5] = wbz
                x[6] = base_height; x[7] = roll; x[8] = pitch; x[9] = cvx; x[10] = cwz; x[11] = phi
                if p[P_LEARNED_MIRROR] != 0.0 and c[C_RIGHT + leg] != 0.0:
                    for kk in range(12):
                        x[kk] = x[kk] * mirror_signs[i, kk]
                q_pos[i, leg] = nq
                nq += 1
    return nq


@njit(cache=True)
def _trim_advance(state, i, t, vx, vy, cy, sy, cvx, cvy, gain, gain_y, error_limit, limit):
    """VelocityTrimPolicy.advance of member ``i`` to time ``t`` (torso velocity vx, vy world; command
    cvx, cvy heading frame)."""
    last = state[i, T_LAST]
    if t == last:
        return
    state[i, T_LAST] = t
    if last != last:  # NaN: the run's first query starts the clock
        return
    if not t > last:  # time went back (never in the engine): the integrals start again
        state[i, T_IX] = 0.0
        state[i, T_IY] = 0.0
        return
    dt = t - last
    if gain > 0.0:
        state[i, T_IX] = _trim_axis(state[i, T_IX], cy * vx + sy * vy - cvx, error_limit, dt, gain, limit)
    if gain_y > 0.0:
        state[i, T_IY] = _trim_axis(state[i, T_IY], -sy * vx + cy * vy - cvy, error_limit, dt, gain_y, limit)


@njit(cache=True)
def _trim_axis(integral, error, error_limit, dt, gain, limit):
    """sim_bridge.footholds._trim_axis: one axis of the trim's integral, clipped integrand, no wind-up."""
    e = error_limit
    ne = -error_limit
    v = integral + (ne if ne > error else (e if e < error else error)) * dt
    cap = limit / gain
    return -cap if -cap > v else (cap if cap < v else v)


@njit(cache=True)
def _ip_rule(cvx, cvy, vhx, vhy, half_stance, t_pend, gain_x, gain_y, clamp):
    """InvertedPendulumPolicy.rule with feedback gains ``gain_x`` / ``gain_y`` (command cvx, cvy and v_ref
    vhx, vhy in the heading frame): the foothold, each axis clamped to +-``clamp``."""
    return (_clamp(cvx * half_stance + gain_x * (vhx - cvx) * t_pend, clamp),
            _clamp(cvy * half_stance + gain_y * (vhy - cvy) * t_pend, clamp))


@njit(cache=True)
def _offset(ax, ay, right, fore, outward, forward_front, forward_hind, clamp):
    """StanceOffsetPolicy.foothold_xy of a right (``right``) or left leg, a fore (``fore``) or hind one."""
    if right:
        ay += -outward
    else:
        ay += outward
    if fore:
        ax += forward_front
    else:
        ax += forward_hind
    return min(max(ax, -clamp), clamp), min(max(ay, -clamp), clamp)


@njit(cache=True)
def post(ids, c, prog, corr, corr_first, corr_n, rnd, n_rnd, subtree_com, base_body,
         gduty, in_stance, stance_ph, swing_ph, prev_stance, liftoff_off, target, early, late,
         grounded_prev, mode, events, swing_event, have_prev, q_des_prev,
         meas_r, meas_base, meas_att, meas_hip, meas_foot, meas_q, meas_qd, meas_bias, grounded, command,
         query, q_y, q_pos, foothold, support, tau, ffd, qp_h, qp_g, qp_n, qp_legs, qp_todo, dgemm, dgemv,
         policy_state,
         gate):
    """The rest of the program (the learned map's output from ``q_y``, offsets, corrections, random, the gate), swing
    targets, position-mode legs (IK + PD), virtual model control and the force distribution's
    unconstrained solve; ``qp_todo[i]`` marks members whose QP needs the active-set solver (the caller's
    quadprog), ``qp_h`` / ``qp_g`` hold their problem."""
    dt = c[C_DT]
    for i in ids:
        p = prog[i]
        cy = meas_att[i, 3]; sy = meas_att[i, 4]
        ground_z = c[C_TERRAIN] + c[C_FOOT_R]
        # ---- leg state machine, second part: footholds and swing targets
        for leg in range(4):
            if not query[i, leg]:
                continue
            ax = foothold[i, leg, 0]
            ay = foothold[i, leg, 1]
            if p[P_LEARNED] != 0.0:  # SLFNFootholdPolicy: clip(model + base)
                lx = q_y[q_pos[i, leg], 0]
                ly = q_y[q_pos[i, leg], 1]
                if p[P_LEARNED_MIRROR] != 0.0 and c[C_RIGHT + leg] != 0.0:
                    ly = -ly
                if p[P_LEARNED_DIRECT] != 0.0:
                    ax = lx
                    ay = ly
                else:
                    ax = lx + ax
                    ay = ly + ay
                ax = _clamp(ax, p[P_LEARNED_CLAMP])
                ay = _clamp(ay, p[P_LEARNED_CLAMP])
            if p[P_S2] != 0.0:
                ax, ay = _offset(ax, ay, c[C_RIGHT + leg] != 0.0, c[C_FORE + leg] != 0.0, p[P_S2_OUT], p[P_S2_FF],
                                 p[P_S2_FH], p[P_S2_CLAMP])
            if p[P_CORR] != 0.0:  # CorrectedPolicy: + the correction of this swing
                kk = swing_event[i, leg] - corr_first[i]
                if 0 <= kk < corr_n[i]:
                    ax = ax + corr[i, kk, 0]
                    ay = ay + corr[i, kk, 1]
            if p[P_RANDOM] != 0.0:  # a drawn correction per swing (RandomCorrectionIPPolicy, the null model)
                ev = swing_event[i, leg]
                if ev < 0 or ev >= n_rnd[i]:
                    ax = math.nan  # not drawn: the engine's table is too short (it is sized to the case)
                else:
                    rx = rnd[i, ev, 0]
                    ry = rnd[i, ev, 1]
                    if p[P_RANDOM_MIRROR] != 0.0 and c[C_RIGHT + leg] != 0.0:
                        ry = -ry  # drawn in the left legs' frame
                    ax = _clamp(ax + rx, p[P_RANDOM_CLAMP])
                    ay = _clamp(ay + ry, p[P_RANDOM_CLAMP])
            if p[P_GATE] != 0.0:  # DisturbanceGatedPolicy: the quiet rule's foothold, blended towards the policy's
                gg = gate[i, leg, 2]
                qx = gate[i, leg, 0]
                qy = gate[i, leg, 1]
                if gg <= 0.0:
                    ax = qx
                    ay = qy
                else:
                    ax = qx + gg * (ax - qx)
                    ay = qy + gg * (ay - qy)
            if p[P_TRIM] != 0.0:  # VelocityTrimPolicy: + the trim (its integral advanced in pre)
                lim = p[P_TRIM_LIMIT]
                ax = ax + _clamp(p[P_TRIM_GAIN] * policy_state[i, T_IX], lim)
                ay = ay + _clamp(p[P_TRIM_GAIN_Y] * policy_state[i, T_IY], lim)
            foothold[i, leg, 0] = ax
            foothold[i, leg, 1] = ay
            phi = swing_ph[i, leg]
            g = grounded[i, leg]
            if g and phi <= c[C_LATE_LIFTOFF]:
                # still on the ground early in swing: the horizontal target stays frozen
                if phi >= 0.1 and not late[i, leg]:
                    events[i, E_LATE_LO] += 1
                    late[i, leg] = True
            else:
                wx = min(phi / c[C_HEAD_END], 1.0)
                wy = min(max((phi - c[C_LAT_START]) / c[C_LAT_SPAN], 0.0), 1.0)
                # (balance_com: the footholds beside the CoM, TrotController._leg_state_machine)
                ox = (1.0 - wx) * liftoff_off[i, leg, 0] + wx * (ax + c[C_COM_OFF])
                oy = (1.0 - wy) * liftoff_off[i, leg, 1] + wy * (ay + c[C_COM_OFF + 1])
                target[i, leg, 0] = meas_hip[i, leg, 0] + cy * ox - sy * oy
                target[i, leg, 1] = meas_hip[i, leg, 1] + sy * ox + cy * oy
            if phi < c[C_APEX_PH]:
                hh = c[C_APEX_H] * phi / c[C_APEX_PH]
            else:
                hh = c[C_APEX_H] * (1.0 - phi) / (1.0 - c[C_APEX_PH])
            target[i, leg, 2] = ground_z + hh
        for leg in range(4):
            prev_stance[i, leg] = in_stance[i, leg]
            grounded_prev[i, leg] = grounded[i, leg]
        # ---- position-mode legs (TrotController._position_mode_legs)
        r00 = meas_r[i, 0]; r01 = meas_r[i, 1]; r02 = meas_r[i, 2]
        r10 = meas_r[i, 3]; r11 = meas_r[i, 4]; r12 = meas_r[i, 5]
        r20 = meas_r[i, 6]; r21 = meas_r[i, 7]; r22 = meas_r[i, 8]
        l0 = c[C_L0]; l1 = c[C_L1]; l2 = c[C_L2]
        qd_max = c[C_QD_MAX]
        inv_dt = 1.0 / dt
        for j in range(12):
            tau[i, j] = 0.0
            ffd[i, j] = 0.0
        for leg in range(4):
            j = 3 * leg
            if support[i, leg]:
                have_prev[i, leg] = False
                continue
            ex = target[i, leg, 0] - meas_hip[i, leg, 0]
            ey = target[i, leg, 1] - meas_hip[i, leg, 1]
            ez = target[i, leg, 2] - meas_hip[i, leg, 2]
            q1, q2, q3 = leg_ik(r00 * ex + r10 * ey + r20 * ez, r01 * ex + r11 * ey + r21 * ez,
                                r02 * ex + r12 * ey + r22 * ez, l0, l1, l2, c[C_KNEE + leg], c[C_LATERAL + leg])
            swinging = mode[i, leg] == SWING
            ff = swinging and have_prev[i, leg]
            have_prev[i, leg] = swinging
            for a in range(3):
                qi = q1 if a == 0 else (q2 if a == 1 else q3)
                jj = j + a
                if ff:
                    qd_des = (qi - q_des_prev[i, jj]) * inv_dt
                    qd_des = qd_max if qd_des > qd_max else (-qd_max if qd_des < -qd_max else qd_des)
                else:
                    qd_des = 0.0
                tau[i, jj] = (c[C_SW_KP + a] * (qi - meas_q[i, jj]) + c[C_SW_KD + a] * (qd_des - meas_qd[i, jj])
                              + meas_bias[i, jj])
                q_des_prev[i, jj] = qi
        # ---- torso: VMC -> wrench -> the force distribution's problem
        n = 0
        for leg in range(4):
            if support[i, leg]:
                qp_legs[i, n] = leg
                n += 1
        qp_n[i] = n
        qp_todo[i] = False
        if n == 0:
            continue
        w0, w1, w2, w3, w4, w5 = _virtual_model(i, c, gduty, in_stance, stance_ph, swing_ph, meas_r, meas_base,
                                                meas_att, meas_foot, command, subtree_com, base_body)
        px = meas_base[i, 0]; py = meas_base[i, 1]; pz = meas_base[i, 2]
        rel = np.empty((4, 3))
        for kk in range(n):
            leg = qp_legs[i, kk]
            rel[kk, 0] = meas_foot[i, leg, 0] - px
            rel[kk, 1] = meas_foot[i, leg, 1] - py
            rel[kk, 2] = meas_foot[i, leg, 2] - pz
        wr = np.empty(6)
        wr[0] = w0; wr[1] = w1; wr[2] = w2; wr[3] = w3; wr[4] = w4; wr[5] = w5
        f = np.empty(12)
        solved = force_distribution(n, rel, wr, c, dgemm, dgemv, qp_h[i], qp_g[i], f)
        if solved:
            for kk in range(n):
                leg = qp_legs[i, kk]
                for a in range(3):
                    ffd[i, 3 * leg + a] = f[3 * kk + a]
        else:
            qp_todo[i] = True


@njit(cache=True)
def force_distribution(n, rel, wrench, c, dgemm, dgemv, h, g, f):
    """The contact force distribution of ``n`` stance feet at ``rel`` (foot minus torso origin, world, m)
    for the torso wrench ``wrench`` [F; T]: its QP's H (into ``h``, 12 x 12, top-left 3n x 3n) and g (into
    ``g``), formed as ContactForceDistribution.solve_list forms them (numpy's own BLAS calls ``dgemm`` /
    ``dgemv``: A^T 2S, then H = (A^T 2S) A + 2 w I and g = (A^T 2S) w), and the unconstrained minimum
    into ``f`` (3n). True when that minimum is the QP's solution (no constraint active); False when the
    caller must solve the QP with quadprog (a constraint is active, H is not positive definite, or four
    legs: the serial path calls quadprog itself for those, whose unconstrained step rounds differently)."""
    nv = 3 * n
    at = np.zeros((12, 6))
    as_ = np.zeros((12, 6))
    for kk in range(n):
        x = rel[kk, 0]; y = rel[kk, 1]; z = rel[kk, 2]
        jr = 3 * kk
        at[jr, 0] = 1.0; at[jr + 1, 1] = 1.0; at[jr + 2, 2] = 1.0
        at[jr, 4] = z; at[jr, 5] = -y
        at[jr + 1, 3] = -z; at[jr + 1, 5] = x
        at[jr + 2, 3] = y; at[jr + 2, 4] = -x
    for a in range(nv):
        for cc in range(6):
            as_[a, cc] = at[a, cc] * (2.0 * c[C_S + cc])
    dgemm(101, 111, 112, nv, nv, 6, 1.0, as_.ctypes, 6, at.ctypes, 6, 0.0, h.ctypes, 12)
    dgemv(101, 111, nv, 6, 1.0, as_.ctypes, 6, wrench.ctypes, 1, 0.0, g.ctypes, 1)
    reg = 2.0 * c[C_REG]
    for a in range(nv):  # + 2 w I, every entry (x + 0.0 turns -0.0 into 0.0, as np.add does)
        for bb in range(nv):
            h[a, bb] = h[a, bb] + (reg if a == bb else 0.0)
    if n == 4:
        return False
    return _unconstrained(nv, c, h, g, f)


@njit(cache=True)
def _unconstrained(nv, c, h, g, out):
    """The unconstrained minimum H^-1 g, computed as quadprog computes it (LINPACK-style Cholesky
    H = R^T R, R^T y = g, R x = y), if it satisfies the friction pyramid and the minimum normal force as
    quadprog tests them: then it is quadprog's solution, bit for bit. Into ``out``; False when a
    constraint is violated or H is not positive definite."""
    r = np.zeros((12, 12))
    b = np.zeros(12)
    for j in range(nv):
        for k in range(j):
            acc = 0.0
            for ii in range(k):
                acc = acc + r[ii, k] * r[ii, j]
            r[k, j] = (h[k, j] - acc) / r[k, k]
        acc = 0.0
        for ii in range(j):
            acc = acc + r[ii, j] * r[ii, j]
        s = h[j, j] - acc
        if s <= 0.0:
            return False
        r[j, j] = math.sqrt(s)
    for k in range(nv):
        acc = 0.0
        for ii in range(k):
            acc = acc + r[ii, k] * b[ii]
        b[k] = (g[k] - acc) / r[k, k]
    for k in range(nv - 1, -1, -1):
        b[k] /= r[k, k]
        nb = -b[k]
        for ii in range(k):
            b[ii] += nb * r[ii, k]
    neg_vsmall = -c[C_VSMALL]
    mu = c[C_MU]
    fmin = c[C_FMIN]
    for k in range(nv // 3):
        x = b[3 * k]; y = b[3 * k + 1]; z = b[3 * k + 2]
        m = mu * z
        if (z - fmin <= neg_vsmall or m - x <= neg_vsmall or m + x <= neg_vsmall or m - y <= neg_vsmall
                or m + y <= neg_vsmall):
            return False
    for k in range(nv):
        out[k] = b[k]
    return True


@njit(cache=True)
def _virtual_model(i, c, gduty, in_stance, stance_ph, swing_ph, meas_r, meas_base, meas_att, meas_foot, command,
                   subtree_com, base_body):
    """TrotController._virtual_model: the desired torso wrench [F; T], world frame, about the origin."""
    px = meas_base[i, 0]; py = meas_base[i, 1]; pz = meas_base[i, 2]
    vx = meas_base[i, 3]; vy = meas_base[i, 4]; vz = meas_base[i, 5]
    wwx = meas_base[i, 9]; wwy = meas_base[i, 10]; wwz = meas_base[i, 11]
    cy = meas_att[i, 3]; sy = meas_att[i, 4]
    cvx = command[i, 0]; cvy = command[i, 1]; cwz = command[i, 2]
    t0 = c[C_W_T0]; t1 = c[C_W_T1]; wmin = c[C_W_MIN]
    span = t1 - t0
    wsum = 0.0; tx = 0.0; ty = 0.0
    for leg in range(4):
        if in_stance[i, leg]:
            ph = stance_ph[i, leg]
            w = 1.0 if ph < t0 else 1.0 + (wmin - 1.0) * min((ph - t0) / span, 1.0)
        else:
            ph = swing_ph[i, leg]
            w = wmin if ph < t0 else wmin + (1.0 - wmin) * min((ph - t0) / span, 1.0)
        wsum += w
        tx += w * meas_foot[i, leg, 0]
        ty += w * meas_foot[i, leg, 1]
    ex = tx / wsum - px
    ey = ty / wsum - py
    ez = c[C_TERRAIN] + c[C_NOMINAL_H] - pz
    ehx = cy * ex + sy * ey - c[C_COM_OFF]
    ehy = -sy * ex + cy * ey - c[C_COM_OFF + 1]
    vhx = cy * vx + sy * vy
    vhy = -sy * vx + cy * vy
    fhx = c[C_KP] * ehx + c[C_KD] * (cvx - vhx) + c[C_KFF] * cvx
    fhy = c[C_KP + 1] * ehy + c[C_KD + 1] * (cvy - vhy) + c[C_KFF + 1] * cvy
    fhz = c[C_KP + 2] * ez + c[C_KD + 2] * (0.0 - vz) + c[C_KFF + 2] * 0.0
    r00 = meas_r[i, 0]; r01 = meas_r[i, 1]; r02 = meas_r[i, 2]
    r10 = meas_r[i, 3]; r11 = meas_r[i, 4]; r12 = meas_r[i, 5]
    r20 = meas_r[i, 6]; r21 = meas_r[i, 7]
    m01 = cy * r10 - sy * r11
    m02 = cy * r20 - sy * r21
    m10 = sy * r00 + cy * r01
    m12 = sy * r20 + cy * r21
    ewx = 0.5 * (r12 - m12); ewy = 0.5 * (m02 - r02); ewz = 0.5 * (m10 - m01)
    erx = cy * ewx + sy * ewy
    ery = -sy * ewx + cy * ewy
    whx = cy * wwx + sy * wwy
    why = -sy * wwx + cy * wwy
    thx = c[C_KPR] * erx + c[C_KDR] * (0.0 - whx) + c[C_KFFR] * 0.0
    thy = c[C_KPR + 1] * ery + c[C_KDR + 1] * (0.0 - why) + c[C_KFFR + 1] * 0.0
    thz = c[C_KPR + 2] * ewz + c[C_KDR + 2] * (cwz - wwz) + c[C_KFFR + 2] * cwz
    mg = c[C_MASS] * c[C_G]
    if c[C_STRIDE_G] != 0.0:
        mg /= min(1.0, 2.0 * gduty[i])
    cx = subtree_com[i, base_body, 0] - px
    cyy = subtree_com[i, base_body, 1] - py
    return (cy * fhx - sy * fhy, sy * fhx + cy * fhy, fhz + mg,
            cy * thx - sy * thy + cyy * mg, sy * thx + cy * thy - cx * mg, thz)


@njit(cache=True)
def finish(ids, c, meas_r, meas_foot, meas_q, meas_qd, meas_bias, support, qp_n, qp_legs, ffd, tau,
           slipping, foot_prev, events, act_torque, ctrl, ticks, mode):
    """Support-leg torques from the forces (tau = bias - J^T f), slip detection, the series-elastic
    actuator model and ``ctrl``."""
    dt = c[C_DT]
    l0 = c[C_L0]; l1 = c[C_L1]; l2 = c[C_L2]
    slip2 = c[C_SLIP] * c[C_SLIP]
    for i in ids:
        r00 = meas_r[i, 0]; r01 = meas_r[i, 1]; r02 = meas_r[i, 2]
        r10 = meas_r[i, 3]; r11 = meas_r[i, 4]; r12 = meas_r[i, 5]
        r20 = meas_r[i, 6]; r21 = meas_r[i, 7]; r22 = meas_r[i, 8]
        for k in range(qp_n[i]):
            leg = qp_legs[i, k]
            j = 3 * leg
            fx = ffd[i, j]; fy = ffd[i, j + 1]; fz = ffd[i, j + 2]
            bfx = r00 * fx + r10 * fy + r20 * fz
            bfy = r01 * fx + r11 * fy + r21 * fz
            bfz = r02 * fx + r12 * fy + r22 * fz
            qj = meas_q[i, j]; qj1 = meas_q[i, j + 1]; qj2 = meas_q[i, j + 2]
            c1 = math.cos(qj); s1 = math.sin(qj)
            q23 = qj1 + qj2
            s2 = math.sin(qj1); c2 = math.cos(qj1)
            s23 = math.sin(q23); c23 = math.cos(q23)
            zs = -l0 - l1 * c2 - l2 * c23
            dxs2 = -l1 * c2 - l2 * c23
            dzs2 = l1 * s2 + l2 * s23
            dxs3 = -l2 * c23
            dzs3 = l2 * s23
            tau[i, j] = meas_bias[i, j] - (-c1 * zs * bfy - s1 * zs * bfz)
            d = c[C_LATERAL + leg]
            if d != 0.0:  # TrotController._torso: the hip flexion joint beside the abduction axis
                tau[i, j] -= d * (-s1 * bfy + c1 * bfz)
            tau[i, j + 1] = meas_bias[i, j + 1] - (dxs2 * bfx - s1 * dzs2 * bfy + c1 * dzs2 * bfz)
            tau[i, j + 2] = meas_bias[i, j + 2] - (dxs3 * bfx - s1 * dzs3 * bfy + c1 * dzs3 * bfz)
        # slipping: a support foot sliding faster than slip_speed_mps
        for k in range(qp_n[i]):
            leg = qp_legs[i, k]
            sx = (meas_foot[i, leg, 0] - foot_prev[i, leg, 0]) / dt
            sy = (meas_foot[i, leg, 1] - foot_prev[i, leg, 1]) / dt
            sl = sx * sx + sy * sy > slip2
            if sl and not slipping[i, leg]:
                events[i, E_SLIP] += 1
            slipping[i, leg] = sl
        for leg in range(4):
            for a in range(3):
                foot_prev[i, leg, a] = meas_foot[i, leg, a]
        # the series-elastic actuators (sim_bridge.actuators.SeriesElasticActuators.apply)
        if c[C_ACT_ON] != 0.0:
            alpha = c[C_ACT_ALPHA]
            tmax = c[C_ACT_TMAX]
            inv_v0 = c[C_ACT_INV_V0]
            for j in range(12):
                prev = act_torque[i, j]
                t = prev + alpha * (tau[i, j] - prev)
                v = meas_qd[i, j]
                if inv_v0 != 0.0 and t * v > 0.0:
                    lim = tmax * (1.0 - (v if v > 0.0 else -v) * inv_v0)
                    if lim < 0.0:
                        lim = 0.0
                    if t > lim:
                        t = lim
                    elif t < -lim:
                        t = -lim
                act_torque[i, j] = t
                ctrl[i, j] = t
        else:
            for j in range(12):
                ctrl[i, j] = tau[i, j]
        ticks[i] += 1


@njit(cache=True)
def impulses(ids, time, dt, meas_r, imp, imp_state, imp_force, imp_applied, xfrc, base_body, gphase, imp_phase):
    """ImpulseApplier.apply for every member with an impulse pending: ``imp`` rows (I_x, I_y, time,
    duration, has), ``imp_state`` (started, done, steps left). The heading is the torso rotation the
    controller measured in the previous tick (``meas_r``): in the serial loop the impulse is applied before
    the tick's kinematics, on the previous tick's ``xmat``."""
    for i in ids:
        if imp[i, 4] == 0.0 or imp_state[i, 1] != 0:
            continue
        mid = time[i] + 0.5 * dt
        if mid < imp[i, 2]:
            continue
        if mid >= imp[i, 2] + imp[i, 3]:
            xfrc[i, base_body, 0] = 0.0; xfrc[i, base_body, 1] = 0.0; xfrc[i, base_body, 2] = 0.0
            imp_state[i, 1] = 1
            continue
        if imp_state[i, 0] == 0:
            r00 = meas_r[i, 0]
            r10 = meas_r[i, 3]
            yaw = math.atan2(r10, r00)
            cc = math.cos(yaw)
            ss = math.sin(yaw)
            n_steps = max(1, round(imp[i, 3] / dt))
            scale = 1.0 / (n_steps * dt)
            imp_force[i, 0] = (cc * imp[i, 0] - ss * imp[i, 1]) * scale
            imp_force[i, 1] = (ss * imp[i, 0] + cc * imp[i, 1]) * scale
            imp_force[i, 2] = 0.0
            imp_state[i, 2] = n_steps
            imp_state[i, 0] = 1
            imp_phase[i] = gphase[i]
        if imp_state[i, 2] > 0:
            xfrc[i, base_body, 0] = imp_force[i, 0]
            xfrc[i, base_body, 1] = imp_force[i, 1]
            xfrc[i, base_body, 2] = imp_force[i, 2]
            imp_applied[i, 0] += imp_force[i, 0] * dt
            imp_applied[i, 1] += imp_force[i, 1] * dt
            imp_state[i, 2] -= 1
        else:
            xfrc[i, base_body, 0] = 0.0; xfrc[i, base_body, 1] = 0.0; xfrc[i, base_body, 2] = 0.0
            imp_state[i, 1] = 1


@njit(cache=True)
def after(ids, k, qpos, qvel, sensordata, torso_touch_adr, warning_number, bad_warnings, actuator_force, actuator,
          meas_r, meas_q, meas_qd, twist, meas_base, meas_att, cmd_target, tick, window_tick, n_ticks, cost_raw,
          failure, failure_tick, dt, next_event, first_window_event):
    """The failure test (Simulation.check_failure) and the cost of the tick (CostAccumulator.add) after
    the physics step; ``failure[i]`` gets the code of the first failure, ``failure_tick[i]`` its tick.
    Returns the number of members that ended (failed or completed)."""
    ended = 0
    for i in ids:
        t = tick[i]
        z = qpos[i, 2]
        f = F_NONE
        bad = False
        for w in bad_warnings:
            if warning_number[i, w, 1] != 0:
                bad = True
        if not math.isfinite(z) or bad:
            f = F_DIVERGED
        else:
            s = abs(qvel[i, 0]) + abs(qvel[i, 1]) + abs(qvel[i, 2])
            if not (s < k[K_MAX_V]):
                f = F_DIVERGED
            elif sensordata[i, torso_touch_adr] > k[K_TORSO_N]:
                f = F_TORSO  # without a ball in the model only the floor can press on the torso
            elif z < k[K_MIN_H]:
                f = F_LOW
            elif not (meas_r[i, 8] > k[K_UPRIGHT_R22]):
                roll = math.atan2(meas_r[i, 7], meas_r[i, 8])
                s6 = meas_r[i, 6]
                pitch = -math.asin(1.0 if s6 > 1.0 else (-1.0 if s6 < -1.0 else s6))
                if abs(roll) > k[K_TILT] or abs(pitch) > k[K_TILT]:
                    f = F_TILT
        if t == window_tick[i]:
            first_window_event[i] = next_event[i]
        if t >= window_tick[i]:
            _cost_add(i, k, dt, actuator_force, actuator, meas_q, meas_qd, twist, meas_base, meas_att,
                      cmd_target, cost_raw)
        if f != F_NONE:
            failure[i] = f
            failure_tick[i] = t
            ended += 1
        elif t + 1 >= n_ticks[i]:
            ended += 1
        tick[i] = t + 1
    return ended


@njit(cache=True)
def _cost_add(i, k, dt, actuator_force, actuator, meas_q, meas_qd, twist, meas_base, meas_att, cmd_target,
              cost_raw):
    qd_max = k[K_QD_MAX]
    p_max = k[K_P_MAX]
    energy = 0.0; over_q = 0.0; over_qd = 0.0; over_p = 0.0
    for j in range(12):
        t = actuator_force[i, actuator[j]]
        v = meas_qd[i, j]
        x = meas_q[i, j]
        power = abs(t * v)
        energy += power
        e = abs(x - k[K_CENTRE + j]) - k[K_HALF + j]
        if e > 0.0:
            over_q += e
        e = abs(v) - qd_max
        if e > 0.0:
            over_qd += e
        if power > p_max:
            over_p += power - p_max
    cost_raw[i, 0] += energy * dt
    ex = twist[i, 0] - cmd_target[i, 0]
    ey = twist[i, 1] - cmd_target[i, 1]
    ez = k[K_HIP_R] * (twist[i, 5] - cmd_target[i, 2])
    cost_raw[i, 1] += (ex * ex + ey * ey + ez * ez) * dt
    dh = (meas_base[i, 2] - 0.0) - k[K_NOMINAL_H]
    cost_raw[i, 2] += dh * dh * dt
    roll = meas_att[i, 0]
    pitch = meas_att[i, 1]
    cost_raw[i, 3] += (roll * roll + pitch * pitch) * dt
    cost_raw[i, 4] += over_q * dt
    cost_raw[i, 5] += over_qd * dt
    cost_raw[i, 6] += over_p * dt
