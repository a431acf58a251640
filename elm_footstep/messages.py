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
import struct
from typing import Any, Callable, Sequence

import numpy as np

from sim_bridge.robots import load_robot_spec

HEADING_FRAME = "heading"


#: The seconds a ``builtin_interfaces/Time`` stamp can carry (``sec`` is an int32; ``nanosec`` a uint32,
#: below 10^9 in a valid stamp).
STAMP_SEC_MIN, STAMP_SEC_MAX = -2**31, 2**31 - 1


def stamp_parts(t_s: float) -> tuple[int, int]:
    """(sec, nanosec) of time ``t_s`` rounded to the nanosecond; ValueError for a time no stamp can carry
    (not finite, or beyond the int32 seconds: 2147483647.9999999995 s rounds up to 2^31 s)."""
    if not math.isfinite(t_s):
        raise ValueError(f"time {t_s} s is not finite: no stamp carries it")
    sec = int(math.floor(t_s))
    nsec = int(round((t_s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    if not STAMP_SEC_MIN <= sec <= STAMP_SEC_MAX:
        raise ValueError(f"time {t_s!r} s is beyond the int32 seconds of a stamp")
    return sec, nsec


def time_msg(t_s: float) -> Any:
    """The ``builtin_interfaces/Time`` of ``t_s`` (:func:`stamp_parts`: ValueError when none carries it)."""
    from builtin_interfaces.msg import Time

    sec, nsec = stamp_parts(t_s)
    return Time(sec=sec, nanosec=nsec)


def stamp_key(stamp: Any) -> int:
    """A stamp as one integer (nanoseconds): exact, unlike the float seconds of :func:`stamp_s`."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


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
    msg.name = list(snap.leg_names)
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


class PayloadTemplate:
    """The CDR bytes of ``build(values)`` stamped ``(sec, nanosec)``, for any ``values``, made by
    refilling one serialised message in place: once a message's strings and sequence lengths are fixed,
    the numbers it carries sit at fixed offsets of its bytes, so building a message object and encoding it
    (20-60 µs each on a 2-core Xeon) becomes a copy of its numbers and its stamp (about 2 µs).

    ``build(values)`` makes the message from ``n`` numbers, each of which must land unchanged in one
    ``float64`` field (e.g. :func:`odometry` of a snapshot whose numbers are ``values``); the stamp is
    ``msg.header.stamp`` (or a Clock's ``clock``). The bytes are those of the bags' codec
    (``elm_footstep.bags.cdr``), which rclpy publishes and reads as they are. Nothing of the layout is
    written out here: the template is built from distinctive numbers and a distinctive stamp, each of which
    must be found exactly once in its bytes, and the refilled payload of other numbers is checked against
    the encoding of ``build`` of them before the template is used. RuntimeError when a message does not
    allow this (a number ``build`` transforms, or one that is not a float64 field).
    """

    _SEC, _NSEC = 0x5A5A5A5A, 0x3C3C3C3C  # a stamp no serialisation of the rest can contain
    _STAMP = struct.Struct("<iI")

    def __init__(self, build: Callable[[np.ndarray], Any], n: int) -> None:
        from elm_footstep.bags.cdr import codec_for
        from elm_footstep.bags.msgtypes import message_definition, type_name_of

        marks = 1.0e300 + np.arange(float(n)) * 1e290  # distinctive doubles, one per number
        msg = build(marks)
        #: the message's type (``pkg/msg/Type``) and its codec: the one the bags use, which writes zeros
        #: into the alignment padding (rclpy's serialisation leaves whatever was in memory there)
        self.type_name = type_name_of(msg)
        self._codec = codec_for(self.type_name, message_definition(self.type_name))
        buf = bytearray(self._encode(msg, self._SEC, self._NSEC))
        stamp = self._STAMP.pack(self._SEC, self._NSEC)
        at = [buf.find(struct.pack("<d", m)) for m in marks]
        if buf[:2] != b"\x00\x01" or buf.find(stamp) < 0 or buf.find(stamp) != buf.rfind(stamp):
            raise RuntimeError("unexpected serialisation (not little-endian CDR, or no single stamp)")
        if any(a < 4 or (a - 4) % 8 or a != buf.rfind(struct.pack("<d", m)) for a, m in zip(at, marks)):
            raise RuntimeError("a number of the message is not one aligned float64 field of its payload")
        self._buf = buf
        self._stamp_at = buf.find(stamp)
        self._doubles = np.ndarray(((len(buf) - 4) // 8,), dtype="<f8", buffer=buf, offset=4)
        self._index = (np.asarray(at, dtype=np.intp) - 4) // 8
        probe = np.random.default_rng(0).uniform(-1.0, 1.0, n)
        if self.payload(probe, 1, 2) != self._encode(build(probe), 1, 2):
            raise RuntimeError("the refilled payload differs from the serialised message")

    def _encode(self, msg: Any, sec: int, nanosec: int) -> bytes:
        stamp = msg.header.stamp if hasattr(msg, "header") else msg.clock
        stamp.sec, stamp.nanosec = sec, nanosec
        return bytes(self._codec.encode(msg))

    def payload(self, values: Any, sec: int, nanosec: int) -> bytes:
        """The serialised message of ``values`` (``n`` numbers, any shape) stamped ``(sec, nanosec)``.
        ValueError for another count of numbers, a ``sec`` outside int32 or a ``nanosec`` outside uint32."""
        try:
            self._STAMP.pack_into(self._buf, self._stamp_at, sec, nanosec)
        except struct.error as exc:
            raise ValueError(f"stamp ({sec}, {nanosec}) does not fit builtin_interfaces/Time: {exc}") from None
        count = values.size if isinstance(values, np.ndarray) else np.size(values)
        if count != self._index.size:  # (put would repeat too few numbers)
            raise ValueError(f"{count} numbers for a template of {self._index.size}")
        self._doubles.put(self._index, values)  # values of any shape, flattened
        return bytes(self._buf)


class FootholdsPayload:
    """The serialised (CDR) ``footholds`` PoseArray of :func:`footholds`, refilled in place
    (:class:`PayloadTemplate`): what the policy node publishes (``Publisher.publish`` takes bytes),
    because rclpy's conversion of a Python PoseArray for publication costs about 20 µs more than
    publishing its bytes (2-core Xeon), and what the trainer's bags store: ``payload(xy, t_s)`` is the
    serialisation of ``footholds(xy, t_s, frame_id)``.
    """

    def __init__(self, frame_id: str = HEADING_FRAME) -> None:
        self._template = PayloadTemplate(lambda v: footholds(v, 0.0, frame_id), 8)
        self.type_name = self._template.type_name

    def payload(self, xy: np.ndarray, t_s: float) -> bytes:
        """The serialised PoseArray of footholds ``xy`` (4, 2) stamped ``t_s`` (ValueError for a time no
        stamp carries, :func:`stamp_parts`)."""
        return self._template.payload(xy, *stamp_parts(t_s))

    def payload_stamped(self, xy: np.ndarray, sec: int, nanosec: int) -> bytes:
        """The same stamped exactly ``(sec, nanosec)``: the stamp of the state it answers, copied as it
        came (no float round trip, which cannot hold every stamp: 2^31 s has no room for nanoseconds in
        a double). ValueError for a ``sec`` outside int32 or a ``nanosec`` outside uint32."""
        return self._template.payload(xy, sec, nanosec)


#: The per-tick state messages of a :class:`~sim_bridge.live.TickState`: each one's builder and the
#: snapshot's numbers it carries, in the order its :class:`TickPayload` takes them.
TICK_MESSAGES: dict[str, tuple[Callable[..., Any], tuple[str, ...]]] = {
    "clock": (lambda snap: clock(snap.time_s), ()),
    "odometry": (odometry, ("base_position_world", "base_quaternion_wxyz", "base_linear_velocity_body",
                            "base_angular_velocity_body")),
    "joint_state": (joint_state, ("joint_positions", "joint_velocities", "joint_torques")),
    "imu": (imu, ("base_quaternion_wxyz", "base_angular_velocity_body", "base_linear_acceleration_body")),
    "gait_state": (gait_state, ("swing_phase", "stance_phase", "foot_normal_force_n")),
}


class TickPayload:
    """One per-tick state message (``kind``: a key of :data:`TICK_MESSAGES`) of snapshots like ``snap``
    (the same joint and leg names), serialised through a :class:`PayloadTemplate` of its builder:
    ``payload(snap)`` is the serialisation of ``odometry(snap, **frames)`` (and so on), what the sim
    bridge node publishes and the trainer's bags store each tick. ``frames``: the builder's frame ids
    (``odom_frame``, ``base_frame``, ``frame_id``). The template's snapshot has only the numbers listed in
    :data:`TICK_MESSAGES`, so a builder that reads another one fails here, not silently."""

    def __init__(self, kind: str, snap: Any, **frames: str) -> None:
        from types import SimpleNamespace

        build, fields = TICK_MESSAGES[kind]
        sizes = [np.size(getattr(snap, f)) for f in fields]
        self._fields = fields
        self._names = (tuple(snap.joint_names), tuple(snap.leg_names))

        def from_values(values: np.ndarray) -> Any:
            fake = SimpleNamespace(time_s=0.0, joint_names=self._names[0], leg_names=self._names[1])
            at = 0
            for f, n in zip(fields, sizes):
                setattr(fake, f, values[at:at + n])
                at += n
            return build(fake, **frames)

        self._template = PayloadTemplate(from_values, sum(sizes))
        self.type_name = self._template.type_name

    def payload(self, snap: Any) -> bytes:
        """The serialised message of ``snap`` (ValueError for other joint or leg names than the template's,
        or a time no stamp carries)."""
        return self.payload_stamped(snap, *stamp_parts(snap.time_s))

    def payload_stamped(self, snap: Any, sec: int, nanosec: int) -> bytes:
        """The same stamped ``(sec, nanosec)``, :func:`stamp_parts` of ``snap.time_s`` computed once by a
        caller that writes several messages of one tick."""
        if tuple(snap.joint_names) != self._names[0] or tuple(snap.leg_names) != self._names[1]:
            raise ValueError("the snapshot's joint or leg names are not those of the template")
        values = np.concatenate([np.ravel(getattr(snap, f)) for f in self._fields]) if self._fields else ()
        return self._template.payload(values, sec, nanosec)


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


def _align(offset: int, n: int) -> int:
    """``offset`` (from the start of a payload, its 4-byte encapsulation header included) aligned to
    ``n`` bytes of the CDR body, which starts after that header."""
    return 4 + (-(-(offset - 4) // n)) * n


class StateFieldReader:
    """The fields of a state's two halves, ``odom`` and ``gait_state``, read straight from their
    serialised (CDR) bytes: what the policy node does 1,000 times a second, without building a message
    object per half (the generated decoder makes about 15 objects of an Odometry and its two 36-double
    covariances, none of which the feature map reads).

    ``odom(data)`` gives ``(sec, nanosec, pose, twist)``: the stamp, ``pose`` = position x y z then
    orientation x y z w, ``twist`` = linear x y z then angular x y z (base frame). ``gait(data)`` gives
    ``(sec, nanosec, names, swing_phase, stance_phase)``. The fast path reads the numbers at offsets that
    follow from the string lengths, and only for a payload whose strings (frame ids, leg names) are byte
    for byte those of a payload the full decoder (:func:`raw_decoder`) already accepted, and which gave
    the same fields; anything else goes through the full decoder, so a malformed payload raises the same
    ``ValueError`` (``CodecError``) it always did and every field read is the one the decoder reads.
    """

    _U32 = struct.Struct("<I")
    _STAMP = struct.Struct("<iI")
    _POSE = struct.Struct("<7d")
    _TWIST = struct.Struct("<6d")
    _FOUR = struct.Struct("<4d")
    _ODOM_TAIL = (7 + 36 + 6 + 36) * 8  # pose, its covariance, twist, its covariance
    def __init__(self, legs: list[str] | None = None) -> None:
        """``legs``: the robot's leg names in its order (default: the default robot's; pass the list
        the state reader compares with, :attr:`elm_footstep.features.RobotFrame.legs`)."""
        self._LEGS = legs if legs is not None else list(load_robot_spec().legs)
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        self._decode_odom = raw_decoder(Odometry)
        self._decode_gait = raw_decoder(JointState)
        # the bytes from the frame id to the numbers (pose; swing phases) of an accepted payload, and
        # where those numbers start: a payload with the same bytes there has the same layout
        self._odom_strings, self._odom_at = b"\x00", 0  # (matches no payload: 0 bytes)
        self._gait_strings, self._gait_at = b"\x00", 0
        self.fast = 0  # halves read on the fast path (a test's and a profiler's figure)

    # -- odom --
    def _odom_layout(self, data: bytes) -> int:
        """Offset of the pose in ``data`` (-1 when the payload is too short to tell)."""
        n = len(data)
        if n < 16 or data[0] != 0 or data[1] != 1:
            return -1
        o = 16 + self._U32.unpack_from(data, 12)[0]  # after header.frame_id
        o = _align(o, 4)
        if o + 4 > n:
            return -1
        o = _align(o + 4 + self._U32.unpack_from(data, o)[0], 8)  # after child_frame_id
        return o if o + self._ODOM_TAIL <= n else -1

    def odom(self, data: bytes) -> tuple[int, int, tuple[float, ...], tuple[float, ...]]:
        at = self._odom_at
        # the same strings as an accepted payload (so the same layout), and long enough for it
        if data[12:at] == self._odom_strings and len(data) >= at + self._ODOM_TAIL and data[:2] == b"\x00\x01":
            self.fast += 1
            sec, nsec = self._STAMP.unpack_from(data, 4)
            return sec, nsec, self._POSE.unpack_from(data, at), self._TWIST.unpack_from(data, at + 43 * 8)
        at = self._odom_layout(data)
        msg = self._decode_odom(data)
        pp, tw = msg.pose.pose, msg.twist.twist
        p, q, lin, ang = pp.position, pp.orientation, tw.linear, tw.angular
        fields = (msg.header.stamp.sec, msg.header.stamp.nanosec, (p.x, p.y, p.z, q.x, q.y, q.z, q.w),
                  (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z))
        if at > 0 and fields[2:] == (self._POSE.unpack_from(data, at), self._TWIST.unpack_from(data, at + 43 * 8)):
            self._odom_strings, self._odom_at = bytes(data[12:at]), at
        return fields

    # -- gait_state --
    def _gait_layout(self, data: bytes) -> tuple[int, int]:
        """Offsets of the swing and the stance phases (-1, -1 unless 4 legs, in bounds)."""
        n = len(data)
        if n < 16 or data[0] != 0 or data[1] != 1:
            return -1, -1
        u32 = self._U32.unpack_from
        o = _align(16 + u32(data, 12)[0], 4)  # after header.frame_id: the name sequence
        if o + 4 > n:
            return -1, -1
        count = u32(data, o)[0]
        o += 4
        if count != 4:
            return -1, -1
        for _ in range(4):
            o = _align(o, 4)
            if o + 4 > n:
                return -1, -1
            o += 4 + u32(data, o)[0]
        arrays = []
        for _ in range(3):  # position, velocity, effort
            o = _align(o, 4)
            if o + 4 > n:
                return -1, -1
            count = u32(data, o)[0]
            o = _align(o + 4, 8)
            arrays.append((o, count))
            o += 8 * count
        if o > n or arrays[0][1] != 4 or arrays[1][1] != 4:
            return -1, -1
        return arrays[0][0], arrays[1][0]

    def gait(self, data: bytes) -> tuple[int, int, list[str], tuple[float, ...], tuple[float, ...]]:
        swing_at = self._gait_at
        # the same strings as an accepted payload, so the same layout up to the swing phases; then 4
        # stance phases and an effort sequence that ends within the payload
        if data[12:swing_at] == self._gait_strings and data[:2] == b"\x00\x01":
            n = len(data)
            stance_at = swing_at + 40  # 4 doubles, the stance count, 4 bytes of alignment
            if stance_at + 36 <= n and self._U32.unpack_from(data, swing_at + 32)[0] == 4:
                if stance_at + 40 + 8 * self._U32.unpack_from(data, stance_at + 32)[0] <= n:
                    self.fast += 1
                    sec, nsec = self._STAMP.unpack_from(data, 4)
                    return (sec, nsec, self._LEGS, self._FOUR.unpack_from(data, swing_at),
                            self._FOUR.unpack_from(data, stance_at))
        swing_at, stance_at = self._gait_layout(data)
        msg = self._decode_gait(data)
        fields = (msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name), tuple(msg.position),
                  tuple(msg.velocity))
        if (swing_at > 0 and fields[2] == self._LEGS and fields[3] == self._FOUR.unpack_from(data, swing_at)
                and fields[4] == self._FOUR.unpack_from(data, stance_at)):
            self._gait_strings, self._gait_at = bytes(data[12:swing_at]), swing_at
        return fields


def footholds_from_msg(msg: Any) -> tuple[np.ndarray, float]:
    """(4, 2) footholds and the stamp (s) of a ``footholds`` PoseArray; ValueError when malformed."""
    if len(msg.poses) != 4:
        raise ValueError(f"footholds must carry 4 poses (one per leg, in the robot's leg order), got {len(msg.poses)}")
    if msg.header.frame_id not in (HEADING_FRAME, ""):
        raise ValueError(f"footholds frame must be '{HEADING_FRAME}', got {msg.header.frame_id!r}")
    xy = np.array([[p.position.x, p.position.y] for p in msg.poses], dtype=float)
    if not np.all(np.isfinite(xy)):
        raise ValueError("footholds contain NaN or inf")
    return xy, stamp_s(msg.header.stamp)


def foothold_markers(points_world: np.ndarray, t_s: float, ns: str, rgba: Sequence[float],
                     frame_id: str = "odom", scale_m: float = 0.04, legs: Sequence[str] | None = None) -> Any:
    """One sphere per leg at ``points_world`` (4, 3), labelled with ``legs`` (default robot's legs by default)."""
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for i, (leg, p) in enumerate(zip(legs or load_robot_spec().legs, np.asarray(points_world, dtype=float))):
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
                  rgba: Sequence[float] = (0.2, 0.6, 1.0, 0.9), width_m: float = 0.01,
                  legs: Sequence[str] | None = None) -> Any:
    """One LINE_STRIP per leg (id = leg index, namespace ``swing_paths``): the rest of each swinging
    leg's planned trajectory (``TrotController.planned_swing_paths``, (k, 3) m in ``frame_id``);
    a leg not in swing gets a DELETE of its line."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for i, (leg, path) in enumerate(zip(legs or load_robot_spec().legs, paths)):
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
