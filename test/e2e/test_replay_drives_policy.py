"""A recorded bag replayed by the replay node drives the policy node (separate processes)."""
from __future__ import annotations

import numpy as np
import pytest

from ros_testing import wait_for

pytestmark = pytest.mark.ros


def _write_bag(path):
    from elm_footstep import messages as M
    from elm_footstep.bags import BagWriter
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.1)
    states = []
    with BagWriter(path) as bag:
        for tick in range(1200):
            live.step()
            if tick < 400 or tick % 4:
                continue  # 100 Hz of trotting after 1 s
            snap = live.snapshot()
            ns = int(round(snap.time_s * 1e9))
            bag.write("/odom", M.odometry(snap), ns)
            bag.write("/gait_state", M.gait_state(snap), ns)
            states.append(snap)
    return states


def test_replayed_bag_drives_the_policy_node(ros, tmp_path):
    from geometry_msgs.msg import PoseArray

    from elm_footstep import messages as M
    from elm_footstep.features import state_from_messages
    from sim_bridge.footholds import InvertedPendulumPolicy

    states = _write_bag(tmp_path / "trot")
    ctx, start, _ = ros
    got: dict[tuple[int, int], PoseArray] = {}
    ctx.node.create_subscription(PoseArray, "footholds",
                                 lambda m: got.__setitem__((m.header.stamp.sec, m.header.stamp.nanosec), m), 200)
    start("elm_footstep.nodes.policy", "-p", "model:=ip")
    wait_for(lambda: ctx.node.count_publishers("footholds") >= 1, 30, "the policy node's publisher", ctx.spin)
    ctx.spin(1.0)  # discovery is one-sided: let the footholds connection match both ways
    replay = start("elm_footstep.nodes.replay", "-p", f"bag:={tmp_path / 'trot'}", "-p", "wait_for_subscribers_s:=20.0",
                   "-p", "delay_s:=1.5")
    wait_for(lambda: replay.proc.poll() is not None, 90, "the replay to finish", ctx.spin)
    ctx.spin(1.0)
    # fresh-state semantics (keep-last queues) and discovery may drop a few; most must be answered
    assert len(got) >= 0.8 * len(states), f"{len(got)} footholds for {len(states)} replayed states"
    # each answer equals the IP rule on the same recorded state (command: none recorded -> zero)
    ip = InvertedPendulumPolicy()
    checked = 0
    for snap in states[::10]:
        stamp = M.time_msg(snap.time_s)
        msg = got.get((stamp.sec, stamp.nanosec))
        if msg is None:
            continue
        st = state_from_messages(M.odometry(snap), M.gait_state(snap), (0.0, 0.0, 0.0))
        want = np.array([ip.foothold(st, leg) for leg in range(4)])
        have = np.array([[p.position.x, p.position.y] for p in msg.poses])
        np.testing.assert_allclose(have, want, atol=1e-9)
        checked += 1
    assert checked >= 5
