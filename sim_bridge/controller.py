"""StarlETH's onboard trot controller (Gehring et al., ICRA 2013; ethz-asl/loco), one 400 Hz tick.

Per tick: the gait pattern plans stance/swing; a leg state machine turns the plan and the measured
contacts into support legs (torque mode) and position-mode legs (swing, or a planned stance that has
not found the ground); the foothold policy gives each swing leg its foothold relative to the hip;
swing legs follow the blended swing trajectory through analytic IK and joint PD; the torso follows
virtual model control, whose wrench the contact force distribution QP spreads over the support legs;
support-leg torques are ``tau = bias - J^T f`` (``bias`` = MuJoCo's gravity + Coriolis of the legs).
Gains and rules are loco's (STARLETH.md §2); estimates are marked where no public number exists.

Call order (see :class:`sim_bridge.simulation.Simulation`): ``mujoco.mj_step1`` (kinematics at the
current state), :meth:`TrotController.update` (writes ``data.ctrl``), ``mujoco.mj_step2``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .command import CommandLimits, VelocityCommand
from .footholds import (FootholdPolicy, FootholdRecorder, FootholdState, InvertedPendulumPolicy,
                        foothold_xy_caller)
from .force_distribution import ContactForceDistribution, ForceDistributionParameters
from .gait import GaitParameters, GaitPattern
from .robot import Robot, as_rows, leg_ik


@dataclass
class VirtualModelGains:
    """loco VirtualModelController gains, heading frame: (heading, lateral, vertical) and (roll, pitch, yaw)."""

    kp_n_per_m: tuple[float, float, float] = (0.0, 640.0, 600.0)
    kd_ns_per_m: tuple[float, float, float] = (150.0, 100.0, 120.0)
    kff_ns_per_m: tuple[float, float, float] = (60.0, 0.0, 0.0)  # vertical: m g feed-forward instead
    kp_nm_per_rad: tuple[float, float, float] = (400.0, 200.0, 0.0)
    kd_nms_per_rad: tuple[float, float, float] = (6.0, 9.0, 100.0)
    kff_nms_per_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class SwingParameters:
    """Swing trajectory (loco FootPlacementStrategyInvertedPendulum) and joint PD (gains: estimate)."""

    apex_height_m: float = 0.09
    apex_phase: float = 0.5
    heading_blend_end_phase: float = 0.6  # heading weight (0,0) -> (0.6,1)
    lateral_blend_start_phase: float = 0.3  # lateral weight clamp((phi-0.3)/0.5, 0, 1)
    lateral_blend_span: float = 0.5
    kp_nm_per_rad: tuple[float, float, float] = (80.0, 80.0, 80.0)  # estimate (STARLETH.md: 40-80)
    kd_nms_per_rad: tuple[float, float, float] = (2.0, 2.0, 2.0)  # estimate (1-2)
    lost_contact_depth_m: float = 0.01  # a planned stance leg without contact reaches 1 cm down
    max_joint_velocity_radps: float = 10.0  # clamp of the feed-forward joint velocity


@dataclass
class ControllerParameters:
    """Everything the trot controller is tuned with (defaults: loco's WalkingTrotSim + estimates)."""

    control_period_s: float = 0.0025  # 400 Hz
    nominal_height_m: float = 0.41
    contact_threshold_n: float = 10.0
    late_liftoff_phase: float = 0.3
    early_touchdown_phase: float = 0.6
    stand_before_trot_s: float = 0.25  # all four legs in support before the gait starts (loads the feet)
    slip_speed_mps: float = 0.3  # estimate: a support foot sliding faster than this counts as slipping
    stance_weight_drop: tuple[float, float, float] = (0.7, 1.0, 0.15)  # CoM target weights (start, end, min)
    #: Ours, not loco's: scale the m g feed-forward by 1 / (2 duty) when the trot has flight phases
    #: (duty < 0.5 above 0 m/s), so that the support phases carry the weight over the stride and the
    #: torso does not sag by (1 - 2 duty) m g / kp_z (6 cm at 0.4 m/s).
    stride_gravity_compensation: bool = True
    #: Ours: balance the robot's centre of mass (where it is in the standing pose, read from the model:
    #: ``Robot.stand_com_offset_base``) over the support instead of the torso's origin, loco's rule (on
    #: StarlETH the two coincide by design: False keeps loco's). A torso whose CoM lies beside its
    #: origin (Go1's, 2 mm to the left) otherwise drifts sideways when told to stand.
    balance_com: bool = False
    gait: GaitParameters = field(default_factory=GaitParameters)
    vmc: VirtualModelGains = field(default_factory=VirtualModelGains)
    swing: SwingParameters = field(default_factory=SwingParameters)
    force: ForceDistributionParameters = field(default_factory=ForceDistributionParameters)
    command: CommandLimits = field(default_factory=CommandLimits)


def com_target_offset(robot: Robot, params: ControllerParameters) -> tuple[float, float]:
    """The CoM target's offset from the torso origin (heading frame, m; ``balance_com``), which the VMC's
    position error and the swing footholds take: the standing CoM's, else zero (loco's rule)."""
    if not params.balance_com:
        return (0.0, 0.0)
    ox, oy, _ = robot.stand_com_offset_base
    return (ox, oy)


def _rows_view(array: np.ndarray, index: np.ndarray):
    """A zero-argument getter of ``array[index]``: a cached strided view if ``index`` is an arithmetic
    progression (the usual MJCF layout), else a fancy-index copy per call."""
    rows = as_rows(index)
    if isinstance(rows, slice):
        view = array[rows]
        return lambda: view
    return lambda: array[rows]


def swing_offset(sw: SwingParameters, phi: float, liftoff_offset: Sequence[float], ax: float, ay: float
                 ) -> tuple[float, float, float]:
    """The swing trajectory at swing phase ``phi``: the foot target's horizontal offset from the hip
    (heading frame, m: blended from the lift-off offset to the foothold ``ax, ay``) and its height
    above the ground (m: up to the apex and back down). The one definition for the controller's
    targets and the planned paths it shows (:meth:`TrotController.planned_swing_paths`)."""
    wx = min(phi / sw.heading_blend_end_phase, 1.0)
    wy = min(max((phi - sw.lateral_blend_start_phase) / sw.lateral_blend_span, 0.0), 1.0)
    ox = (1.0 - wx) * liftoff_offset[0] + wx * ax
    oy = (1.0 - wy) * liftoff_offset[1] + wy * ay
    if phi < sw.apex_phase:
        h = sw.apex_height_m * phi / sw.apex_phase
    else:
        h = sw.apex_height_m * (1.0 - phi) / (1.0 - sw.apex_phase)
    return ox, oy, h


# leg modes (for logs): support (torque), swing (position), searching (planned stance, no contact)
SUPPORT, SWING, SEARCHING = 0, 1, 2
EVENT_NAMES = ("liftoff", "touchdown", "early_touchdown", "late_touchdown", "late_liftoff", "lost_contact",
               "slipping")


class TrotController:
    """The 400 Hz walking-trot controller of StarlETH with a pluggable foothold policy.

    The per-tick code works on Python floats and lists (one ``tolist()`` per MuJoCo array): at this
    size that is several times faster than numpy element access, and the tick must stay well under
    100 µs for the trainer's throughput (≈ 50 µs mean on this project's machine kind, loaded). numpy
    is used where it pays: the QP's matrices and the policy's state (filled when a policy first reads
    it; the IP rule reads the tick's floats instead, see ``FootholdState.set_tick_floats``).
    """

    def __init__(self, robot: Robot, params: ControllerParameters | None = None,
                 policy: FootholdPolicy | None = None) -> None:
        self.robot = robot
        self.params = params or ControllerParameters()
        self.policy = policy if policy is not None else InvertedPendulumPolicy()
        self.recorder: FootholdRecorder | None = None
        p = self.params
        self.dt = p.control_period_s
        self.gait = GaitPattern(p.gait)
        self.command = VelocityCommand(p.command)
        self.distribution = ContactForceDistribution(p.force)
        self.state = FootholdState()
        self.state.right_legs, self.state.fore_legs = robot.right_legs, robot.fore_legs
        self.state.gravity_mps2 = float(-robot.model.opt.gravity[2])
        self._g = self.state.gravity_mps2
        self.assumed_mass_kg = robot.mass_kg  # the VMC's gravity feed-forward uses this mass
        self._foot_r = robot.geometry.foot_radius_m
        geo = robot.geometry
        self._l = (geo.hip_length_m, geo.thigh_length_m, geo.shank_length_m)
        self._knee = tuple(float(k) for k in robot.knee_sign)
        #: the CoM target's offset from the torso origin (heading frame, m): see balance_com
        self._com_offset = com_target_offset(robot, p)
        self._lateral = robot.hip_lateral_m  # per leg, the hip flexion joint's signed sideways offset
        v = p.vmc
        self._kp = tuple(v.kp_n_per_m)
        self._kd = tuple(v.kd_ns_per_m)
        self._kff = tuple(v.kff_ns_per_m)
        self._kp_rot = tuple(v.kp_nm_per_rad)
        self._kd_rot = tuple(v.kd_nms_per_rad)
        self._kff_rot = tuple(v.kff_nms_per_rad)
        s = p.swing
        self._sw_kp = tuple(s.kp_nm_per_rad) * 4
        self._sw_kd = tuple(s.kd_nms_per_rad) * 4
        if not np.array_equal(robot.actuator, np.arange(12)) or not robot.model.actuator_ctrllimited.all():
            raise ValueError("expected actuators 0..11 in JOINT_NAMES order with ctrl limits")
        # views into MjData (its arrays never move), so the tick does not look them up again
        d = robot.data
        self._xmat_base = d.xmat[robot.base_body]
        self._root_q = robot.base_position
        self._root_v = robot.base_velocity
        self._ctrl = robot.torque_commands  # a view: the actuators are 0..11 (checked above)
        self._com_base = d.subtree_com[robot.base_body]
        # the rows the tick reads, as strided views where the MJCF's layout allows (no fancy-index copy)
        self._hip_view = _rows_view(d.xpos, robot.hip_body)
        self._foot_view = _rows_view(d.site_xpos, robot.foot_site)
        self._touch_view = _rows_view(d.sensordata, robot.foot_touch_adr)
        self._q_view = _rows_view(d.qpos, robot.joint_qpos)
        self._qd_view = _rows_view(d.qvel, robot.joint_dof)
        self._bias_view = _rows_view(d.qfrc_bias, robot.joint_dof)
        self._wrench = np.zeros(6)
        self._q_des = [0.0] * 12
        self._q_des_prev = [0.0] * 12
        self._have_q_des_prev = [False] * 4
        self.foot_force_des = np.zeros((4, 3))  # last QP forces (world, N), zero for non-support legs
        self._ffd_flat = self.foot_force_des.reshape(-1)  # a view
        self.mode = np.full(4, SUPPORT, dtype=np.int64)
        self._mode = [SUPPORT] * 4
        self.events = dict.fromkeys(EVENT_NAMES, 0)
        # the last tick's commanded torques and measured joint state (lists of 12, JOINT_NAMES order)
        self.torque_command = [0.0] * 12
        self.joint_positions = [0.0] * 12
        self.joint_velocities = [0.0] * 12
        #: the last tick's torso velocity in the body frame (v_x, v_y, v_z, m/s; w_x, w_y, w_z, rad/s)
        #: as floats: the numbers in state.base_linear/angular_velocity_body
        self.base_twist_body = (0.0,) * 6
        self._in_swing_written: list | None = None
        self._mode_written: list | None = None
        self.reset()

    @property
    def policy(self) -> FootholdPolicy:
        return self._policy

    @policy.setter
    def policy(self, policy: FootholdPolicy) -> None:
        self._policy = policy
        self._foothold_xy = foothold_xy_caller(policy)

    # ------------------------------------------------------------------ set-up
    def reset(self, cycle_phase: float = 0.0) -> None:
        """Start a run: gait at ``cycle_phase``, all legs support, counters cleared, policy reset."""
        self.gait.reset(cycle_phase - 1e-9)  # so that the first advance lands on cycle_phase
        self.command = VelocityCommand(self.params.command)
        self._prev_planned_stance = [True] * 4
        self._liftoff_offset = [[0.0, 0.0] for _ in range(4)]  # foot - hip at lift-off, heading frame (m)
        self._swing_foothold = [(0.0, 0.0)] * 4  # the foothold each swing heads for (hip-relative, heading frame, m)
        self._target = self.robot.foot_positions.tolist()  # position-mode targets (world)
        self._early = [False] * 4  # latched early touchdown in this swing
        self._late = [False] * 4  # late lift-off counted in this swing
        self._grounded_prev = [True] * 4
        self._slipping = [False] * 4
        self._foot_prev = [list(f) for f in self._target]
        self._have_q_des_prev = [False] * 4
        self._next_event = 0
        self.state.swing_event[:] = -1
        self.state.liftoff_time_s[:] = 0.0
        self._mode = [SUPPORT] * 4
        self.mode[:] = SUPPORT
        self.foot_force_des[:] = 0.0
        for k in self.events:
            self.events[k] = 0
        self.policy.reset()
        self._ticks = 0
        self._in_swing_written = None  # rewrite state.in_swing and mode on the first tick
        self._mode_written = None

    @property
    def next_swing_event(self) -> int:
        """Index the next lift-off will get (= number of swing events so far in this run)."""
        return self._next_event

    def planned_swing_paths(self, points: int = 12) -> list[np.ndarray | None]:
        """Per leg (LEGS order): the rest of the planned swing trajectory of a leg in swing, from its
        phase now to touchdown, as ``points`` positions (world, m) with the hip and heading where they
        are now; None for a leg not in swing. For display (the swing markers): asks no policy."""
        st, sw = self.state, self.params.swing
        cy, sy = math.cos(st.yaw_rad), math.sin(st.yaw_rad)
        ground_z = st.terrain_height_m + self._foot_r
        hips = self.robot.hip_positions
        paths: list[np.ndarray | None] = []
        for leg in range(4):
            if self._mode[leg] != SWING:
                paths.append(None)
                continue
            ax, ay = self._swing_foothold[leg]
            path = np.empty((points, 3))
            for i, phi in enumerate(np.linspace(float(self.gait.swing_phase[leg]), 1.0, points)):
                ox, oy, h = swing_offset(sw, float(phi), self._liftoff_offset[leg], ax, ay)
                path[i] = (hips[leg][0] + cy * ox - sy * oy, hips[leg][1] + sy * ox + cy * oy, ground_z + h)
            paths.append(path)
        return paths

    def set_command(self, vx_mps: float, vy_mps: float = 0.0, wz_radps: float = 0.0,
                    immediate: bool = False) -> None:
        """Velocity command target (heading frame); NaN raises, out-of-range values are clamped (warning)."""
        self.command.set(vx_mps, vy_mps, wz_radps, immediate=immediate)

    # ------------------------------------------------------------------ the tick
    def update(self, time_s: float, write_ctrl: bool = True) -> None:
        """Compute and write joint torques into ``data.ctrl`` (kinematics must be current: mj_step1).

        ``write_ctrl=False`` leaves ``data.ctrl`` alone (for a caller that writes its own actuator
        model's torques there before ``mj_step2``); the torques are in ``torque_command`` either way.
        The steps pass Python floats and lists to each other (see the class docstring).
        """
        r, base, attitude, hip, hip_vel, foot, grounded, q, qd, bias = self._measure()
        command, standing = self._command_and_gait()
        if standing:
            grounded = [True] * 4
        self._fill_policy_state(time_s, r, base, attitude, command, hip, hip_vel, foot)
        support = self._leg_state_machine(time_s, grounded, hip, hip_vel, foot, base[3], base[4],
                                          attitude[3], attitude[4])
        tau = [0.0] * 12
        self._position_mode_legs(support, r, hip, q, qd, bias, tau)
        stance_idx = [leg for leg in range(4) if support[leg]]
        ffd = self._torso(stance_idx, r, base, attitude, command, foot, q, bias, tau)
        self._detect_slip(stance_idx, foot)
        self._write_outputs(tau, ffd, q, qd, write_ctrl)

    def _measure(self) -> tuple:
        """The measured state as Python floats and lists: the torso rotation's 9 entries (row-major,
        world <- base), the base (p_x, p_y, p_z, v_x, v_y, v_z world; w_x, w_y, w_z body; w_x, w_y, w_z
        world), its attitude (roll, pitch, yaw, cos yaw, sin yaw), hip and foot positions and hip
        velocities (world, 4 rows), the feet's contact flags, joint angles, velocities and MuJoCo's
        gravity + Coriolis torques (12 each)."""
        r = self._xmat_base.tolist()
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        px, py, pz = self._root_q.tolist()
        vx, vy, vz, wbx, wby, wbz = self._root_v.tolist()
        wwx = r00 * wbx + r01 * wby + r02 * wbz
        wwy = r10 * wbx + r11 * wby + r12 * wbz
        wwz = r20 * wbx + r21 * wby + r22 * wbz
        roll = math.atan2(r21, r22)
        pitch = -math.asin(max(-1.0, min(1.0, r20)))
        yaw = math.atan2(r10, r00)
        hip = self._hip_view().tolist()
        foot = self._foot_view().tolist()
        thr = self.params.contact_threshold_n
        n0, n1, n2, n3 = self._touch_view().tolist()
        grounded = [n0 >= thr, n1 >= thr, n2 >= thr, n3 >= thr]
        hip_vel = []
        for hx, hy, hz in hip:
            rx, ry, rz = hx - px, hy - py, hz - pz
            hip_vel.append((vx + wwy * rz - wwz * ry, vy + wwz * rx - wwx * rz, vz + wwx * ry - wwy * rx))
        return (r, (px, py, pz, vx, vy, vz, wbx, wby, wbz, wwx, wwy, wwz),
                (roll, pitch, yaw, math.cos(yaw), math.sin(yaw)), hip, hip_vel, foot, grounded,
                self._q_view().tolist(), self._qd_view().tolist(), self._bias_view().tolist())

    def _command_and_gait(self) -> tuple[tuple[float, float, float], bool]:
        """Advance the smoothed command and the gait pattern by one tick; ``((v_x, v_y, w_z), standing)``:
        during the first ``stand_before_trot_s`` the command is zero, the gait holds all four legs in
        stance and (``standing``) the legs count as grounded."""
        p, gait, dt = self.params, self.gait, self.dt
        if self._ticks * dt < p.stand_before_trot_s:
            gait.hold_stance()
            return (0.0, 0.0, 0.0), True
        self.command.advance(dt)
        cvx, cvy, cwz = self.command.current
        gait.advance(dt, math.hypot(cvx, cvy))
        return (cvx, cvy, cwz), False

    def _fill_policy_state(self, time_s: float, r: list, base: tuple, attitude: tuple, command: tuple,
                           hip: list, hip_vel: list, foot: list) -> None:
        """Write this tick into the policy's :class:`FootholdState` (its arrays are filled only when a
        policy first reads them) and ``base_twist_body``."""
        st, gait = self.state, self.gait
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        px, py, pz, vx, vy, vz, wbx, wby, wbz, _, _, _ = base
        st.time_s = time_s
        vbx = r00 * vx + r10 * vy + r20 * vz
        vby = r01 * vx + r11 * vy + r21 * vz
        vbz = r02 * vx + r12 * vy + r22 * vz
        self.base_twist_body = (vbx, vby, vbz, wbx, wby, wbz)
        h0, h1, h2, h3 = hip
        v0, v1, v2, v3 = hip_vel
        f0, f1, f2, f3 = foot
        st.fill_arrays_on_access([px, py, pz, vx, vy, vz, vbx, vby, vbz, wbx, wby, wbz, *gait.swing_phase,
                                  *gait.stance_phase, *h0, *h1, *h2, *h3, *v0, *v1, *v2, *v3, *f0, *f1, *f2,
                                  *f3])
        st.base_height_m = pz - st.terrain_height_m
        st.roll_rad, st.pitch_rad, st.yaw_rad, _, _ = attitude
        st.command_vx_mps, st.command_vy_mps, st.command_wz_radps = command
        in_stance = gait.in_stance
        if in_stance != self._in_swing_written:  # the plan changes a few times a cycle
            st.in_swing[:] = [not s for s in in_stance]
            self._in_swing_written = list(in_stance)
        st.stance_duration_s = gait.stance_duration_s
        st.swing_duration_s = gait.swing_duration_s

    def _leg_state_machine(self, time_s: float, grounded: list, hip: list, hip_vel: list, foot: list,
                           vx: float, vy: float, cy: float, sy: float) -> list[bool]:
        """Each leg's mode (support, swing, searching) from the plan and the contacts, the events, and
        the position-mode targets (world): the swing trajectory towards the policy's foothold, or 1 cm
        into the ground for a planned stance leg without contact. Returns the support flags."""
        p, st = self.params, self.state
        sw = p.swing
        events = self.events
        mode = self._mode
        target = self._target
        support = [False] * 4
        in_stance, swing_phase = self.gait.in_stance, self.gait.swing_phase
        recorder = self.recorder
        record_now = recorder is not None and self._ticks % recorder.every_ticks == 0
        ground_z = st.terrain_height_m + self._foot_r
        foothold_xy = self._foothold_xy
        prev_stance, grounded_prev = self._prev_planned_stance, self._grounded_prev
        early, late = self._early, self._late
        swing_foothold = self._swing_foothold
        cox, coy = self._com_offset
        st.set_tick_floats((hip, hip_vel, vx, vy, cy, sy))  # the policy's fast view, this tick only
        try:
            for leg in range(4):
                g = grounded[leg]
                if in_stance[leg]:
                    if not prev_stance[leg]:  # planned touchdown now
                        if not early[leg]:
                            events["touchdown" if g else "late_touchdown"] += 1
                        early[leg] = False
                    elif grounded_prev[leg] and not g and mode[leg] == SUPPORT:
                        events["lost_contact"] += 1
                    if g:
                        mode[leg] = SUPPORT
                        support[leg] = True
                    else:  # late touchdown / lost contact: keep the landing point, reach 1 cm into the ground
                        mode[leg] = SEARCHING
                        target[leg][2] = ground_z - sw.lost_contact_depth_m
                    continue
                phi = swing_phase[leg]
                hl, fl = hip[leg], foot[leg]
                if prev_stance[leg]:  # planned lift-off now
                    events["liftoff"] += 1
                    st.swing_event[leg] = self._next_event
                    self._next_event += 1
                    st.liftoff_time_s[leg] = time_s
                    dx, dy = fl[0] - hl[0], fl[1] - hl[1]
                    self._liftoff_offset[leg] = [cy * dx + sy * dy, -sy * dx + cy * dy]
                    target[leg] = list(fl)
                    early[leg] = False
                    late[leg] = False
                    record_leg = recorder is not None
                else:
                    record_leg = record_now
                if early[leg] or (g and phi > p.early_touchdown_phase):
                    if not early[leg]:
                        events["early_touchdown"] += 1
                        early[leg] = True
                    if g:
                        mode[leg] = SUPPORT
                        support[leg] = True
                    else:
                        mode[leg] = SEARCHING
                        target[leg][2] = ground_z - sw.lost_contact_depth_m
                    continue
                mode[leg] = SWING
                ax, ay = foothold_xy(st, leg)
                if record_leg:
                    recorder.record(st, leg, (ax, ay))
                ax, ay = ax + cox, ay + coy  # balance_com: the footholds are the policy's beside the CoM
                swing_foothold[leg] = (ax, ay)
                ox, oy, h = swing_offset(sw, phi, self._liftoff_offset[leg], ax, ay)
                if g and phi <= p.late_liftoff_phase:
                    # still on the ground early in swing: the horizontal target stays frozen
                    if phi >= 0.1 and not late[leg]:
                        events["late_liftoff"] += 1
                        late[leg] = True
                else:
                    target[leg][0] = hl[0] + cy * ox - sy * oy
                    target[leg][1] = hl[1] + sy * ox + cy * oy
                target[leg][2] = ground_z + h
        finally:
            st.clear_tick_floats()
        self._prev_planned_stance = list(in_stance)
        self._grounded_prev = grounded
        return support

    def _position_mode_legs(self, support: list, r: list, hip: list, q: list, qd: list, bias: list,
                            tau: list) -> None:
        """Torques (into ``tau``) of the legs not in support: analytic IK of the target, joint PD with a
        finite-difference velocity feed-forward while in swing, plus gravity/Coriolis of the leg."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        mode, target = self._mode, self._target
        l0, l1, l2 = self._l
        kp, kd = self._sw_kp, self._sw_kd
        qd_max = self.params.swing.max_joint_velocity_radps
        q_des, q_prev = self._q_des, self._q_des_prev
        have_prev = self._have_q_des_prev
        knee, lateral = self._knee, self._lateral
        inv_dt = 1.0 / self.dt
        for leg in range(4):
            j = 3 * leg
            if support[leg]:
                have_prev[leg] = False
                continue
            tl, hl = target[leg], hip[leg]
            ex, ey, ez = tl[0] - hl[0], tl[1] - hl[1], tl[2] - hl[2]
            # R^T (target - hip): the target in the base frame
            q1, q2, q3 = leg_ik(r00 * ex + r10 * ey + r20 * ez, r01 * ex + r11 * ey + r21 * ez,
                                r02 * ex + r12 * ey + r22 * ez, l0, l1, l2, knee[leg], lateral[leg])
            q_des[j], q_des[j + 1], q_des[j + 2] = q1, q2, q3
            # desired joint velocity: finite difference while the leg stays in swing, else zero
            swinging = mode[leg] == SWING
            ff = swinging and have_prev[leg]
            have_prev[leg] = swinging
            for i, qi in ((j, q1), (j + 1, q2), (j + 2, q3)):
                if ff:
                    qd_des = (qi - q_prev[i]) * inv_dt
                    qd_des = qd_max if qd_des > qd_max else (-qd_max if qd_des < -qd_max else qd_des)
                else:
                    qd_des = 0.0
                tau[i] = kp[i] * (qi - q[i]) + kd[i] * (qd_des - qd[i]) + bias[i]
                q_prev[i] = qi

    def _torso(self, stance_idx: list, r: list, base: tuple, attitude: tuple, command: tuple, foot: list,
               q: list, bias: list, tau: list) -> list[float]:
        """Virtual model control -> wrench (world) about the torso origin -> force distribution over the
        support legs ``stance_idx`` -> their torques ``tau = bias - J^T f`` (into ``tau``). Returns the
        12 desired foot forces (world, N; zero for the other legs)."""
        ffd = [0.0] * 12
        if not stance_idx:
            return ffd
        wrench = self._virtual_model(r, base, attitude, command, foot)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        px, py, pz = base[0], base[1], base[2]
        l0, l1, l2 = self._l
        lateral = self._lateral
        rel = [(foot[leg][0] - px, foot[leg][1] - py, foot[leg][2] - pz) for leg in stance_idx]
        forces = self.distribution.solve_list(rel, wrench)
        for k, leg in enumerate(stance_idx):
            j = 3 * leg
            fx, fy, fz = ffd[j], ffd[j + 1], ffd[j + 2] = forces[3 * k:3 * k + 3]  # (also foot_force_des)
            # force in the base frame, then tau = bias - J_base^T f_base (analytic leg Jacobian)
            bfx = r00 * fx + r10 * fy + r20 * fz
            bfy = r01 * fx + r11 * fy + r21 * fz
            bfz = r02 * fx + r12 * fy + r22 * fz
            c1, s1 = math.cos(q[j]), math.sin(q[j])
            q23 = q[j + 1] + q[j + 2]
            s2, c2 = math.sin(q[j + 1]), math.cos(q[j + 1])
            s23, c23 = math.sin(q23), math.cos(q23)
            zs = -l0 - l1 * c2 - l2 * c23
            dxs2, dzs2 = -l1 * c2 - l2 * c23, l1 * s2 + l2 * s23
            dxs3, dzs3 = -l2 * c23, l2 * s23
            tau[j] = bias[j] - (-c1 * zs * bfy - s1 * zs * bfz)
            d = lateral[leg]
            if d != 0.0:  # the hip flexion joint d beside the abduction axis: d (-s1, c1) . (bfy, bfz) more
                tau[j] -= d * (-s1 * bfy + c1 * bfz)
            tau[j + 1] = bias[j + 1] - (dxs2 * bfx - s1 * dzs2 * bfy + c1 * dzs2 * bfz)
            tau[j + 2] = bias[j + 2] - (dxs3 * bfx - s1 * dzs3 * bfy + c1 * dzs3 * bfz)
        return ffd

    def _detect_slip(self, stance_idx: list, foot: list) -> None:
        """Count a ``slipping`` event when a support foot starts sliding over the ground faster than
        ``slip_speed_mps`` (logged only)."""
        p, dt = self.params, self.dt
        slip2 = p.slip_speed_mps * p.slip_speed_mps
        for leg in stance_idx:
            fl, prev = foot[leg], self._foot_prev[leg]
            sx, sy = (fl[0] - prev[0]) / dt, (fl[1] - prev[1]) / dt
            slipping = sx * sx + sy * sy > slip2
            if slipping and not self._slipping[leg]:
                self.events["slipping"] += 1
            self._slipping[leg] = slipping
        self._foot_prev = foot

    def _write_outputs(self, tau: list, ffd: list, q: list, qd: list, write_ctrl: bool) -> None:
        """Publish the tick: desired foot forces, torques (and ``data.ctrl``), joint state, leg modes."""
        self._ffd_flat[:] = ffd
        self.torque_command = tau
        self.joint_positions = q
        self.joint_velocities = qd
        if write_ctrl:
            self._ctrl[:] = tau  # MuJoCo clamps to the actuators' ctrlrange (|tau| <= 30 N m)
        mode = self._mode
        if mode != self._mode_written:
            self.mode[:] = mode
            self._mode_written = list(mode)
        self._ticks += 1

    def _virtual_model(self, r: list, base: tuple, attitude: tuple, command: tuple, foot: list) -> np.ndarray:
        """Desired torso wrench [F; T] (world frame, about the torso origin), loco's VMC; the arguments
        are :meth:`_measure`'s and :meth:`_command_and_gait`'s."""
        px, py, pz, vx, vy, vz, _, _, _, wwx, wwy, wwz = base
        _, _, _, cy, sy = attitude
        cvx, cvy, cwz = command
        terrain = self.state.terrain_height_m
        p = self.params
        gait = self.gait
        t0, t1, wmin = p.stance_weight_drop
        span = t1 - t0
        # horizontal CoM target: weighted mean of the feet
        wsum = tx = ty = 0.0
        for stance, ph_stance, ph_swing, f in zip(gait.in_stance, gait.stance_phase, gait.swing_phase, foot):
            if stance:
                ph = ph_stance
                w = 1.0 if ph < t0 else 1.0 + (wmin - 1.0) * min((ph - t0) / span, 1.0)
            else:
                ph = ph_swing
                w = wmin if ph < t0 else wmin + (1.0 - wmin) * min((ph - t0) / span, 1.0)
            wsum += w
            tx += w * f[0]
            ty += w * f[1]
        ex, ey = tx / wsum - px, ty / wsum - py
        ez = terrain + p.nominal_height_m - pz
        # heading-frame position error and velocity (scalars: this runs every tick)
        ox, oy = self._com_offset
        ehx, ehy = cy * ex + sy * ey - ox, -sy * ex + cy * ey - oy
        vhx, vhy = cy * vx + sy * vy, -sy * vx + cy * vy
        kpx, kpy, kpz = self._kp
        kdx, kdy, kdz = self._kd
        kffx, kffy, kffz = self._kff
        # desired velocity (cvx, cvy, 0)
        fhx = kpx * ehx + kdx * (cvx - vhx) + kffx * cvx
        fhy = kpy * ehy + kdy * (cvy - vhy) + kffy * cvy
        fhz = kpz * ez + kdz * (0.0 - vz) + kffz * 0.0
        # orientation error: rotation from the current attitude to the desired one (roll = pitch = 0,
        # yaw kept): e ~ vee(R_des R^T - R R_des^T) / 2 with R_des = Rz(yaw)
        r00, r01, r02, r10, r11, r12, r20, r21, _ = r
        m01 = cy * r10 - sy * r11
        m02 = cy * r20 - sy * r21
        m10 = sy * r00 + cy * r01
        m12 = sy * r20 + cy * r21
        ewx, ewy, ewz = 0.5 * (r12 - m12), 0.5 * (m02 - r02), 0.5 * (m10 - m01)
        erx, ery = cy * ewx + sy * ewy, -sy * ewx + cy * ewy
        whx, why = cy * wwx + sy * wwy, -sy * wwx + cy * wwy
        kprx, kpry, kprz = self._kp_rot
        kdrx, kdry, kdrz = self._kd_rot
        kffrx, kffry, kffrz = self._kff_rot
        # desired angular velocity (0, 0, cwz)
        thx = kprx * erx + kdrx * (0.0 - whx) + kffrx * 0.0
        thy = kpry * ery + kdry * (0.0 - why) + kffry * 0.0
        thz = kprz * ewz + kdrz * (cwz - wwz) + kffrz * cwz
        mg = self.assumed_mass_kg * self._g
        if p.stride_gravity_compensation:
            mg /= min(1.0, 2.0 * gait.duty)
        cx, cyy, _ = self._com_base.tolist()
        cx -= px
        cyy -= py
        w = self._wrench
        # force, then torque plus the gravity moment (c - p) x (0, 0, m g)
        w[:] = (cy * fhx - sy * fhy, sy * fhx + cy * fhy, fhz + mg,
                cy * thx - sy * thy + cyy * mg, sy * thx + cy * thy - cx * mg, thz)
        return w
