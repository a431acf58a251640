"""The online topics' messages, built from a simulation tick and read back: one definition for the
sim bridge node, the policy node and the trainer's bags (which carry the same topics as online).

Topics and conventions (REP 103/105, SI units):

| topic | type | content |
|---|---|---|
| ``/clock`` | rosgraph_msgs/Clock | simulation time |
| ``joint_states`` | sensor_msgs/JointState | LF_HAA … RH_KFE: position (rad), velocity (rad/s), effort (N m) |
| ``odom`` | nav_msgs/Odometry | pose of ``base`` in ``odom``; twist in ``base`` (child frame); diagonal covariances (``ODOM_*_COVARIANCE``) |
| ``imu/data`` | sensor_msgs/Imu | base orientation in ``odom``, angular velocity and proper linear acceleration in ``base``; diagonal covariances (``IMU_*_COVARIANCE``) |
| ``gait_state`` | sensor_msgs/JointState | name LF, RF, LH, RH; position = swing phase, velocity = stance phase (0..1, 0 when not in that phase), effort = foot normal force (N) |
| ``footholds`` | geometry_msgs/PoseArray | 4 poses in leg order LF, RF, LH, RH: position x, y = foothold relative to the leg's hip (HAA) in the heading frame (x along the torso's heading on the ground, y left), z = 0; ``frame_id`` ``heading``; stamp = the state it answers |
| ``footholds/markers`` | visualization_msgs/MarkerArray | footholds in ``odom`` for RViz/Foxglove |
| ``footholds/swing`` | visualization_msgs/MarkerArray | the swing legs' planned trajectories (LINE_STRIP per leg) in ``odom`` |
| ``/robot_description`` | std_msgs/String | the URDF (``elm_footstep.frames``), transient local |
| ``/tf`` | tf2_msgs/TFMessage | ``odom`` → ``base``, ``odom`` → ``heading``, every link, the feet (``elm_footstep.frames``) |
| ``impulse`` | geometry_msgs/Vector3Stamped | an impulse on the torso in N s; ``frame_id`` ``base``/``heading``/empty = heading frame, ``odom``/``world`` = world |
| ``ball/pose`` | geometry_msgs/PoseStamped | the thrown ball's position in ``odom`` (published while it flies) |
| ``throw_ball`` | geometry_msgs/Vector3Stamped | the 4 kg ball's velocity (m/s; its norm is the speed); same frames as ``impulse`` |
| ``cmd_vel/applied`` | geometry_msgs/TwistStamped | the command the controller follows (``cmd_vel`` bounded to the command limits and rate-limited), heading frame, stamped with simulated time |
"""
from __future__ import annotations

import functools
import math
from typing import Any, Callable, Sequence

import numpy as np

from sim_bridge.robot import LEGS

HEADING_FRAME = "heading"


def time_msg(t_s: float) -> Any:
    from builtin_interfaces.msg import Time

    sec = int(math.floor(t_s))
    nsec = int(round((t_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=sec, nanosec=nsec)


def stamp_s(stamp: Any) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def clock(t_s: float) -> Any:
    from rosgraph_msgs.msg import Clock

    return Clock(clock=time_msg(t_s))


def joint_state(snap: Any, frame_id: str = "base", msg: Any = None) -> Any:
    """``msg``: an earlier JointState to refill (a publisher loop reuses one object per topic)."""
    if msg is None:
        from sensor_msgs.msg import JointState

        msg = JointState()
    msg.header.stamp = time_msg(snap.time_s)
    msg.header.frame_id = frame_id
    msg.name = list(snap.joint_names)
    msg.position = [float(v) for v in snap.joint_positions]
    msg.velocity = [float(v) for v in snap.joint_velocities]
    msg.effort = [float(v) for v in snap.joint_torques]
    return msg


#: 1-sigma of the published state, the diagonals of the covariances on ``odom`` and ``imu/data``. The
#: simulator's state is exact; these are nominal, small values (a well-calibrated real robot's order
#: of magnitude), nonzero because an all-zero covariance means "unknown" in nav_msgs/sensor_msgs.
POSITION_SIGMA_M = 1e-3
ORIENTATION_SIGMA_RAD = 1e-3
LINEAR_VELOCITY_SIGMA_MPS = 1e-2
ANGULAR_VELOCITY_SIGMA_RADPS = 1e-3
LINEAR_ACCELERATION_SIGMA_MPS2 = 1e-2


def _diagonal(*sigmas: float) -> list[float]:
    """Row-major covariance matrix with the variances ``sigma**2`` on its diagonal."""
    n = len(sigmas)
    return [sigmas[i] ** 2 if i == j else 0.0 for i in range(n) for j in range(n)]


ODOM_POSE_COVARIANCE = _diagonal(*(POSITION_SIGMA_M,) * 3, *(ORIENTATION_SIGMA_RAD,) * 3)
ODOM_TWIST_COVARIANCE = _diagonal(*(LINEAR_VELOCITY_SIGMA_MPS,) * 3, *(ANGULAR_VELOCITY_SIGMA_RADPS,) * 3)
IMU_ORIENTATION_COVARIANCE = _diagonal(*(ORIENTATION_SIGMA_RAD,) * 3)
IMU_ANGULAR_VELOCITY_COVARIANCE = _diagonal(*(ANGULAR_VELOCITY_SIGMA_RADPS,) * 3)
IMU_LINEAR_ACCELERATION_COVARIANCE = _diagonal(*(LINEAR_ACCELERATION_SIGMA_MPS2,) * 3)


def odometry(snap: Any, odom_frame: str = "odom", base_frame: str = "base", msg: Any = None) -> Any:
    """``msg``: an earlier Odometry to refill (its covariances are set when it is made)."""
    if msg is None:
        from nav_msgs.msg import Odometry

        msg = Odometry()
        msg.pose.covariance = ODOM_POSE_COVARIANCE
        msg.twist.covariance = ODOM_TWIST_COVARIANCE
    msg.header.stamp = time_msg(snap.time_s)
    msg.header.frame_id = odom_frame
    msg.child_frame_id = base_frame
    p, q = snap.base_position_world, snap.base_quaternion_wxyz
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in p)
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (float(v) for v in q)
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in snap.base_linear_velocity_body)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in snap.base_angular_velocity_body)
    return msg


def imu(snap: Any, frame_id: str = "base", msg: Any = None) -> Any:
    """``msg``: an earlier Imu to refill (its covariances are set when it is made)."""
    if msg is None:
        from sensor_msgs.msg import Imu

        msg = Imu()
        msg.orientation_covariance = IMU_ORIENTATION_COVARIANCE
        msg.angular_velocity_covariance = IMU_ANGULAR_VELOCITY_COVARIANCE
        msg.linear_acceleration_covariance = IMU_LINEAR_ACCELERATION_COVARIANCE
    msg.header.stamp = time_msg(snap.time_s)
    msg.header.frame_id = frame_id
    q = snap.base_quaternion_wxyz
    msg.orientation.w, msg.orientation.x, msg.orientation.y, msg.orientation.z = (float(v) for v in q)
    w, a = snap.base_angular_velocity_body, snap.base_linear_acceleration_body
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in w)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (float(v) for v in a)
    return msg


def gait_state(snap: Any, msg: Any = None) -> Any:
    if msg is None:
        from sensor_msgs.msg import JointState

        msg = JointState()
    msg.header.stamp = time_msg(snap.time_s)
    msg.name = list(LEGS)
    msg.position = [float(v) for v in snap.swing_phase]
    msg.velocity = [float(v) for v in snap.stance_phase]
    msg.effort = [float(v) for v in snap.foot_normal_force_n]
    return msg


def ball_pose(position_world: np.ndarray, t_s: float, frame_id: str = "odom") -> Any:
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.stamp = time_msg(t_s)
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in position_world)
    msg.pose.orientation.w = 1.0
    return msg


def footholds(xy: np.ndarray, t_s: float, frame_id: str = HEADING_FRAME) -> Any:
    """PoseArray of the four footholds (4, 2) relative to the hips, heading frame, leg order LF, RF, LH, RH.

    The policy node publishes the same message serialised (:class:`FootholdsPayload`).
    """
    from geometry_msgs.msg import Pose, PoseArray

    msg = PoseArray()
    msg.poses = [Pose() for _ in range(4)]
    for pose in msg.poses:
        pose.orientation.w = 1.0
    msg.header.stamp = time_msg(t_s)
    msg.header.frame_id = frame_id
    for pose, (x, y) in zip(msg.poses, np.asarray(xy, dtype=float).reshape(4, 2).tolist()):
        pose.position.x, pose.position.y = x, y
    return msg


class FootholdsPayload:
    """The serialised (CDR) ``footholds`` PoseArray of :func:`footholds`, refilled in place: what the
    policy node publishes (``Publisher.publish`` takes bytes), because rclpy's conversion of a Python
    PoseArray for publication costs about 20 µs more than publishing its bytes (2-core Xeon).

    The layout is not written out here: it is taken from rclpy's own serialisation of a template
    made by :func:`footholds` (the offsets of a distinctive stamp and of distinctive positions), so
    ``payload(xy, t_s)`` is byte for byte ``serialize_message(footholds(xy, t_s, frame_id))``.
    """

    _SEC, _NSEC = 0x5A5A5A5A, 0x3C3C3C3C  # a stamp no serialisation of the rest can contain

    def __init__(self, frame_id: str = HEADING_FRAME) -> None:
        import struct

        from rclpy.serialization import serialize_message

        marks = 1.0e300 + np.arange(8.0) * 1e290  # distinctive doubles, one per position component
        template = footholds(marks.reshape(4, 2), 0.0, frame_id)
        template.header.stamp.sec, template.header.stamp.nanosec = self._SEC, self._NSEC
        buf = bytearray(serialize_message(template))
        stamp_at = buf.find(struct.pack("<iI", self._SEC, self._NSEC))
        at = [buf.find(struct.pack("<d", m)) for m in marks]
        if buf[:2] != b"\x00\x01" or stamp_at < 0 or min(at) < 0:
            raise RuntimeError("unexpected serialisation of geometry_msgs/PoseArray (not little-endian CDR)")
        stride = at[2] - at[0]
        if any(at[2 * i] != at[0] + i * stride or at[2 * i + 1] != at[2 * i] + 8 for i in range(4)):
            raise RuntimeError("unexpected layout of the serialised PoseArray")
        self._buf = buf
        self._stamp = struct.Struct("<iI")
        self._stamp_at = stamp_at
        self._xy = np.ndarray((4, 2), dtype="<f8", buffer=buf, offset=at[0], strides=(stride, 8))

    def payload(self, xy: np.ndarray, t_s: float) -> bytes:
        """The serialised PoseArray of footholds ``xy`` (4, 2) stamped ``t_s``."""
        stamp = time_msg(t_s)
        self._stamp.pack_into(self._buf, self._stamp_at, stamp.sec, stamp.nanosec)
        self._xy[:] = xy
        return bytes(self._buf)


def raw_decoder(msg_class: type) -> Callable[[bytes], Any]:
    """Decoder of raw (serialised, CDR) payloads of ``msg_class`` into objects with the message's
    fields as attributes: what the nodes' 400 Hz subscriptions use (``raw=True``), because rclpy's own
    conversion of a received message into Python objects is the slowest step of the state → foothold
    round trip (about 50 µs for an Odometry or a PoseArray on a 2-core Xeon, against 7-13 µs here;
    ``elm_footstep.bags.cdr``, the codec generated from the message definition that the bags use).
    Every reader of these messages (``features.state_from_messages``, :func:`footholds_from_msg`)
    takes either. A malformed payload raises ``ValueError`` (``CodecError``) naming what is wrong."""
    from elm_footstep.bags.cdr import codec_for
    from elm_footstep.bags.msgtypes import message_definition, type_name_of

    name = type_name_of(msg_class)
    return functools.partial(codec_for(name, message_definition(name)).decode, ros=False)


def footholds_from_msg(msg: Any) -> tuple[np.ndarray, float]:
    """(4, 2) footholds and the stamp (s) of a ``footholds`` PoseArray; ValueError when malformed."""
    if len(msg.poses) != 4:
        raise ValueError(f"footholds must carry 4 poses (LF, RF, LH, RH), got {len(msg.poses)}")
    if msg.header.frame_id not in (HEADING_FRAME, ""):
        raise ValueError(f"footholds frame must be '{HEADING_FRAME}', got {msg.header.frame_id!r}")
    xy = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=float)
    if not np.all(np.isfinite(xy)):
        raise ValueError("footholds contain NaN or inf")
    return xy, stamp_s(msg.header.stamp)


def foothold_markers(points_world: np.ndarray, t_s: float, ns: str, rgba: Sequence[float],
                     frame_id: str = "odom", scale_m: float = 0.04) -> Any:
    """One sphere per leg at ``points_world`` (4, 3)."""
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for i, (leg, p) in enumerate(zip(LEGS, np.asarray(points_world, dtype=float))):
        m = Marker()
        m.header.stamp = time_msg(t_s)
        m.header.frame_id = frame_id
        m.ns = ns
        m.id = i
        m.type = Marker.SPHERE
        m.action = Marker.ADD
        m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = scale_m
        m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
        m.text = leg
        arr.markers.append(m)
    return arr


def swing_markers(paths: Sequence[np.ndarray | None], t_s: float, frame_id: str = "odom",
                  rgba: Sequence[float] = (0.2, 0.6, 1.0, 0.9), width_m: float = 0.01) -> Any:
    """One LINE_STRIP per leg (id = leg index, namespace ``swing_paths``): the rest of each swinging
    leg's planned trajectory (``TrotController.planned_swing_paths``, (k, 3) m in ``frame_id``);
    a leg not in swing gets a DELETE of its line."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for i, (leg, path) in enumerate(zip(LEGS, paths)):
        m = Marker()
        m.header.stamp = time_msg(t_s)
        m.header.frame_id = frame_id
        m.ns = "swing_paths"
        m.id = i
        m.text = leg
        if path is None:
            m.action = Marker.DELETE
        else:
            m.type = Marker.LINE_STRIP
            m.action = Marker.ADD
            m.pose.orientation.w = 1.0
            m.scale.x = width_m
            m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
            m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in np.asarray(path, dtype=float)]
        arr.markers.append(m)
    return arr


def vector_in_heading(msg: Any, yaw_rad: float) -> tuple[float, float, float]:
    """A Vector3Stamped (impulse, ball velocity) in the heading frame; ValueError on NaN or an unknown frame."""
    v = (msg.vector.x, msg.vector.y, msg.vector.z)
    if not all(math.isfinite(c) for c in v):
        raise ValueError("vector contains NaN or inf")
    frame = msg.header.frame_id
    if frame in ("", "base", HEADING_FRAME):
        return v
    if frame in ("odom", "world"):
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        return (c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2])
    raise ValueError(f"unknown frame {frame!r} (use 'base', 'heading' or 'odom')")
