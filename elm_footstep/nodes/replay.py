"""``replay``: play a bag onto its topics with the original timing (like ``ros2 bag play``).

Messages are published serialized, exactly as stored, each at ``start + (t - t0 - start_offset) / rate``
on the wall clock, where ``t0`` is the bag's first timestamp. Options: ``rate`` factor,
``start_offset_s`` into the bag, ``duration_s``, ``loop``, a ``topics`` selection and ``/clock`` publication
(``clock: true``) carrying the bag's time, so nodes with ``use_sim_time`` follow the replay.
A truncated bag plays up to its damage, then a warning names the file and byte offset.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Sequence

from elm_footstep.nodes.common import AT_LEAST_0, AT_LEAST_1, NodeSpec, PERIOD_S, Param, run_node

PARAMS = (
    Param("bag", "", "bag to play: a rosbag2 directory (metadata.yaml + .mcap) or a lone .mcap file"),
    Param("rate", 1.0, "playback speed factor (2.0 = twice as fast)"),
    Param("start_offset_s", 0.0, "skip this much of the bag's beginning, s", range=AT_LEAST_0),
    Param("duration_s", 0.0, "play only this much of the bag after the start offset, s (0 = to the end)", range=AT_LEAST_0),
    Param("loop", False, "play again from the start offset when the bag ends"),
    Param("topics", [], "topics to play; [] = all topics of the bag", str),
    Param("clock", False, "publish /clock (rosgraph_msgs/Clock) with the bag's time"),
    Param("clock_rate_hz", 100.0, "how often /clock is published while playing, Hz", range=PERIOD_S),
    Param("wait_for_subscribers_s", 0.0, "before playing, wait up to this long for a subscriber on every played topic, s", range=AT_LEAST_0),
    Param("delay_s", 0.0, "sleep this long before each pass (after the wait for subscribers), s", range=AT_LEAST_0),
    Param("queue_depth", 100, "publisher history depth", range=AT_LEAST_1),
    Param("wait_for_acked_s", 2.0, "when playing ends, wait up to this long for reliable subscribers to acknowledge "
          "every message before the node exits, s (0 = don't wait)", range=AT_LEAST_0),
)


@dataclass
class PlayStats:
    """What a player did: messages published, loops completed, worst lateness seen."""

    published: int = 0
    loops: int = 0
    max_late_s: float = 0.0


class Player:
    """Publishes a stream of (topic, timestamp_ns, payload) with the original spacing; no ROS inside.

    Args:
        source: called once per pass, returns the pass's messages in file order.
        publish: ``publish(topic, payload)``.
        rate: speed factor (> 0).
        start_offset_ns: skip messages before ``first_timestamp + start_offset_ns``.
        duration_ns: end a pass after this much bag time past the offset (None: at the end).
        loop: repeat passes until stopped.
        delay_s: wall time to wait before each pass.
        publish_clock: ``publish_clock(bag_time_ns)`` at ``clock_period_s`` (None: no clock).
        now, sleep: the wall clock (s) and sleeper, replaceable in tests.
    """

    def __init__(
        self,
        source: Callable[[], Iterable[tuple[str, int, Any]]],
        publish: Callable[[str, Any], None],
        *,
        rate: float = 1.0,
        start_offset_ns: int = 0,
        duration_ns: int | None = None,
        loop: bool = False,
        delay_s: float = 0.0,
        publish_clock: Callable[[int], None] | None = None,
        clock_period_s: float = 0.01,
        now: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] | None = None,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"rate must be > 0 (got {rate})")
        if delay_s < 0:
            raise ValueError(f"delay must be >= 0 (got {delay_s} s)")
        if start_offset_ns < 0:
            raise ValueError(f"start offset must be >= 0 (got {start_offset_ns} ns)")
        if duration_ns is not None and duration_ns <= 0:
            raise ValueError(f"duration must be > 0 (got {duration_ns} ns)")
        self.duration_ns = duration_ns
        self.source, self.publish, self.rate = source, publish, float(rate)
        self.start_offset_ns, self.loop, self.delay_s = int(start_offset_ns), loop, float(delay_s)
        self.publish_clock, self.clock_period_s = publish_clock, float(clock_period_s)
        self.now = now
        self._stop = threading.Event()
        self.sleep = sleep or (lambda s: self._stop.wait(s))
        self.stats = PlayStats()

    def stop(self) -> None:
        self._stop.set()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def _clock(self, bag_time_ns: int) -> None:
        """Publish /clock, never backwards within a pass."""
        bag_time_ns = max(bag_time_ns, self._last_clock)
        self._last_clock = bag_time_ns
        self.publish_clock(bag_time_ns)

    def _wait_until(self, due: float, stamp: int, bag_time: Callable[[float], int]) -> None:
        """Sleep until wall time ``due`` (the message stamped ``stamp``), publishing /clock on the way."""
        while not self._stop.is_set():
            now = self.now()
            if self.publish_clock is not None:
                next_tick = self._next_clock
                if next_tick <= now:
                    self._clock(min(bag_time(now), stamp))
                    self._next_clock = max(next_tick + self.clock_period_s, now)
                    continue
                wake = min(due, next_tick)
            else:
                wake = due
            if wake <= now:
                if due <= now:
                    return
                continue
            self.sleep(wake - now)

    def run(self) -> PlayStats:
        """Play until the source is exhausted (or forever with ``loop``) or :meth:`stop`."""
        while not self._stop.is_set():
            if self.delay_s > 0:
                self.sleep(self.delay_s)
                if self._stop.is_set():
                    break
            played = self._one_pass()
            self.stats.loops += 1
            if not self.loop or not played:
                break
        return self.stats

    def _one_pass(self) -> int:
        played = 0
        messages: Iterator[tuple[str, int, Any]] = iter(self.source())
        t0: int | None = None
        wall0 = 0.0
        self._next_clock = self.now()
        self._last_clock = 0

        def bag_time(wall: float) -> int:  # integer ns: float64 cannot hold epoch ns exactly
            return t0 + self.start_offset_ns + int(round((wall - wall0) * self.rate * 1e9)) if t0 is not None else 0

        for topic, stamp, payload in messages:
            if self._stop.is_set():
                break
            if t0 is None:
                t0, wall0 = stamp, self.now()
            offset = stamp - t0 - self.start_offset_ns
            if offset < 0:
                continue
            if self.duration_ns is not None and offset > self.duration_ns:
                break
            due = wall0 + offset * 1e-9 / self.rate
            self._wait_until(due, stamp, bag_time)
            if self._stop.is_set():
                break
            late = self.now() - due
            self.stats.max_late_s = max(self.stats.max_late_s, late)
            if self.publish_clock is not None:
                self._clock(stamp)
            self.publish(topic, payload)
            played += 1
            self.stats.published += 1
        return played


SPEC = NodeSpec(
    name="replay",
    executable="replay",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.replay_node:Replay",  # imported when the node is built: --help needs no rclpy
    notes="Example: replay --ros-args -p bag:=runs/trot -p rate:=0.5 -p clock:=true",
)


def main(argv: Sequence[str] | None = None, early_signals: list[int] | None = None) -> int:
    return run_node(SPEC, argv, early_signals)


if __name__ == "__main__":
    raise SystemExit(main())
