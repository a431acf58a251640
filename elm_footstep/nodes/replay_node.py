"""The ``replay`` node's rclpy class, :class:`Replay`: opens the bag, makes the publishers and runs a
:class:`~elm_footstep.nodes.replay.Player` in a thread. Its parameters, ``--help``, ``main()`` and the
ROS-free player are in ``elm_footstep.nodes.replay``, which imports this module only when it builds
the node.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Iterator

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from elm_footstep.bags import BagError, BagReader, UnknownMessageTypeError, message_class
from elm_footstep.nodes.common import StartupError, declare_parameters, wall_timer
from elm_footstep.nodes.replay import PARAMS, Player


class Replay(Node):
    """Thin adapter: opens the bag, makes publishers, runs a Player in a thread."""

    def __init__(self) -> None:
        super().__init__("replay")
        self.p = declare_parameters(self, PARAMS)
        if not self.p.bag:
            raise StartupError("parameter 'bag' is required (e.g. --ros-args -p bag:=runs/trot)")
        if not self.p.rate > 0:
            raise StartupError(f"parameter 'rate' must be > 0 (got {self.p.rate})")
        if self.p.delay_s < 0:
            raise StartupError(f"parameter 'delay_s' must be >= 0 (got {self.p.delay_s})")
        if self.p.duration_s < 0:
            raise StartupError(f"parameter 'duration_s' must be >= 0 (got {self.p.duration_s})")
        if self.p.start_offset_s < 0:
            raise StartupError(f"parameter 'start_offset_s' must be >= 0 (got {self.p.start_offset_s})")
        try:
            self.reader = BagReader(self.p.bag, strict=False)
            available = self.reader.topics
        except BagError as exc:
            raise StartupError(f"cannot open bag {self.p.bag!r}: {exc}") from None
        selected = [t if t.startswith("/") else "/" + t for t in self.p.topics] or list(available)
        missing = [t for t in selected if t not in available]
        if missing:
            raise StartupError(f"bag {self.p.bag} has no topic(s) {missing}; it has {sorted(available)}")
        if self.p.clock and "/clock" in selected:
            # Two /clock sources would make time jump back and forth.
            selected.remove("/clock")
            self.get_logger().info("the bag's own /clock is not played: clock:=true publishes the replay's clock")
        info = self.reader.info
        if info is not None and self.p.start_offset_s * 1e9 > info.duration_ns:
            raise StartupError(f"start_offset_s {self.p.start_offset_s} is past the end of {self.p.bag} "
                               f"(duration {info.duration_ns * 1e-9:.3f} s)")
        classes: dict[str, type] = {}
        unplayable: dict[str, str] = {}
        for topic in selected:
            try:
                classes[topic] = message_class(available[topic].type)
            except UnknownMessageTypeError as exc:
                unplayable[topic] = str(exc)
        if unplayable and (self.p.topics or not classes):
            topic, why = next(iter(unplayable.items()))
            raise StartupError(f"cannot play {topic}: {why}")
        for topic, why in unplayable.items():
            # all topics: one whose type is not installed (/tf of a pip-only install: no tf2_msgs) is left out
            self.get_logger().warning(f"{topic} not played: {why}")
        self.selected = [t for t in selected if t in classes]
        self.pubs: dict[str, Any] = {}
        for topic, cls in classes.items():
            self.pubs[topic] = self.create_publisher(cls, topic, self._qos(available[topic].offered_qos_profiles))
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if self.p.clock else None
        self.finished = Future()
        self.exit_code = 0
        self._start_wall = time.monotonic()
        self.player = Player(
            self._source, self._publish, rate=self.p.rate,
            start_offset_ns=int(round(self.p.start_offset_s * 1e9)), loop=self.p.loop, delay_s=self.p.delay_s,
            duration_ns=int(round(self.p.duration_s * 1e9)) or None,
            publish_clock=self._publish_clock if self.clock_pub else None,
            clock_period_s=1.0 / max(self.p.clock_rate_hz, 1e-3),
        )
        self._thread: threading.Thread | None = None
        self._timer = wall_timer(self, 0.05, self._tick)
        self.get_logger().info(f"playing {self.p.bag}: {len(selected)} topics at rate {self.p.rate}"
                               + (" (loop)" if self.p.loop else "") + (" with /clock" if self.p.clock else ""))

    def _qos(self, offered: list[dict[str, Any]]) -> QoSProfile:
        reliable = all(p.get("reliability", "reliable") in ("reliable", 1) for p in offered)
        latched = bool(offered) and all(p.get("durability") in ("transient_local", 1) for p in offered)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.p.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )

    def _source(self) -> Iterator[tuple[str, int, bytes]]:
        for topic, _, stamp, data in self.reader.messages(self.selected, decode="raw"):
            yield topic, stamp, data
        if self.reader.damage is not None:
            self.get_logger().warning(f"bag damaged, played up to it: {self.reader.damage}")

    def _publish(self, topic: str, payload: bytes) -> None:
        self.pubs[topic].publish(payload)

    def _publish_clock(self, stamp_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self.clock_pub.publish(msg)

    def _ready(self) -> bool:
        if self.p.wait_for_subscribers_s <= 0:
            return True
        lonely = [t for t, pub in self.pubs.items() if pub.get_subscription_count() == 0]
        if lonely and time.monotonic() - self._start_wall > self.p.wait_for_subscribers_s:
            self.get_logger().warning(f"no subscriber on {lonely} after {self.p.wait_for_subscribers_s} s; "
                                      "playing anyway")
            return True
        return not lonely

    def _tick(self) -> None:
        if self._thread is None:
            if self._ready():
                self._thread = threading.Thread(target=self._play, name="replay", daemon=True)
                self._thread.start()
        elif not self._thread.is_alive() and not self.finished.done():
            self.finished.set_result(True)

    def _play(self) -> None:
        try:
            stats = self.player.run()
            self.get_logger().info(f"replay done: {stats.published} messages, {stats.loops} pass(es), "
                                   f"worst lateness {stats.max_late_s * 1e3:.1f} ms")
            self._wait_for_acks()
        except Exception as exc:  # noqa: BLE001 - reported, and the node exits non-zero
            self.get_logger().error(f"replay failed: {exc}")
            self.exit_code = 1

    def _wait_for_acks(self) -> None:
        """Let reliable subscribers acknowledge the last messages: a publisher destroyed before
        that takes its unacknowledged messages with it (rosbag2's --wait-for-all-acked)."""
        if self.p.wait_for_acked_s <= 0:
            return
        deadline = time.monotonic() + self.p.wait_for_acked_s
        for topic, pub in self.pubs.items():
            left = max(deadline - time.monotonic(), 0.0)
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                self.get_logger().warning(f"{topic}: not every message acknowledged after "
                                          f"{self.p.wait_for_acked_s} s")

    def close(self) -> None:
        self.player.stop()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
