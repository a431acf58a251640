"""A recorder under ``use_sim_time`` logs the sim bridge's messages at simulated time: each /odom's log
time is simulated time at its arrival (never before its stamp; after it by the recorder's queue, which on
a loaded machine can be a few tenths of a second, so the bound here separates sim time from wall time and
from 0, not a latency figure), so `ros2 bag play --clock` and Foxglove's timeline
agree with the stamps; the latched /robot_description, which may come before the first /clock, is
kept and logged at that clock's time, not at 0."""
from __future__ import annotations

import signal

import pytest

from elm_footstep.bags import BagReader
from ros_testing import wait_for

pytestmark = pytest.mark.ros

TOPICS = "topics:=['/clock:rosgraph_msgs/msg/Clock', '/odom:nav_msgs/msg/Odometry', '/robot_description:std_msgs/msg/String']"


def test_sim_time_recorder_logs_at_the_header_stamps(ros, tmp_path):
    ctx, start, _ = ros
    bag = tmp_path / "sim_time"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}", "-p", TOPICS, "-p", "use_sim_time:=true")
    wait_for(lambda: "recording" in rec.output(), 60, "the recorder to start", spin=ctx.spin)
    sim = start("elm_footstep.nodes.sim", "-p", "duration_s:=4.0")
    assert sim.wait(90) == 0, sim.output()
    ctx.spin(0.5)
    rec.signal(signal.SIGINT)
    assert rec.wait(20) == 0, rec.output()
    records = list(BagReader(bag).messages(decode="ros"))
    odom = [(r.timestamp_ns, r.message.header.stamp) for r in records if r.topic == "/odom"]
    assert len(odom) > 100, rec.output() + sim.output()
    lags_s = [(log - (s.sec * 10**9 + s.nanosec)) * 1e-9 for log, s in odom]
    assert all(-0.0026 <= lag <= 2.0 for lag in lags_s), (min(lags_s), max(lags_s))
    log_ns = [log for log, _ in odom]
    assert log_ns == sorted(log_ns)
    stamps_span_s = (odom[-1][1].sec - odom[0][1].sec) + (odom[-1][1].nanosec - odom[0][1].nanosec) * 1e-9
    assert abs((log_ns[-1] - log_ns[0]) * 1e-9 - stamps_span_s) < 2.0, (log_ns[0], log_ns[-1], stamps_span_s)
    description = [r.timestamp_ns for r in records if r.topic == "/robot_description"]
    assert len(description) == 1 and 0 < description[0] <= odom[-1][0], description
    assert all(r.timestamp_ns > 0 for r in records)
