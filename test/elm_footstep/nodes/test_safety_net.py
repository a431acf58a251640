"""The robot's safety net against hostile and unlucky inputs (issue 19, items 1-4): every stamp a state
can carry is answered with that stamp and never ends the policy node; footholds are taken only as the
answer to a state the sim bridge published, fresh by stamp and by arrival, and within the leg's reach;
pushes and balls draw on a momentum budget; a vector with a z that would be ignored is refused."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from sim_bridge.live import ANSWERABLE_S, LiveSimulation, MomentumBudget

#: The stamps a builtin_interfaces/Time carries at its edges (sec: int32; nanosec: uint32, < 1e9 valid).
EDGE_STAMPS = [(-2**31, 0), (-2**31, 999_999_999), (-1, 999_999_999), (0, 0), (0, 1), (1, 0),
               (1_700_000_000, 123_456_789), (2**31 - 1, 0), (2**31 - 1, 999_999_998), (2**31 - 1, 999_999_999)]


def run(live: LiveSimulation, seconds: float) -> None:
    for _ in range(int(round(seconds / live.dt_s))):
        live.step()


# ----------------------------------------------------------------- 1. stamps
def test_time_msg_refuses_times_no_stamp_carries():
    from elm_footstep import messages as M

    assert M.stamp_parts(2147483647.0) == (2**31 - 1, 0)
    assert M.stamp_parts(-2147483648.0) == (-2**31, 0)
    for t in (2147483647.9999999995, 2.0**31, -2.0**31 - 1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="stamp"):
            M.time_msg(t)


@pytest.mark.parametrize("sec, nsec", EDGE_STAMPS)
def test_footholds_payload_round_trips_every_stamp(sec, nsec):
    """The bytes the policy node publishes carry exactly the stamp of the state they answer."""
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message, serialize_message

    from elm_footstep import messages as M

    xy = np.arange(8.0).reshape(4, 2) * 0.01
    data = M.FootholdsPayload().payload_stamped(xy, sec, nsec)
    msg = deserialize_message(data, PoseArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nsec)
    ref = M.footholds(xy, 0.0)
    ref.header.stamp.sec, ref.header.stamp.nanosec = sec, nsec
    assert data == serialize_message(ref)
    with pytest.raises(ValueError, match="does not fit"):
        M.FootholdsPayload().payload_stamped(xy, 2**31, 0)


def _state_halves(sec: int, nsec: int, frame_id: str = "odom"):
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    o = Odometry()
    o.header.stamp.sec, o.header.stamp.nanosec = sec, nsec
    o.header.frame_id, o.child_frame_id = frame_id, "base"
    o.pose.pose.position.z = 0.41
    o.pose.pose.orientation.w = 1.0
    o.twist.twist.linear.x = 0.3
    g = JointState()
    g.header.stamp.sec, g.header.stamp.nanosec = sec, nsec
    g.name = ["LF", "RF", "LH", "RH"]
    g.position = [0.5, 0.0, 0.0, 0.5]
    g.velocity = [0.0, 0.5, 0.5, 0.0]
    g.effort = [0.0, 100.0, 100.0, 0.0]
    return o, g, serialize_message(o), serialize_message(g)


@pytest.mark.parametrize("frame_id", ["", "o", "odom", "odom_frame"])  # every string alignment
def test_state_field_reader_reads_what_the_decoder_reads(frame_id):
    """The policy node's fast reader gives the full decoder's fields, for every stamp and alignment,
    and a payload it cannot read raises the decoder's ValueError."""
    from elm_footstep import messages as M

    reader = M.StateFieldReader()
    for sec, nsec in EDGE_STAMPS * 2:  # the second round on the fast path
        o, g, ob, gb = _state_halves(sec, nsec, frame_id)
        p, q = o.pose.pose.position, o.pose.pose.orientation
        assert reader.odom(ob) == (sec, nsec, (p.x, p.y, p.z, q.x, q.y, q.z, q.w), (0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
        assert reader.gait(gb) == (sec, nsec, list(g.name), tuple(g.position), tuple(g.velocity))
    assert reader.fast >= 2 * len(EDGE_STAMPS)
    with pytest.raises(ValueError):
        reader.odom(ob[:60])
    with pytest.raises(ValueError):
        reader.gait(gb[:-20])  # the effort sequence cut


@pytest.mark.ros
def test_policy_node_answers_every_edge_stamp_exactly_and_survives(ros):
    """(2147483647 s, 999999999 ns) ended the node (the float round trip made 2^31 s); now each state
    is answered stamped exactly as it came, and the node goes on."""
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from ros_testing import wait_for

    ctx, start, _ = ros
    policy = start("elm_footstep.nodes.policy", "-p", "model:=ip")
    node = ctx.node
    po = node.create_publisher(Odometry, "odom", 10)
    pg = node.create_publisher(JointState, "gait_state", 10)
    got: list = []
    node.create_subscription(PoseArray, "footholds", lambda m: got.append((m.header.stamp.sec, m.header.stamp.nanosec)), 50)
    wait_for(lambda: po.get_subscription_count() > 0 and pg.get_subscription_count() > 0, 30,
             "the policy node to subscribe", ctx.spin)
    missing = list(EDGE_STAMPS)
    for _ in range(40):  # discovery may drop the first ones: send again what is not answered yet
        for s in missing:
            o, g, _, _ = _state_halves(*s)
            pg.publish(g)
            po.publish(o)
        ctx.spin(0.3)
        assert policy.proc.poll() is None, policy.output()
        missing = [s for s in missing if s not in got]
        if not missing:
            break
    assert not missing, policy.output()
    assert policy.proc.poll() is None


# ----------------------------------------------------------------- 2. freshness
def _trotting(**kw) -> LiveSimulation:
    live = LiveSimulation(foothold_timeout_s=0.05, command_timeout_s=0.0, **kw)
    live.set_command(0.3, 0.0, 0.0)
    run(live, 0.5)
    return live


def test_footholds_stamped_in_the_future_are_refused_and_never_keep_the_source_external():
    live = _trotting()
    with pytest.raises(ValueError, match="future"):
        live.set_footholds(np.tile([0.06, 0.0], (4, 1)), stamp_s=live.time_s + 1e6)
    assert live.counters.rejected_footholds == 1
    # a foothold that names a state never published (a future one, or one from before a restart)
    with pytest.raises(ValueError, match="no state published"):
        live.set_footholds(np.tile([0.06, 0.0], (4, 1)), stamp_s=live.time_s, state_key=("never", 1))
    assert live.counters.rejected_footholds == 2 and live.counters.footholds_received == 0
    run(live, 0.2)
    assert live.foothold_source == "fallback"


def test_freshness_is_judged_by_arrival_too():
    """An ExternalPolicy fed a future stamp directly still falls back max_age_s after its arrival."""
    from sim_bridge.footholds import ExternalPolicy, FootholdState

    pol = ExternalPolicy(max_age_s=0.05)
    st = FootholdState()
    pol.set_foothold(0, (0.1, 0.0), stamp_s=1e6, arrival_s=1.0)
    st.time_s = 1.04
    assert pol.is_fresh(0, st.time_s) and pol.foothold(st, 0)[0] == pytest.approx(0.1)
    st.time_s = 1.06
    assert not pol.is_fresh(0, st.time_s)
    pol.foothold(st, 0)
    assert pol.stale_count == 1


def test_only_answers_to_published_states_are_taken():
    live = _trotting()
    live.state_published(1234)
    live.set_footholds(np.tile([0.06, 0.0], (4, 1)), stamp_s=live.time_s, state_key=1234)
    run(live, 0.02)
    assert live.foothold_source == "external" and live.counters.footholds_received == 1
    # a restarted bridge has published nothing yet: the old answers are refused
    fresh = _trotting()
    with pytest.raises(ValueError, match="no state published"):
        fresh.set_footholds(np.tile([0.06, 0.0], (4, 1)), stamp_s=0.1, state_key=1234)
    # an answer to a state older than ANSWERABLE_S is refused
    run(live, ANSWERABLE_S + 0.1)
    for k in range(100):
        live.state_published(10_000 + k)
    with pytest.raises(ValueError, match="no state published"):
        live.set_footholds(np.tile([0.06, 0.0], (4, 1)), stamp_s=live.time_s - 1.0, state_key=1234)


# ----------------------------------------------------------------- 3. magnitudes
def test_footholds_beyond_the_legs_reach_are_refused_whole_and_counted():
    live = _trotting()
    g = live.sim.robot.geometry
    assert live.foothold_bound_m == pytest.approx(g.hip_length_m + g.thigh_length_m + g.shank_length_m)
    assert 0.40 < live.foothold_bound_m < 0.6  # the policy's clamp lies within the leg's reach
    live.set_footholds(np.tile([0.40, -0.40], (4, 1)))  # the policy's largest answer is taken
    for bad in (1e6, 1e300, -0.5):
        xy = np.tile([0.06, 0.0], (4, 1))
        xy[2, 1] = bad
        with pytest.raises(ValueError, match="reach"):
            live.set_footholds(xy)
    assert live.counters.rejected_footholds == 3 and live.counters.footholds_received == 1
    assert np.abs(live.external._xy).max() <= 0.40  # nothing of the refused messages was stored
    run(live, 1.0)
    assert live.counters.falls == 0


# ----------------------------------------------------------------- 4. impulse rate
def test_momentum_budget_limits_a_flood_of_pushes():
    """100 pushes of 199 N s in 2 s used to fell the robot 7 times: now one is applied."""
    live = LiveSimulation(command_timeout_s=0.0)
    taken = refused = 0
    for i in range(100):
        try:
            live.push(199.0, 0.0)
            taken += 1
        except ValueError as exc:
            assert "momentum budget" in str(exc)
            refused += 1
        run(live, 0.02)
    assert (taken, refused) == (1, 99)
    assert live.counters.impulses == 1 and live.counters.rejected_impulses == 99
    with pytest.raises(ValueError, match="beyond the 200 N s limit"):
        live.push(250.0, 0.0)


def test_momentum_budget_refills_and_balls_draw_on_it():
    b = MomentumBudget(100.0, 50.0)
    b.draw(100.0, 0.0, "impulse")
    with pytest.raises(ValueError, match="left of the momentum budget"):
        b.draw(10.0, 0.1, "impulse")
    b.draw(10.0, 0.2, "impulse")  # 0.2 s refill 10 N s
    assert b.level_kgmps(10.0) == pytest.approx(100.0)
    live = LiveSimulation(command_timeout_s=0.0, momentum_budget_kgmps=30.0, momentum_refill_kgmps_per_s=1.0)
    live.throw_ball(speed_mps=6.0)  # 24 N s
    with pytest.raises(ValueError, match="ball throw"):
        live.throw_ball(speed_mps=6.0)
    assert live.counters.balls == 1 and live.counters.rejected_balls == 1
    with pytest.raises(ValueError, match="positive"):
        MomentumBudget(0.0, 1.0)


@pytest.mark.ros
def test_sim_bridge_refuses_vertical_impulses_and_reports_rejections(ros):
    """A z that would be ignored is refused with a warning; the counters are on /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray, Vector3Stamped

    from elm_footstep import messages as M
    from ros_testing import wait_for

    ctx, start, _ = ros
    sim = start("elm_footstep.nodes.sim", "-p", "rate_factor:=1.0")
    node = ctx.node
    imp = node.create_publisher(Vector3Stamped, "impulse", 10)
    foot = node.create_publisher(PoseArray, "footholds", 10)
    diags: dict = {}

    def on_diag(m):
        for st in m.status:
            if st.name == "sim_bridge":
                diags.update({kv.key: kv.value for kv in st.values})
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    wait_for(lambda: imp.get_subscription_count() > 0 and foot.get_subscription_count() > 0 and diags, 60,
             "the sim bridge", ctx.spin)
    v = Vector3Stamped()
    v.header.frame_id = "base"
    v.vector.x, v.vector.z = 5.0, 3.0
    far = M.footholds(np.full((4, 2), 1e6), 1e6)  # beyond reach and from the future
    deadline_ok = False
    for _ in range(40):
        imp.publish(v)
        foot.publish(far)
        ctx.spin(0.25)
        if int(diags.get("rejected_footholds", 0)) >= 1 and "z = 3" in sim.output():
            deadline_ok = True
            break
    out = sim.output()
    assert deadline_ok, (diags, out[-3000:])
    assert int(diags["impulses"]) == 0 and diags["foothold_source"] == "fallback"
    assert "only horizontal impulses are applied" in out
    assert sim.proc.poll() is None
