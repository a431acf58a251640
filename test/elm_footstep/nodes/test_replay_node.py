"""Replay: the Player's timing on a fake clock, and the `replay` node across processes — a subscriber
sees the recorded messages (count, order, content) with the original spacing scaled by the rate."""
from __future__ import annotations

import signal
import time

import pytest

from elm_footstep.bags import BagReader, BagWriter
from elm_footstep.nodes.replay import Player
from ros_testing import wait_for


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        assert s > 0
        self.t += s


def _stream(stamps, topic="/a"):
    return lambda: [(topic, s, i) for i, s in enumerate(stamps)]


def test_player_keeps_spacing_and_rate():
    clock = FakeClock()
    published = []
    stamps = [5_000_000_000 + k for k in (0, 100_000_000, 150_000_000, 1_000_000_000)]
    player = Player(_stream(stamps), lambda topic, p: published.append((clock.t, p)), rate=2.0,
                    now=clock.now, sleep=clock.sleep)
    stats = player.run()
    t0 = published[0][0]
    assert [round(t - t0, 9) for t, _ in published] == [0.0, 0.05, 0.075, 0.5]
    assert [p for _, p in published] == [0, 1, 2, 3]
    assert stats.published == 4 and stats.loops == 1


def test_player_offset_loop_and_clock():
    clock = FakeClock()
    published, clocks = [], []
    stamps = [0, 200_000_000, 400_000_000, 600_000_000]
    player = Player(_stream(stamps), lambda topic, p: published.append((clock.t, p)),
                    start_offset_ns=300_000_000, loop=True, publish_clock=lambda ns: clocks.append((clock.t, ns)),
                    clock_period_s=0.05, now=clock.now, sleep=clock.sleep)

    def stop_after_two_passes(topic, p):
        published.append((clock.t, p))
        if len(published) == 4:
            player.stop()

    player.publish = stop_after_two_passes
    player.run()
    assert [p for _, p in published] == [2, 3, 2, 3]     # messages before the offset skipped, looped
    start = published[0][0]
    assert round(published[1][0] - start, 9) == 0.2
    assert round(start - 100.0, 9) == 0.1                  # 400 ms message at 300 ms offset: 100 ms in
    bag_times = [ns for _, ns in clocks]
    first_pass = bag_times[: next(i for i, ns in enumerate(bag_times) if ns == 600_000_000) + 1]
    assert first_pass == sorted(first_pass) and first_pass[0] >= 300_000_000
    assert len(first_pass) >= 6                            # every 50 ms over 0.3 s, plus one per message


def test_player_duration_ends_each_pass():
    clock = FakeClock()
    published = []
    stamps = [k * 100_000_000 for k in range(10)]
    Player(_stream(stamps), lambda topic, p: published.append(p), start_offset_ns=200_000_000,
           duration_ns=300_000_000, now=clock.now, sleep=clock.sleep).run()
    assert published == [2, 3, 4, 5]


def test_player_rejects_bad_settings():
    with pytest.raises(ValueError, match="rate"):
        Player(lambda: [], print, rate=0.0)
    with pytest.raises(ValueError, match="offset"):
        Player(lambda: [], print, start_offset_ns=-1)
    with pytest.raises(ValueError, match="duration"):
        Player(lambda: [], print, duration_ns=0)
    with pytest.raises(ValueError, match="delay"):
        Player(lambda: [], print, delay_s=-1.0)


# --- across processes ---------------------------------------------------------------------------




@pytest.mark.ros
def test_record_then_replay_same_messages(ros, tmp_path):
    from geometry_msgs.msg import PoseArray, Pose, Twist
    from rosgraph_msgs.msg import Clock

    ctx, start, _ = ros
    bag = tmp_path / "rt"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={bag}",
                "-p", "topics:=['/cmd_vel:geometry_msgs/msg/Twist', '/footholds:geometry_msgs/msg/PoseArray']")
    pt = ctx.node.create_publisher(Twist, "/cmd_vel", 100)
    pf = ctx.node.create_publisher(PoseArray, "/footholds", 100)
    wait_for(lambda: pt.get_subscription_count() > 0 and pf.get_subscription_count() > 0, 20,
             "the recorder", spin=ctx.spin)
    ctx.spin(1.5)  # discovery is not symmetric: let the recorder see our publishers too
    sent = []
    for i in range(30):
        t = Twist()
        t.linear.x, t.angular.z = 0.4, 0.01 * i
        f = PoseArray(poses=[Pose() for _ in range(2)])
        f.poses[i % 2].position.x = float(i)
        f.header.frame_id = "odom"
        pt.publish(t)
        pf.publish(f)
        sent += [("/cmd_vel", t), ("/footholds", f)]
        ctx.spin(0.02)
    ctx.spin(0.4)
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    recorded = list(BagReader(bag).messages())
    for topic in ("/cmd_vel", "/footholds"):   # the recorder kept each topic's order and content
        assert [m.message for m in recorded if m.topic == topic] == [m for t, m in sent if t == topic]
    span_s = (recorded[-1].timestamp_ns - recorded[0].timestamp_ns) * 1e-9

    got, clocks = [], []
    ctx.node.create_subscription(Twist, "/cmd_vel", lambda m: got.append((time.monotonic(), "/cmd_vel", m)), 100)
    ctx.node.create_subscription(PoseArray, "/footholds", lambda m: got.append((time.monotonic(), "/footholds", m)), 100)
    ctx.node.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
    play = start("elm_footstep.nodes.replay", "-p", f"bag:={bag}", "-p", "rate:=2.0", "-p", "clock:=true",
                 "-p", "wait_for_subscribers_s:=15.0", "-p", "delay_s:=2.0")
    deadline = time.monotonic() + 30
    while play.proc.poll() is None and time.monotonic() < deadline:
        ctx.spin(0.05)
    ctx.spin(0.3)
    assert play.wait(5) == 0, play.output()
    # the subscriber's view: per topic, the same messages in the same order (two topics, two queues)
    for topic in ("/cmd_vel", "/footholds"):
        seen = [m for _, t, m in got if t == topic]
        assert len(seen) == 30, f"{topic}: {len(seen)} of 30 replayed messages arrived\n{play.output()}"
        assert seen == [m for t, m in sent if t == topic], topic
    received_span = got[-1][0] - got[0][0]
    assert 0.6 * span_s / 2 < received_span < 1.5 * span_s / 2 + 0.1, f"recorded span {span_s} s, replayed {received_span} s at rate 2"
    first, last = recorded[0].timestamp_ns, recorded[-1].timestamp_ns
    assert clocks and all(first <= c <= last + 50_000_000 for c in clocks), (first, last, clocks[0], clocks[-1])
    assert clocks == sorted(clocks)


def _bag_with_offsets(path):
    from std_msgs.msg import Int32

    with BagWriter(path) as w:
        for i in range(50):
            w.write("/a", Int32(data=i), 10**9 + i * 20_000_000)
            w.write("/b", Int32(data=-i), 10**9 + i * 20_000_000)
    return path


@pytest.mark.ros
def test_replay_offset_duration_and_topic_selection(ros, tmp_path):
    from std_msgs.msg import Int32

    ctx, start, _ = ros
    bag = _bag_with_offsets(tmp_path / "ab")
    got_a, got_b = [], []
    ctx.node.create_subscription(Int32, "/a", lambda m: got_a.append(m.data), 100)
    ctx.node.create_subscription(Int32, "/b", lambda m: got_b.append(m.data), 100)
    play = start("elm_footstep.nodes.replay", "-p", f"bag:={bag}", "-p", "start_offset_s:=0.5", "-p", "duration_s:=0.3",
                 "-p", "topics:=['/a']", "-p", "wait_for_subscribers_s:=15.0", "-p", "rate:=4.0",
                 "-p", "delay_s:=2.0")
    deadline = time.monotonic() + 30
    while play.proc.poll() is None and time.monotonic() < deadline:
        ctx.spin(0.05)
    ctx.spin(0.3)
    assert play.wait(5) == 0, play.output()
    assert got_a == list(range(25, 41)) and got_b == []   # 0.5 s in, 0.3 s long, /a only


@pytest.mark.ros
def test_replay_startup_errors(ros, tmp_path):
    _, start, _ = ros
    unknown = tmp_path / "unknown"
    with BagWriter(unknown) as w:
        w.add_topic("/foo", "foo_msgs/msg/Bar", definition="int32 x\n")
        w.write("/foo", {"x": 3}, 1)
    assert [m.message.x for m in BagReader(unknown).messages(decode="dynamic")] == [3]
    cases = [
        (["-p", f"bag:={unknown}"], "cannot play /foo: unknown message type 'foo_msgs/msg/Bar'"),
        (["-p", f"bag:={tmp_path / 'nothing'}"], "no bag at"),
        (["-p", f"bag:={_bag_with_offsets(tmp_path / 'ok')}", "-p", "topics:=['/c']"], "has no topic(s) ['/c']"),
        (["-p", f"bag:={tmp_path / 'ok'}", "-p", "rate:=0.0"], "'rate' must be > 0"),
        ([], "parameter 'bag' is required"),
        (["-p", f"bag:={tmp_path / 'ok'}", "-p", "rate:=2"], "'rate' must be a double (write e.g. 2.0, not 2)"),
    ]
    procs = [(start("elm_footstep.nodes.replay", *args), text) for args, text in cases]
    for proc, text in procs:
        assert proc.wait(30) == 2, proc.output()
        assert text in proc.output()


@pytest.mark.ros
def test_replayed_clock_drives_a_sim_time_recorder(ros, tmp_path):
    """use_sim_time honoured: a recorder on /clock from the replay stamps messages with the bag's time."""
    from std_msgs.msg import Int32

    ctx, start, _ = ros
    src = tmp_path / "src"
    t_first = 1_000 * 10**9  # bag time 1000 s, far from the wall clock
    with BagWriter(src) as w:
        for i in range(50):
            w.write("/a", Int32(data=i), t_first + i * 20_000_000)
    out = tmp_path / "sim"
    rec = start("elm_footstep.nodes.record", "-p", f"output:={out}", "-p", "topics:=['/a:std_msgs/msg/Int32']",
                "-p", "use_sim_time:=true")
    play = start("elm_footstep.nodes.replay", "-p", f"bag:={src}", "-p", "clock:=true",
                 "-p", "wait_for_subscribers_s:=20.0", "-p", "delay_s:=2.0")
    assert play.wait(40) == 0, play.output()
    time.sleep(0.5)
    rec.signal(signal.SIGINT)
    assert rec.wait(15) == 0, rec.output()
    stamps = [m.timestamp_ns for m in BagReader(out).messages()]
    stamped = [s for s in stamps if s != 0]  # the first may precede the first /clock
    assert len(stamped) >= 45, stamps
    assert all(t_first <= s <= t_first + 49 * 20_000_000 + 10**8 for s in stamped), stamped
