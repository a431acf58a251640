"""The one feature map: state messages → the foothold policy's state → the paper's X ∈ R¹².

Both the live policy node and the trainer's dataset builder (bags) go through
:func:`state_from_messages`; the 12 features themselves are defined once, in
:meth:`sim_bridge.footholds.FootholdState.features`, which the simulated controller fills directly.
So a foothold computed from messages is computed from exactly what the simulator's controller saw.

Inputs (what the sim bridge publishes, see ``elm_footstep.nodes.sim``):

- ``odom`` (nav_msgs/Odometry): pose of the base in the odom frame (z up, terrain at z = 0);
  twist in the base frame (``child_frame_id``), REP 105;
- ``gait_state`` (sensor_msgs/JointState): one entry per leg, ``name`` = the robot's leg names (LF, RF, LH,
  RH on StarlETH; any order: they are matched by name),
  ``position`` = swing phase (0..1 while the leg is planned in swing, 0 in stance),
  ``velocity`` = stance phase, ``effort`` = foot normal force (N);
- the command (v_x, v_y, ω_z) from ``cmd_vel`` (geometry_msgs/Twist or TwistStamped).

Every number is checked: a NaN, an inf, a missing leg or a wrong array length raises
:class:`StateError` (the node counts it and publishes nothing from that message).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from sim_bridge.footholds import FEATURE_NAMES, N_FEATURES, FootholdState
from sim_bridge.gait import GaitPattern
from sim_bridge.robots import RobotSpec, load_robot_spec

FEATURE_UNITS: tuple[str, ...] = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "m", "rad", "rad", "m/s", "rad/s", "")
ACTION_NAMES: tuple[str, ...] = ("foothold_x_heading_m", "foothold_y_heading_m")
ACTION_UNITS: tuple[str, ...] = ("m", "m")

__all__ = ["ACTION_NAMES", "ACTION_UNITS", "FEATURE_NAMES", "FEATURE_UNITS", "MIRROR_SIGN", "N_FEATURES",
           "RobotFrame", "StateError", "mirror_features", "mirror_action", "mirror_rows", "robot_frame",
           "state_from_fields", "state_from_messages"]



class StateError(ValueError):
    """A state message that cannot give a foothold (NaN/inf, wrong sizes, unknown leg names)."""


class RobotFrame:
    """What the state messages need from the robot that sent them: its leg names (the gait state's order),
    its abduction joints' positions in the base frame (the hips' states), its right and fore legs, and its
    gait timing (the planned stance and swing durations at the commanded speed). Read once per robot
    (:func:`robot_frame`)."""

    def __init__(self, robot: RobotSpec | str | None = None) -> None:
        from sim_bridge.config import sim_config_for
        from sim_bridge.robot import Robot, load_model

        self.spec = load_robot_spec(robot)
        model = Robot(load_model(with_ball=False, robot=self.spec), spec=self.spec)
        self.legs: list[str] = list(self.spec.legs)
        self.hip_offsets_base = np.array(model.hip_offset_base, dtype=float)
        self.hip_offsets_list = [tuple(float(v) for v in row) for row in self.hip_offsets_base]
        self.right_legs, self.fore_legs = model.right_legs, model.fore_legs
        self.gait = GaitPattern(sim_config_for(self.spec).controller.gait)


_FRAMES: dict[str, RobotFrame] = {}


def robot_frame(robot: RobotSpec | str | None = None) -> RobotFrame:
    """The :class:`RobotFrame` of ``robot`` (default: the default robot, StarlETH), built once."""
    spec = load_robot_spec(robot)
    key = str(spec.folder)
    if key not in _FRAMES:
        _FRAMES[key] = RobotFrame(spec)
    return _FRAMES[key]


def _check_finite(name: str, values: Sequence[float]) -> None:
    for v in values:
        if not math.isfinite(v):
            raise StateError(f"{name} contains NaN or inf")


def state_from_messages(odom: Any, gait_state: Any, command: Sequence[float],
                        state: FootholdState | None = None, terrain_height_m: float = 0.0,
                        gravity_mps2: float = 9.81, frame: RobotFrame | None = None) -> FootholdState:
    """Fill a :class:`FootholdState` from an Odometry, a gait-state JointState and (v_x, v_y, ω_z).

    The gait's planned stance/swing durations follow the speed adaptation law of the controller's
    gait pattern (``sim_bridge.gait``) at the commanded speed. Plain float arithmetic: this runs for
    every state message (400 Hz) in the policy node. The messages' fields go to
    :func:`state_from_fields`, which does the work.
    """
    pp = odom.pose.pose
    p, q = pp.position, pp.orientation
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    return state_from_fields(odom.header.stamp.sec + 1e-9 * odom.header.stamp.nanosec, (p.x, p.y, p.z),
                             (q.w, q.x, q.y, q.z), (lin.x, lin.y, lin.z), (ang.x, ang.y, ang.z),
                             gait_state.name, gait_state.position, gait_state.velocity, command, state,
                             terrain_height_m, gravity_mps2, frame=frame)


def state_from_fields(time_s: float, position: Sequence[float], orientation_wxyz: Sequence[float],
                      linear_body: Sequence[float], angular_body: Sequence[float], leg_names: Sequence[str],
                      swing_phase: Sequence[float], stance_phase: Sequence[float], command: Sequence[float],
                      state: FootholdState | None = None, terrain_height_m: float = 0.0,
                      gravity_mps2: float = 9.81, tick_floats: bool = False,
                      frame: RobotFrame | None = None) -> FootholdState:
    """:func:`state_from_messages` from the messages' fields themselves: the stamp (s), the odom pose
    (position, orientation w x y z) and twist (base frame), the gait state's ``name``, ``position``
    (swing phase) and ``velocity`` (stance phase), and the command. What the policy node calls with
    the fields it reads straight from the serialised messages.

    ``tick_floats``: also hand the state's hip positions and velocities, base velocity and heading to
    the policy as Python floats (:meth:`FootholdState.set_tick_floats`, the controller's fast view:
    the same numbers as the arrays); the caller clears them (``clear_tick_floats``) once it has asked
    the policy, before anything else may change the state.

    ``frame``: the robot that sent the messages (:func:`robot_frame`; default StarlETH)."""
    rf = frame if frame is not None else robot_frame()
    st = state if state is not None else FootholdState()
    st.right_legs, st.fore_legs = rf.right_legs, rf.fore_legs
    legs = rf.legs
    px, py, pz = position
    qw, qx, qy, qz = orientation_wxyz
    vbx, vby, vbz = linear_body
    wbx, wby, wbz = angular_body
    # one sum tells that all are finite (1 us, not 5): only when it does not are they checked one by one,
    # which raises naming the first that is not (or passes: finite values whose sum overflows)
    if not math.isfinite(px + py + pz + qw + qx + qy + qz + vbx + vby + vbz + wbx + wby + wbz):
        _check_finite("odom position", (px, py, pz))
        _check_finite("odom orientation", (qw, qx, qy, qz))
        _check_finite("odom linear velocity", (vbx, vby, vbz))
        _check_finite("odom angular velocity", (wbx, wby, wbz))
    if len(command) != 3:
        raise StateError(f"command must be (v_x, v_y, omega_z), got {len(command)} values")
    cvx, cvy, cwz = float(command[0]), float(command[1]), float(command[2])
    if not math.isfinite(cvx + cvy + cwz):  # as above
        _check_finite("command", (cvx, cvy, cwz))
    names = leg_names if leg_names is legs else list(leg_names)
    pos, vel = swing_phase, stance_phase
    if len(names) != 4 or len(pos) != 4 or len(vel) != 4:
        raise StateError(f"gait_state must carry 4 legs (name, position, velocity), got "
                         f"{len(names)}/{len(pos)}/{len(vel)}")
    if names == legs:
        swing, stance = [float(v) for v in pos], [float(v) for v in vel]
    else:
        try:
            order = [names.index(leg) for leg in legs]
        except ValueError:
            raise StateError(f"gait_state leg names must be {legs}, got {names}") from None
        swing, stance = [float(pos[i]) for i in order], [float(vel[i]) for i in order]
    if not math.isfinite(sum(swing) + sum(stance)):  # as above
        _check_finite("gait_state swing phase", swing)
        _check_finite("gait_state stance phase", stance)
    if min(swing) < 0 or max(swing) > 1 or min(stance) < 0 or max(stance) > 1:
        raise StateError("gait_state phases must lie in [0, 1]")

    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if not (0.5 < n < 2.0):
        raise StateError(f"odom orientation is not a unit quaternion (norm {n:.3g})")
    qw, qx, qy, qz = qw / n, qx / n, qy / n, qz / n
    r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
    vx, vy, vz = (r00 * vbx + r01 * vby + r02 * vbz, r10 * vbx + r11 * vby + r12 * vbz,
                  r20 * vbx + r21 * vby + r22 * vbz)
    wx, wy, wz = (r00 * wbx + r01 * wby + r02 * wbz, r10 * wbx + r11 * wby + r12 * wbz,
                  r20 * wbx + r21 * wby + r22 * wbz)
    hips, hip_vel = [], []
    for hx, hy, hz in rf.hip_offsets_list:
        rx, ry, rz = r00 * hx + r01 * hy + r02 * hz, r10 * hx + r11 * hy + r12 * hz, r20 * hx + r21 * hy + r22 * hz
        hips += (px + rx, py + ry, pz + rz)
        hip_vel += (vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx)

    st.time_s = time_s
    flat = [px, py, pz, vx, vy, vz, vbx, vby, vbz, wbx, wby, wbz]
    flat += swing
    flat += stance
    flat += hips
    flat += hip_vel
    # finite but huge inputs can overflow in the rotations (one sum tells that none did, as above)
    if not math.isfinite(sum(flat)) and not all(map(math.isfinite, flat)):
        raise StateError("odom values overflow (inf) in the world-frame state")
    flat += st.foot_position_world.ravel().tolist()  # not in the messages: kept as it was
    st.fill_arrays(flat)
    st.base_height_m = pz - terrain_height_m
    st.roll_rad = math.atan2(r21, r22)
    s20 = r20 if r20 < 1.0 else 1.0  # max(-1.0, min(1.0, r20)) without the builtins' calls
    st.pitch_rad = -math.asin(s20 if s20 > -1.0 else -1.0)
    st.yaw_rad = math.atan2(r10, r00)
    st.command_vx_mps, st.command_vy_mps, st.command_wz_radps = cvx, cvy, cwz
    st.in_swing[:] = [s > 0.0 for s in swing]
    speed = math.hypot(cvx, cvy)
    cycle = rf.gait.cycle_duration_s(speed)
    duty = rf.gait.duty_factor(speed)
    st.stance_duration_s = duty * cycle
    st.swing_duration_s = (1.0 - duty) * cycle
    st.terrain_height_m = terrain_height_m
    st.gravity_mps2 = gravity_mps2
    if tick_floats:
        st.set_tick_floats(([hips[i:i + 3] for i in (0, 3, 6, 9)], [hip_vel[i:i + 3] for i in (0, 3, 6, 9)],
                            vx, vy, math.cos(st.yaw_rad), math.sin(st.yaw_rad)))
    return st


# --------------------------------------------------------------- symmetry
# Left-right mirror (reflection y → −y of the sagittal plane): lateral velocity, roll rate, yaw rate,
# roll and the turning command change sign; so does the lateral foothold. Fore and hind legs share the
# model as they are: in its hip's heading frame the foothold rule of a fore and a hind leg is the same
# function of the state (the IP rule is, exactly), so the right legs are mirrored onto the left ones
# and all four feet train and query one model.
MIRROR_SIGN = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, 1, -1, 1], dtype=float)
_ROWS: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}


def mirror_rows(right_legs: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The mirror for the four legs at once (rows in leg order): multiply the (4, 12) features by the
    first and the lateral footholds (4,) by the second (read-only arrays, one pair per layout)."""
    rows = _ROWS.get(right_legs)
    if rows is None:
        f4 = np.array([MIRROR_SIGN if leg in right_legs else np.ones_like(MIRROR_SIGN) for leg in range(4)])
        y4 = np.array([-1.0 if leg in right_legs else 1.0 for leg in range(4)])
        f4.flags.writeable = y4.flags.writeable = False
        rows = _ROWS[right_legs] = (f4, y4)
    return rows


def _right(right_legs: tuple[int, ...] | None) -> tuple[int, ...]:
    return right_legs if right_legs is not None else robot_frame().right_legs


def mirror_features(x: np.ndarray, leg: int, right_legs: tuple[int, ...] | None = None) -> np.ndarray:
    """Features of ``leg`` in the left legs' frame (identity for a left leg; mirrored for a right one:
    ``right_legs``, a :class:`FootholdState`'s, default StarlETH's RF, RH)."""
    return x * MIRROR_SIGN if leg in _right(right_legs) else x


def mirror_action(a: np.ndarray, leg: int, right_legs: tuple[int, ...] | None = None) -> np.ndarray:
    """A foothold from the left legs' frame back to ``leg``'s (its own inverse)."""
    if leg in _right(right_legs):
        a = np.array(a, dtype=float)
        a[..., 1] = -a[..., 1]
    return a
