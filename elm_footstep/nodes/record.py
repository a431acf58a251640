"""``record``: record topics from the ROS graph into a rosbag2-compatible bag (like ``ros2 bag record``).

Topics are given by name (their type is discovered from the graph) or as ``NAME:pkg/msg/Type``
(subscribed at once, type checked at start-up); an empty list records every topic seen. Messages
are stored as received (CDR), stamped with the node's clock (``use_sim_time`` honoured), with the
publishers' offered QoS; the subscription adapts to them as rosbag2 does (reliable only if every
publisher is, transient_local only if every one is), re-subscribing when new publishers need it. The bag is finished (MCAP summary + metadata.yaml, then renamed from
``.partial``) on SIGINT, SIGTERM or after ``max_duration_s``; chunks are flushed to disk every
``flush_period_s`` so a recorder killed outright still leaves a readable (truncated) bag.
"""
from __future__ import annotations

import datetime as _dt
from typing import Any, Iterable, Sequence

from elm_footstep.bags import BagWriter, UnknownMessageTypeError, message_class, message_definition, normalize_type_name
from elm_footstep.bags.cdr import trim_payload
from elm_footstep.bags.errors import BagError
from elm_footstep.nodes.common import NodeSpec, Param, StartupError, declare_parameters, run_node, wall_timer

PARAMS = (
    Param("output", "", "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    Param("topics", [], "topics to record, each 'NAME' (type from the graph) or 'NAME:pkg/msg/Type'; [] = all", str),
    Param("exclude", ["/rosout", "/parameter_events"], "topics never recorded (when recording all)", str),
    Param("discovery_period_s", 0.5, "how often the graph is searched for new topics, s"),
    Param("max_duration_s", 0.0, "stop and finish the bag after this long, s (0 = until SIGINT/SIGTERM)"),
    Param("compression", "none", "MCAP chunk compression: none, zstd or lz4"),
    Param("chunk_size", 262144, "bytes buffered per MCAP chunk"),
    Param("flush_period_s", 1.0, "write the chunk in progress to disk at least this often, s (0 = only when full)"),
    Param("overwrite", False, "replace an existing bag at 'output'"),
    Param("trim_padding", True, "drop bytes past a message's end, which strict readers (rosbags) reject"),
)


def parse_topic_list(entries: Sequence[str]) -> dict[str, str | None]:
    """``['/a', '/b:std_msgs/msg/String']`` -> ``{'/a': None, '/b': 'std_msgs/msg/String'}`` (validated)."""
    out: dict[str, str | None] = {}
    for entry in entries:
        name, _, type_name = str(entry).strip().partition(":")
        name = name.strip()
        if not name:
            raise StartupError(f"topic entry {entry!r} has no topic name")
        if not name.startswith("/"):
            name = "/" + name
        if type_name.strip():
            try:
                type_name = normalize_type_name(type_name.strip())
                message_class(type_name)
                message_definition(type_name)
            except UnknownMessageTypeError as exc:
                raise StartupError(f"topic {name}: {exc}") from None
            out[name] = type_name
        else:
            out[name] = None
    return out


def default_output(now: _dt.datetime | None = None) -> str:
    """ros2 bag record's default bag name."""
    now = now or _dt.datetime.now()
    return now.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def qos_dict(profile: Any) -> dict[str, Any]:
    """An rclpy QoSProfile as a rosbag2 v9 QoS dict."""
    def duration(d: Any) -> dict[str, int]:
        ns = int(getattr(d, "nanoseconds", 0))
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}

    def enum_name(value: Any) -> str:
        return str(getattr(value, "name", value)).lower()

    return {
        "history": enum_name(profile.history),
        "depth": int(profile.depth),
        "reliability": enum_name(profile.reliability),
        "durability": enum_name(profile.durability),
        "deadline": duration(profile.deadline),
        "lifespan": duration(profile.lifespan),
        "liveliness": enum_name(profile.liveliness),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def subscription_policy(offered: Iterable[dict[str, Any]]) -> tuple[str, str]:
    """(reliability, durability) a recorder should ask for, given the publishers' offered QoS.

    Like rosbag2's adaptive QoS: reliable only if every publisher is reliable (a reliable
    subscription matches no best-effort publisher), transient_local only if every one is.
    """
    profiles = list(offered)
    if not profiles:
        return "reliable", "volatile"
    reliable = all(p.get("reliability") == "reliable" for p in profiles)
    latched = all(p.get("durability") == "transient_local" for p in profiles)
    return ("reliable" if reliable else "best_effort"), ("transient_local" if latched else "volatile")


def _make_node() -> Any:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.task import Future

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
            output = self.p.output or default_output()
            try:
                self.writer = BagWriter(output, compression=self.p.compression,
                                        chunk_size=self.p.chunk_size, overwrite=self.p.overwrite)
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
            if self.writer.closed:
                return
            stamp = self.get_clock().now().nanoseconds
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

        def _flush(self) -> None:
            if self._dirty and not self.writer.closed:
                self.writer.flush()
                self._dirty = False

        def _stop(self) -> None:
            self._stop_timer.cancel()
            self.get_logger().info(f"max_duration_s {self.p.max_duration_s} reached")
            if not self.finished.done():
                self.finished.set_result(True)

        def close(self) -> None:
            """Finish the bag (also on SIGINT/SIGTERM)."""
            if self.writer.closed:
                return
            for sub in self._subs.values():
                self.destroy_subscription(sub)
            self._subs.clear()
            path = self.writer.close()
            counts = ", ".join(f"{t}: {i.message_count}" for t, i in self.writer.topics.items()) or "no messages"
            # rclpy's logger may be gone after a signal; log through it only if the context lives.
            text = f"finished bag {path} ({self.writer.message_count} messages; {counts})"
            if rclpy.ok():
                self.get_logger().info(text)
            else:
                import sys
                sys.stderr.write(f"[record] {text}\n")

    return Recorder()


SPEC = NodeSpec(
    name="record",
    executable="record",
    summary=__doc__ or "",
    params=PARAMS,
    factory=_make_node,
    graceful_stop=True,
    notes="Example: record --ros-args -p output:=runs/trot -p \"topics:=['/odom','/joint_states']\"",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
