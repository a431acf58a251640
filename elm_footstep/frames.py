"""The robot as ROS tools see it, on every install route: ``/robot_description`` and ``/tf``.

``/robot_description`` (std_msgs/String, transient local) carries the URDF that
``sim_bridge.description`` generates from the MJCF. ``/tf`` (tf2_msgs/TFMessage) carries MuJoCo's
poses of every link (``sim_bridge.description.FrameTree``): ``odom -> base``, ``odom -> heading``,
each joint's link and the feet. :class:`TfPayload` serialises a TFMessage with the package's own
CDR layout (its ``.msg`` text is bundled: ``tf2_msgs`` has no PyPI wheel), so the same bytes serve
every route: published by the sim bridge where ``tf2_msgs`` is installed (a full ROS install;
rclpy publishes serialised bytes as they are), and, where it is not, written into bags by the
recorder and served live by the viewer, both from the published state (:class:`StateFrames`:
``odom`` + ``joint_states`` of the same stamp). No rclpy import at module level.
"""
from __future__ import annotations

import functools
import math
import struct
from types import SimpleNamespace
from typing import Any, Sequence

import numpy as np

from sim_bridge.description import FrameTree, urdf_from_model

ROBOT_DESCRIPTION_TOPIC = "/robot_description"
ROBOT_DESCRIPTION_TYPE = "std_msgs/msg/String"
TF_TOPIC = "/tf"
TF_TYPE = "tf2_msgs/msg/TFMessage"
#: Default rate of ``/tf`` (Hz of simulated time): every 8th state at 400 Hz. Viewers interpolate
#: between transforms; the 400 Hz state path stays as cheap as it was (see the README's measurements).
DEFAULT_TF_RATE_HZ = 50.0


@functools.lru_cache(maxsize=None)
def robot_urdf(robot: str | None = None) -> str:
    """The URDF of a robot (a shipped robot's name or a folder; default StarlETH), generated once per
    process from its MJCF."""
    return urdf_from_model(robot=robot)


def tf_message_class() -> type | None:
    """``tf2_msgs.msg.TFMessage`` where it is installed (a full ROS install), else None (pip-only)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def cdr_stamp_ns(payload: bytes) -> int:
    """The header stamp (ns) of a serialised message whose first field is a ``std_msgs/Header``
    (Odometry, JointState, ...): read in place, nothing decoded."""
    sec, nsec = struct.unpack_from("<iI", payload, 4)
    return sec * 1_000_000_000 + nsec


class TfPayload:
    """The serialised TFMessage of a :class:`FrameTree`'s edges, refilled in place.

    The frame names are fixed, so the CDR layout is too: it is taken once from the package's codec
    (``elm_footstep.bags.cdr``) on a template with distinctive values, and every payload writes the
    stamps and the 7 numbers of each transform at their offsets (no per-field Python objects).
    """

    _SEC, _NSEC = 0x5A5A5A5A, 0x3C3C3C3C

    def __init__(self, parents: Sequence[str], children: Sequence[str]) -> None:
        from elm_footstep.bags.cdr import codec_for
        from elm_footstep.bags.msgtypes import message_definition

        self.codec = codec_for(TF_TYPE, message_definition(TF_TYPE))
        n = len(children)
        marks = 1.0e300 + np.arange(7.0 * n) * 1e290  # one distinctive double per number

        def vec(*v: float) -> SimpleNamespace:
            return SimpleNamespace(**dict(zip("xyzw", v)))
        template = SimpleNamespace(transforms=[SimpleNamespace(
            header=SimpleNamespace(stamp=SimpleNamespace(sec=self._SEC, nanosec=self._NSEC), frame_id=parent),
            child_frame_id=child,
            transform=SimpleNamespace(translation=vec(*marks[7 * i:7 * i + 3]),
                                      rotation=vec(*marks[7 * i + 3:7 * i + 7])))
            for i, (parent, child) in enumerate(zip(parents, children))])
        buf = bytearray(self.codec.encode(template))
        at = np.array([buf.find(struct.pack("<d", m)) for m in marks])
        stamps = []
        start = 0
        for _ in range(n):
            start = buf.find(struct.pack("<iI", self._SEC, self._NSEC), start)
            stamps.append(start)
            start += 8
        if min(at) < 0 or min(stamps) < 0 or np.any((at - 4) % 8) or any((s - 4) % 4 for s in stamps):
            raise RuntimeError("unexpected CDR layout of tf2_msgs/TFMessage")
        self._buf = buf
        self._f64 = np.ndarray(((len(buf) - 4) // 8,), dtype="<f8", buffer=buf, offset=4)
        self._u32 = np.ndarray(((len(buf) - 4) // 4,), dtype="<u4", buffer=buf, offset=4)
        self._at = (at - 4) // 8
        stamps_at = (np.array(stamps) - 4) // 4
        self._sec_at, self._nsec_at = stamps_at, stamps_at + 1
        self._xyzw = np.zeros((n, 7))

    def payload(self, t_s: float, translations: np.ndarray, rotations_wxyz: np.ndarray) -> bytes:
        """The TFMessage of the edges at stamp ``t_s`` (translations (n, 3) m, rotations (n, 4) w, x, y, z)."""
        sec = int(math.floor(t_s))
        nsec = int(round((t_s - sec) * 1e9))
        if nsec >= 1_000_000_000:
            sec, nsec = sec + 1, nsec - 1_000_000_000
        self._u32[self._sec_at] = sec & 0xFFFFFFFF
        self._u32[self._nsec_at] = nsec
        v = self._xyzw
        v[:, 0:3] = translations
        v[:, 3:6] = rotations_wxyz[:, 1:4]
        v[:, 6] = rotations_wxyz[:, 0]
        self._f64[self._at] = v.ravel()
        return bytes(self._buf)


class RobotFrames:
    """``/tf`` payloads of the robot for a state: a :class:`FrameTree` and its :class:`TfPayload`."""

    def __init__(self, odom_frame: str = "odom", base_frame: str = "base", robot: str | None = None) -> None:
        self.tree = FrameTree(odom_frame=odom_frame, base_frame=base_frame, robot=robot)
        self.encoder = TfPayload(self.tree.parents, self.tree.children)

    def payload(self, t_s: float, base_position: np.ndarray, base_quaternion_wxyz: np.ndarray,
                joint_positions: np.ndarray) -> bytes:
        t, r = self.tree.compute(base_position, base_quaternion_wxyz, joint_positions)
        return self.encoder.payload(t_s, t, r)


class StateFrames:
    """``/tf`` from the published state, for the routes where no node publishes it (pip-only: no
    ``tf2_msgs``): feed it the raw ``joint_states`` and ``odom`` payloads as they arrive; the odom
    of a state whose joint_states came already (the sim bridge publishes them first) yields the
    TFMessage payload, at most ``rate_hz`` (simulated time; 0 = every state)."""

    def __init__(self, rate_hz: float = DEFAULT_TF_RATE_HZ, odom_frame: str = "odom", base_frame: str = "base",
                 robot: str | None = None) -> None:
        from elm_footstep.messages import raw_decoder
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        self.frames = RobotFrames(odom_frame, base_frame, robot)
        self.period_ns = int(round(1e9 / rate_hz)) if rate_hz > 0 else 0
        self._decode_odom = raw_decoder(Odometry)
        self._decode_joints = raw_decoder(JointState)
        self._joints: tuple[int, bytes] | None = None
        self._order: tuple[tuple[str, ...], np.ndarray] | None = None
        self._next_ns: int | None = None

    def joint_states(self, payload: bytes) -> None:
        self._joints = (cdr_stamp_ns(payload), payload)

    def odom(self, payload: bytes) -> tuple[int, bytes] | None:
        """(stamp ns, TFMessage payload) when this odometry completes a state that is due, else None."""
        stamp = cdr_stamp_ns(payload)
        if self._joints is None or self._joints[0] != stamp:
            return None
        if self._next_ns is not None and stamp < self._next_ns and stamp >= self._next_ns - 2 * self.period_ns:
            return None  # not due yet (a stamp far before the schedule: a new run or a replay restart)
        self._next_ns = stamp + self.period_ns
        odom = self._decode_odom(payload)
        joints = self._decode_joints(self._joints[1])
        q = self._joint_positions(joints)
        if q is None:
            return None
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        return stamp, self.frames.payload(stamp * 1e-9, np.array([p.x, p.y, p.z]), np.array([o.w, o.x, o.y, o.z]), q)

    def _joint_positions(self, msg: Any) -> np.ndarray | None:
        names = tuple(msg.name)
        if self._order is None or self._order[0] != names:
            joints = self.frames.tree.joint_names
            if set(joints) - set(names) or len(msg.position) != len(names):
                return None
            self._order = (names, np.array([names.index(n) for n in joints], dtype=np.intp))
        return np.asarray(msg.position, dtype=float)[self._order[1]]


def robot_description_message(robot: str | None = None) -> Any:
    """The ``/robot_description`` message (std_msgs/String with ``robot``'s URDF; default StarlETH)."""
    from std_msgs.msg import String

    return String(data=robot_urdf(robot))


__all__ = ["DEFAULT_TF_RATE_HZ", "ROBOT_DESCRIPTION_TOPIC", "ROBOT_DESCRIPTION_TYPE", "RobotFrames", "StateFrames",
           "TF_TOPIC", "TF_TYPE", "TfPayload", "cdr_stamp_ns", "robot_description_message", "robot_urdf",
           "tf_message_class"]
