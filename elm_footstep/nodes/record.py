"""``record``: record topics from the ROS graph into a rosbag2-compatible bag (like ``ros2 bag record``).

Topics are given by name (their type is discovered from the graph) or as ``NAME:pkg/msg/Type``
(subscribed at once, type checked at start-up); an empty list records every topic seen. Messages
are stored as received (CDR), stamped with the node's clock (``use_sim_time`` honoured: log times are
then the simulated time of arrival, the header stamps plus the queueing delay; messages before the first ``/clock`` wait for it), with the
publishers' offered QoS; the subscription adapts to them as rosbag2 does (reliable only if every
publisher is, transient_local only if every one is), re-subscribing when new publishers need it. The bag is finished (MCAP summary + metadata.yaml, then renamed from
``.partial``) on SIGINT, SIGTERM or after ``max_duration_s``; chunks are flushed to disk every
``flush_period_s`` so a recorder killed outright still leaves a readable (truncated) bag. With
``tf_from_state`` it also writes ``/tf``, derived from the recorded ``/odom`` and ``/joint_states``.
``max_bag_size`` / ``max_bag_duration`` split the bag into several ``.mcap`` files, as rosbag2's do.

When a write fails (a full disk, a file-size limit) the recorder stops recording, finishes the bag
from what is on disk (the messages up to the last complete chunk; see ``elm_footstep.bags.writer``),
says so in its log and exits with code 1.
"""
from __future__ import annotations

import math

import datetime as _dt
from typing import Any, Iterable, Sequence

from elm_footstep.bags import UnknownMessageTypeError, message_class, message_definition, normalize_type_name
from elm_footstep.frames import DEFAULT_TF_RATE_HZ
from elm_footstep.nodes.common import AT_LEAST_0, NodeSpec, PERIOD_S, Param, StartupError, run_node

EXIT_WRITE_FAILED = 1  # the bag could not be written to the end (full disk): finished from what is on disk

PARAMS = (
    Param("output", "", "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    Param("topics", [], "topics to record, each 'NAME' (type from the graph) or 'NAME:pkg/msg/Type'; [] = all", str),
    Param("exclude", ["/rosout", "/parameter_events"], "topics never recorded (when recording all)", str),
    Param("discovery_period_s", 0.5, "how often the graph is searched for new topics, s", range=PERIOD_S),
    Param("max_duration_s", 0.0, "stop and finish the bag after this long, s (0 = until SIGINT/SIGTERM)", range=AT_LEAST_0),
    Param("compression", "none", "MCAP chunk compression: none, zstd or lz4"),
    Param("chunk_size", 262144, "bytes buffered per MCAP chunk", range=(1024, math.inf)),
    Param("flush_period_s", 1.0, "write the chunk in progress to disk at least this often, s (0 = only when full)", range=AT_LEAST_0),
    Param("max_bag_size", 0, "split the bag into a new .mcap file when the current one reaches this many bytes "
          "(0 = never; checked per chunk written, so a file may pass it by up to chunk_size)", range=AT_LEAST_0),
    Param("max_bag_duration", 0.0, "split the bag into a new .mcap file when its messages span this long, s (0 = never)",
          range=AT_LEAST_0),
    Param("overwrite", False, "replace an existing bag at 'output'"),
    Param("trim_padding", True, "drop bytes past a message's end, which strict readers (rosbags) reject"),
    Param("tf_from_state", False, "also write /tf (tf2_msgs/TFMessage: every link's pose by MuJoCo's kinematics, "
          "elm_footstep.frames) derived from the recorded /odom and /joint_states: for graphs where no node "
          "publishes /tf (pip-only installs have no tf2_msgs)"),
    Param("tf_rate_hz", DEFAULT_TF_RATE_HZ, "rate of the derived /tf, Hz of the states' stamps (0 = every state)", range=AT_LEAST_0),
    Param("robot", "starleth", "the robot whose /tf is derived from the states: a shipped one (starleth, go1) or a "
                               "robot folder's path"),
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


SPEC = NodeSpec(
    name="record",
    executable="record",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.record_node:Recorder",  # imported when the node is built: --help needs no rclpy
    notes="Example: record --ros-args -p output:=runs/trot -p \"topics:=['/odom','/joint_states']\"",
)


def main(argv: Sequence[str] | None = None, early_signals: list[int] | None = None) -> int:
    return run_node(SPEC, argv, early_signals)


if __name__ == "__main__":
    raise SystemExit(main())
