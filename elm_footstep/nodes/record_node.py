"""The ``record`` node's rclpy class, :class:`Recorder`: subscribes raw (serialized) and appends to
one :class:`~elm_footstep.bags.BagWriter`. Its parameters, ``--help``, ``main()`` and the ROS-free
parts (topic lists, QoS adaptation) are in ``elm_footstep.nodes.record``, which imports this module
only when it builds the node.
"""
from __future__ import annotations

import collections
import struct
import sys
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future

from elm_footstep.bags import BagWriter, UnknownMessageTypeError, message_class, message_definition, normalize_type_name
from elm_footstep.bags.cdr import trim_payload
from elm_footstep.bags.errors import BagError, BagWriteError
from elm_footstep.bags.metadata import ROBOT_KEY
from elm_footstep.nodes.common import StartupError, declare_parameters, wall_timer
from elm_footstep.nodes.record import (EXIT_WRITE_FAILED, PARAMS, default_output, parse_topic_list, qos_dict,
                                       subscription_policy)

ODOM_TOPIC, JOINTS_TOPIC = "/odom", "/joint_states"  # the state /tf is derived from (tf_from_state)
SEEN_KEEP = 1000  # deliveries remembered per topic to drop repeats (_seen_before)
BEFORE_CLOCK_KEEP = 1000  # messages held under use_sim_time until the first /clock (the oldest go first)


class Recorder(Node):
    """Subscribes raw (serialized) and appends to one BagWriter."""

    def __init__(self) -> None:
        super().__init__("record")
        self.p = declare_parameters(self, PARAMS)
        self.explicit = parse_topic_list(self.p.topics)
        self.excluded = set(self.p.exclude)
        if self.p.compression not in ("none", "zstd", "lz4"):
            raise StartupError(f"parameter 'compression' must be none, zstd or lz4 (got {self.p.compression!r})")
        if self.p.chunk_size < 1024:
            raise StartupError(f"parameter 'chunk_size' must be at least 1024 bytes (got {self.p.chunk_size})")
        if self.p.max_bag_size < 0 or self.p.max_bag_duration < 0:
            raise StartupError(f"parameters 'max_bag_size' and 'max_bag_duration' must be >= 0 (got "
                               f"{self.p.max_bag_size}, {self.p.max_bag_duration})")
        output = self.p.output or default_output()
        try:
            self.writer = BagWriter(output, compression=self.p.compression,
                                    chunk_size=self.p.chunk_size, overwrite=self.p.overwrite,
                                    max_bag_size=self.p.max_bag_size, max_bag_duration_s=self.p.max_bag_duration,
                                    custom_data={ROBOT_KEY: self.p.robot})
        except (BagError, OSError, ValueError) as exc:
            raise StartupError(f"cannot create bag {output!r}: {exc}") from None
        self.finished = Future()
        self.exit_code = 0
        self._subs: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._policy: dict[str, tuple[str, str]] = {}
        self._warned: set[str] = set()
        self._trim_failed: set[str] = set()
        self._dirty = False
        # use_sim_time: messages that come before the first /clock (the latched /robot_description)
        # wait for it and are logged at its time, not at 0 (rosbag2 drops them)
        self._before_clock: collections.deque = collections.deque(maxlen=BEFORE_CLOCK_KEEP)
        self._seen: dict[str, tuple[collections.deque, set]] = {}  # _seen_before
        self._frames = None
        if self.p.tf_from_state:
            if self.explicit and not {ODOM_TOPIC, JOINTS_TOPIC} <= set(self.explicit):
                raise StartupError(f"parameter 'tf_from_state' needs {ODOM_TOPIC} and {JOINTS_TOPIC} among the topics")
            from elm_footstep.frames import StateFrames
            self._frames = StateFrames(self.p.tf_rate_hz, robot=self.p.robot)
        for topic, type_name in self.explicit.items():
            if type_name is not None:
                self._subscribe(topic, type_name)
        self._discover()
        wall_timer(self, max(self.p.discovery_period_s, 0.05), self._discover)
        if self.p.flush_period_s > 0:
            wall_timer(self, self.p.flush_period_s, self._flush)
        if self.p.max_duration_s > 0:
            self._stop_timer = wall_timer(self, self.p.max_duration_s, self._stop)
        wanted = ", ".join(self.explicit) if self.explicit else "all topics"
        self.get_logger().info(f"recording {wanted} to {self.writer.path}")

    # -- graph --
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs:
                others = [t for t in types if t != self._types[topic]]
                if others:
                    self._warn_once(f"type:{topic}", f"{topic} is also published as {others}, not "
                                    f"{self._types[topic]}; those publishers are not recorded")
                self._adapt(topic)
                continue
            if self.explicit and topic not in self.explicit:
                continue
            if not self.explicit and topic in self.excluded:
                continue
            if len(types) != 1:
                self._warn_once(topic, f"topic {topic} has several types {types}; not recorded")
                continue
            try:
                type_name = normalize_type_name(types[0])
                message_class(type_name)
                message_definition(type_name)
            except UnknownMessageTypeError as exc:
                self._warn_once(topic, f"topic {topic} not recorded: {exc}")
                continue
            self._subscribe(topic, type_name)

    def _offered(self, topic: str) -> list[dict[str, Any]]:
        return [qos_dict(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]

    def _adapt(self, topic: str) -> None:
        """Re-subscribe when the publishers now seen need another QoS (e.g. a best-effort
        publisher appeared on a topic subscribed reliable before it had any)."""
        offered = self._offered(topic)
        if offered and subscription_policy(offered) != self._policy[topic]:
            self.destroy_subscription(self._subs.pop(topic))
            self._subscribe(topic, self._types[topic])

    def _subscribe(self, topic: str, type_name: str) -> None:
        reliability, durability = subscription_policy(self._offered(topic))
        self._policy[topic] = (reliability, durability)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000,
            reliability=ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if durability == "transient_local" else DurabilityPolicy.VOLATILE,
        )
        cls = message_class(type_name)
        self._types[topic] = type_name
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda data, info, t=topic: self._on_message(t, data, info), qos, raw=True)
        self.get_logger().info(f"subscribed {topic} [{type_name}] ({reliability}, {durability})")

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # -- data --
    def _on_message(self, topic: str, data: bytes, info: Any = None) -> None:
        if self.writer.closed or self.writer.failure is not None:
            return
        if self._seen_before(topic, info):
            return
        try:
            self._record(topic, data, info)
        except BagWriteError:
            if self.writer.failure is None:
                raise
            self._write_failed()

    def _seen_before(self, topic: str, info: Any) -> bool:
        """Whether this delivery repeats one already recorded: a re-subscription (``_adapt``) to a transient
        local topic gets the publisher's history again (the latched /robot_description twice). A message is
        known by its source timestamp and publication sequence number; the last ``SEEN_KEEP`` per topic are
        remembered."""
        if not isinstance(info, dict) or not info.get("source_timestamp"):
            return False
        key = (info.get("source_timestamp"), info.get("publication_sequence_number"))
        seen = self._seen.setdefault(topic, (collections.deque(maxlen=SEEN_KEEP), set()))
        if key in seen[1]:
            return True
        if len(seen[0]) == seen[0].maxlen:
            seen[1].discard(seen[0][0])
        seen[0].append(key)
        seen[1].add(key)
        return False

    def _record(self, topic: str, data: bytes, info: Any) -> None:
        stamp = self.get_clock().now().nanoseconds
        if stamp == 0 and self.get_clock().ros_time_is_active:  # use_sim_time, no /clock yet
            self._before_clock.append((topic, data, info))
            return
        while self._before_clock:
            self._write(*self._before_clock.popleft(), stamp)
        self._write(topic, data, info, stamp)

    def _write(self, topic: str, data: bytes, info: Any, stamp: int) -> None:
        # publish time: the sender's source timestamp, as rosbag2 records it
        sent = info.get("source_timestamp") if isinstance(info, dict) else None
        if topic not in self.writer.topics:
            self.writer.add_topic(topic, self._types[topic], qos=self._offered(topic))
        if self.p.trim_padding and topic not in self._trim_failed:
            try:
                data = trim_payload(self._types[topic], self.writer.definition(topic), data)
            except (ValueError, KeyError, NotImplementedError) as exc:
                self._trim_failed.add(topic)
                self.get_logger().warning(f"{topic}: payload not trimmed ({exc}); stored as received")
        self.writer.write_serialized(topic, data, stamp, publish_time_ns=int(sent) if sent else None)
        self._dirty = True
        if self._frames is not None and topic in (ODOM_TOPIC, JOINTS_TOPIC):
            self._derive_tf(topic, data, stamp)

    def _derive_tf(self, topic: str, data: bytes, stamp: int) -> None:
        """/tf of the state this odom/joint_states message completes (``tf_from_state``), logged at
        the same receive time."""
        from elm_footstep.frames import TF_TOPIC, TF_TYPE

        try:
            if topic == JOINTS_TOPIC:
                self._frames.joint_states(data)
                return
            out = self._frames.odom(data)
        except (ValueError, struct.error) as exc:
            self._warn_once("tf_from_state", f"cannot derive /tf from {topic}: {exc}")
            return
        if out is not None:
            if TF_TOPIC not in self.writer.topics:
                self.writer.add_topic(TF_TOPIC, TF_TYPE)
            self.writer.write_serialized(TF_TOPIC, out[1], stamp)

    def _flush(self) -> None:
        if self._dirty and not self.writer.closed and self.writer.failure is None:
            try:
                self.writer.flush()
            except BagWriteError:
                if self.writer.failure is None:
                    raise
                self._write_failed()
            self._dirty = False

    def _write_failed(self) -> None:
        """A write failed (disk full, file-size limit): stop recording; close() finishes the bag."""
        exc = self.writer.failure
        self.get_logger().error(
            f"cannot write the bag {self.writer.path}: {exc.strerror or exc} (disk full or file-size limit?); "
            "recording stopped, the bag is finished with the messages already on disk")
        self.exit_code = EXIT_WRITE_FAILED
        if not self.finished.done():
            self.finished.set_result(EXIT_WRITE_FAILED)

    def _stop(self) -> None:
        self._stop_timer.cancel()
        self.get_logger().info(f"max_duration_s {self.p.max_duration_s} reached")
        if not self.finished.done():
            self.finished.set_result(True)

    def close(self) -> None:
        """Finish the bag (also on SIGINT/SIGTERM)."""
        if self.writer.closed:
            return
        while self._before_clock:  # no /clock ever came: their time is 0, the node's time
            self._write(*self._before_clock.popleft(), 0)
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        failed_before = self.writer.failure is not None
        try:
            path = self.writer.close()
        except BagWriteError as exc:
            self._say(f"the bag is not finished: {exc}", error=True)
            raise SystemExit(EXIT_WRITE_FAILED) from None
        counts = ", ".join(f"{t}: {i.message_count}" for t, i in self.writer.topics.items()) or "no messages"
        text = f"finished bag {path} ({self.writer.message_count} messages; {counts})"
        if self.writer.failure is None:
            self._say(text)
            return
        self._say(f"{text}, after a failed write ({self.writer.failure.strerror or self.writer.failure}): "
                  "messages received after its last complete chunk are lost", error=True)
        if not failed_before:  # finishing itself failed: run_node already has its exit code
            raise SystemExit(EXIT_WRITE_FAILED)

    def _say(self, text: str, error: bool = False) -> None:
        # rclpy's logger may be gone after a signal; log through it only if the context lives.
        if rclpy.ok():
            (self.get_logger().error if error else self.get_logger().info)(text)
        else:
            sys.stderr.write(f"[record] {text}\n")
