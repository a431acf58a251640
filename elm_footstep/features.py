"""The one feature map: state messages → the foothold policy's state → the paper's X ∈ R¹².

Both the live policy node and the trainer's dataset builder (bags) go through
:func:`state_from_messages`; the 12 features themselves are defined once, in
:meth:`sim_bridge.footholds.FootholdState.features`, which the simulated controller fills directly.
So a foothold computed from messages is computed from exactly what the simulator's controller saw.

Inputs (what the sim bridge publishes, see ``elm_footstep.nodes.sim``):

- ``odom`` (nav_msgs/Odometry): pose of the base in the odom frame (z up, terrain at z = 0);
  twist in the base frame (``child_frame_id``), REP 105;
- ``gait_state`` (sensor_msgs/JointState): one entry per leg, ``name`` = LF, RF, LH, RH,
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
from sim_bridge.gait import GaitParameters, GaitPattern
from sim_bridge.robot import LEGS

FEATURE_UNITS: tuple[str, ...] = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "m", "rad", "rad", "m/s", "rad/s", "")
ACTION_NAMES: tuple[str, ...] = ("foothold_x_heading_m", "foothold_y_heading_m")
ACTION_UNITS: tuple[str, ...] = ("m", "m")

__all__ = ["ACTION_NAMES", "ACTION_UNITS", "FEATURE_NAMES", "FEATURE_UNITS", "N_FEATURES", "LEGS", "StateError",
           "hip_offsets_base", "mirror_features", "mirror_action", "state_from_messages", "RIGHT_LEGS"]

#: Legs on the right side: the model is fitted in the left legs' frame and mirrored for these.
RIGHT_LEGS = (1, 3)


class StateError(ValueError):
    """A state message that cannot give a foothold (NaN/inf, wrong sizes, unknown leg names)."""


_HIP_OFFSETS: np.ndarray | None = None


def hip_offsets_base() -> np.ndarray:
    """(4, 3) HAA joint positions in the base frame, m, read once from the shipped MJCF."""
    global _HIP_OFFSETS
    if _HIP_OFFSETS is None:
        from sim_bridge.robot import StarlETH, load_model

        _HIP_OFFSETS = np.array(StarlETH(load_model(with_ball=False)).hip_offset_base, dtype=float)
    return _HIP_OFFSETS


def _finite(name: str, values: Sequence[float]) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise StateError(f"{name} contains NaN or inf")
    return a


def _quat_to_rot(w: float, x: float, y: float, z: float) -> np.ndarray:
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not (0.5 < n < 2.0):
        raise StateError(f"odom orientation is not a unit quaternion (norm {n:.3g})")
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


_GAIT = GaitPattern(GaitParameters())


def state_from_messages(odom: Any, gait_state: Any, command: Sequence[float],
                        state: FootholdState | None = None, terrain_height_m: float = 0.0,
                        gravity_mps2: float = 9.81) -> FootholdState:
    """Fill a :class:`FootholdState` from an Odometry, a gait-state JointState and (v_x, v_y, ω_z).

    The gait's planned stance/swing durations follow the speed adaptation law of the controller's
    gait pattern (``sim_bridge.gait``) at the commanded speed.
    """
    st = state if state is not None else FootholdState()
    p = odom.pose.pose.position
    q = odom.pose.pose.orientation
    pos = _finite("odom position", (p.x, p.y, p.z))
    quat = _finite("odom orientation", (q.w, q.x, q.y, q.z))
    tw = odom.twist.twist
    v_body = _finite("odom linear velocity", (tw.linear.x, tw.linear.y, tw.linear.z))
    w_body = _finite("odom angular velocity", (tw.angular.x, tw.angular.y, tw.angular.z))
    cmd = _finite("command", command)
    if cmd.shape != (3,):
        raise StateError(f"command must be (v_x, v_y, omega_z), got {cmd.shape[0]} values")
    names = list(gait_state.name)
    if len(names) != 4 or len(gait_state.position) != 4 or len(gait_state.velocity) != 4:
        raise StateError(f"gait_state must carry 4 legs (name, position, velocity), got "
                         f"{len(names)}/{len(gait_state.position)}/{len(gait_state.velocity)}")
    try:
        order = [names.index(leg) for leg in LEGS]
    except ValueError:
        raise StateError(f"gait_state leg names must be {list(LEGS)}, got {names}") from None
    swing = _finite("gait_state swing phase", [gait_state.position[i] for i in order])
    stance = _finite("gait_state stance phase", [gait_state.velocity[i] for i in order])
    if np.any(swing < 0) or np.any(swing > 1) or np.any(stance < 0) or np.any(stance > 1):
        raise StateError("gait_state phases must lie in [0, 1]")

    R = _quat_to_rot(*quat)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    yaw = math.atan2(R[1, 0], R[0, 0])
    v_world = R @ v_body
    w_world = R @ w_body
    hips_b = hip_offsets_base()

    st.time_s = odom.header.stamp.sec + 1e-9 * odom.header.stamp.nanosec
    st.base_position_world[:] = pos
    st.base_linear_velocity_world[:] = v_world
    st.base_linear_velocity_body[:] = v_body
    st.base_angular_velocity_body[:] = w_body
    st.base_height_m = float(pos[2] - terrain_height_m)
    st.roll_rad, st.pitch_rad, st.yaw_rad = roll, pitch, yaw
    st.command_vx_mps, st.command_vy_mps, st.command_wz_radps = (float(c) for c in cmd)
    st.swing_phase[:] = swing
    st.stance_phase[:] = stance
    st.in_swing[:] = swing > 0
    speed = math.hypot(cmd[0], cmd[1])
    cycle = _GAIT.cycle_duration_s(speed)
    duty = _GAIT.duty_factor(speed)
    st.stance_duration_s = duty * cycle
    st.swing_duration_s = (1.0 - duty) * cycle
    st.hip_position_world[:] = pos + hips_b @ R.T
    st.hip_velocity_world[:] = v_world + np.cross(w_world, hips_b @ R.T)
    st.terrain_height_m = terrain_height_m
    st.gravity_mps2 = gravity_mps2
    return st


# --------------------------------------------------------------- symmetry
# Left-right mirror (reflection y → −y of the sagittal plane): lateral velocity, roll rate, yaw rate,
# roll and the turning command change sign; so does the lateral foothold. Fore and hind legs share the
# model as they are: in its hip's heading frame the foothold rule of a fore and a hind leg is the same
# function of the state (the IP rule is, exactly), so the right legs are mirrored onto the left ones
# and all four feet train and query one model.
_MIRROR_SIGN = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1, 1, -1, 1], dtype=float)


def mirror_features(x: np.ndarray, leg: int) -> np.ndarray:
    """Features of ``leg`` in the left legs' frame (identity for LF, LH; mirrored for RF, RH)."""
    return x * _MIRROR_SIGN if leg in RIGHT_LEGS else x


def mirror_action(a: np.ndarray, leg: int) -> np.ndarray:
    """A foothold from the left legs' frame back to ``leg``'s (its own inverse)."""
    if leg in RIGHT_LEGS:
        a = np.array(a, dtype=float)
        a[..., 1] = -a[..., 1]
    return a
