"""The sim bridge and policy nodes over DDS, in separate processes."""
from __future__ import annotations

import math
import subprocess
import sys
import time

import pytest

from ros_testing import ros_env, unique_domain_id, wait_for

pytestmark = pytest.mark.ros


def _diag_values(msg, name: str) -> dict[str, str] | None:
    for st in msg.status:
        if st.name == name:
            return {kv.key: kv.value for kv in st.values}
    return None




@pytest.mark.parametrize("executor", ["events", "single"])
def test_trots_after_cmd_vel_with_footholds_from_the_policy_and_survives_a_push(ros, executor):
    """With either executor of the two nodes (parameter ``executor``; ``events`` is the default)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray, Twist, TwistStamped, Vector3Stamped
    from nav_msgs.msg import Odometry

    ctx, start, _ = ros
    sim = start("elm_footstep.nodes.sim", "-p", "rate_factor:=1.5", "-p", "reset_on_fall:=false",
                "-p", f"executor:={executor}")
    start("elm_footstep.nodes.policy", "-p", f"executor:={executor}")
    node = ctx.node
    cmd = node.create_publisher(Twist, "cmd_vel", 10)
    imp = node.create_publisher(Vector3Stamped, "impulse", 10)
    odom: list = []
    footholds: list = []
    diags: dict[str, dict] = {}
    node.create_subscription(Odometry, "odom", odom.append, 100)
    node.create_subscription(PoseArray, "footholds", footholds.append, 100)
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda m: [diags.__setitem__(s.name, _diag_values(m, s.name)) for s in m.status], 10)
    wait_for(lambda: len(odom) > 10 and len(footholds) > 10, 60, "state and footholds to flow", ctx.spin)

    def t(m):
        return m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    twist = Twist()
    twist.linear.x = 0.4
    # the window opens once the controller follows the full command (cmd_vel/applied: bounded and
    # rate-limited) and the torso has had a second to speed up: 10 s of it are 4 m commanded
    applied: list = []
    node.create_subscription(TwistStamped, "cmd_vel/applied", applied.append, 10)

    def command_and_spin() -> None:
        cmd.publish(twist)
        ctx.spin(0.05)
    wait_for(lambda: applied and applied[-1].twist.linear.x >= 0.4 - 1e-9, 30, "the full command", command_and_spin)
    t_settled = t(odom[-1]) + 1.0
    while t(odom[-1]) < t_settled:
        command_and_spin()
    t_start = t(odom[-1])
    x_start = odom[-1].pose.pose.position.x
    pushed = False
    while t(odom[-1]) < t_start + 10.0:
        cmd.publish(twist)
        ctx.spin(0.05)
        if not pushed and t(odom[-1]) > t_start + 5.0:
            v = Vector3Stamped()
            v.header.frame_id = "base"
            v.vector.y = 8.0
            imp.publish(v)
            pushed = True
        assert sim.proc.poll() is None, sim.output()
    distance = odom[-1].pose.pose.position.x - x_start
    assert distance >= 0.8 * 0.4 * 10.0, f"covered {distance:.2f} m in 10 s at 0.4 m/s"
    print(f"[{executor}] covered {distance:.2f} m in 10 s at 0.4 m/s")
    wait_for(lambda: "sim_bridge" in diags and "policy" in diags, 10, "diagnostics", ctx.spin)
    wait_for(lambda: int(diags["sim_bridge"]["impulses"]) == 1, 10, "the push to be counted", ctx.spin)
    ctx.spin(2.0)
    sd = diags["sim_bridge"]
    assert int(sd["falls"]) == 0, sd
    assert int(sd["footholds_received"]) > 1000, sd
    assert int(diags["policy"]["footholds_published"]) > 1000
    # footholds answer states: the stamp of each is a state's stamp
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in odom}
    assert sum((f.header.stamp.sec, f.header.stamp.nanosec) in stamps for f in footholds[-200:]) > 150
    assert all(math.isfinite(p.position.x) for f in footholds for p in f.poses)


def test_policy_rejects_nan_states_and_reports_them(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    ctx, start, _ = ros
    start("elm_footstep.nodes.policy", "-p", "diagnostics_period_s:=0.2")
    node = ctx.node
    po = node.create_publisher(Odometry, "odom", 10)
    pg = node.create_publisher(JointState, "gait_state", 10)
    got: list = []
    diags: list = []
    node.create_subscription(PoseArray, "footholds", got.append, 10)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    wait_for(lambda: po.get_subscription_count() > 0 and pg.get_subscription_count() > 0, 30,
             "the policy node to subscribe", ctx.spin)

    def state(sec: int, vx: float):
        o = Odometry()
        o.header.stamp.sec = sec
        o.pose.pose.position.z = 0.41
        o.pose.pose.orientation.w = 1.0
        o.twist.twist.linear.x = vx
        g = JointState()
        g.header.stamp.sec = sec
        g.name = ["LF", "RF", "LH", "RH"]
        g.position = [0.5, 0.0, 0.0, 0.5]
        g.velocity = [0.0, 0.5, 0.5, 0.0]
        g.effort = [0.0, 100.0, 100.0, 0.0]
        return o, g

    def rejected() -> int:
        vals = [_diag_values(m, "policy") for m in diags]
        return max([int(v["states_rejected"]) for v in vals if v] or [0])

    # discovery may still drop the first messages: send NaN states until three are reported rejected
    sec = 0
    deadline = time.monotonic() + 20
    while rejected() < 3:
        assert time.monotonic() < deadline, "the policy node never reported the NaN states"
        sec += 1
        o, g = state(sec, float("nan"))
        po.publish(o)
        pg.publish(g)
        ctx.spin(0.2)
    ctx.spin(0.5)
    assert got == []  # no foothold from any of them

    def answers_good_states(first_sec: int, deadline_s: float) -> None:
        n, sec = len(got), first_sec
        while len(got) == n:
            assert time.monotonic() < deadline_s, "no foothold from a good state"
            sec += 1
            o, g = state(sec, 0.3)
            po.publish(o)
            pg.publish(g)
            ctx.spin(0.2)
        assert got[-1].header.stamp.sec > first_sec and len(got[-1].poses) == 4

    answers_good_states(1000, deadline + 10)

    # payloads that are no message at all (the node decodes raw CDR itself): rejected, counted, and
    # the node goes on answering
    from rclpy.serialization import serialize_message

    before = rejected()
    o, g = state(5000, 0.3)
    cut_odom, junk_gait = serialize_message(o)[:40], b"\x00\x01\x00\x00" + b"\xff" * 12
    while rejected() < before + 2:
        assert time.monotonic() < deadline + 25, "the policy node never reported the undecodable payloads"
        po.publish(cut_odom)
        pg.publish(junk_gait)
        ctx.spin(0.2)
    answers_good_states(6000, deadline + 35)


def _run_node(module: str, *args: str, tmp_path) -> subprocess.CompletedProcess:
    env = ros_env(unique_domain_id(), tmp_path)
    return subprocess.run([sys.executable, "-m", module, *args], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)


def test_missing_or_malformed_model_fails_at_start_up(tmp_path):
    run = _run_node("elm_footstep.nodes.policy", "--ros-args", "-p", "model:=/nonexistent/m.slfn", tmp_path=tmp_path)
    assert run.returncode != 0
    assert "/nonexistent/m.slfn" in run.stderr and "no such model file" in run.stderr
    bad = tmp_path / "bad.xml"
    bad.write_text("<slfn format='elm_footstep.slfn' version='1'>")
    run = _run_node("elm_footstep.nodes.policy", "--ros-args", "-p", f"model:={bad}", tmp_path=tmp_path)
    assert run.returncode != 0 and str(bad) in run.stderr and "malformed XML" in run.stderr


@pytest.mark.parametrize("module", ["elm_footstep.nodes.policy", "elm_footstep.nodes.sim"])
def test_unknown_executor_fails_at_start_up(tmp_path, module):
    run = _run_node(module, "--ros-args", "-p", "executor:=multi", "-p", "model:=ip", tmp_path=tmp_path)
    assert run.returncode != 0
    assert "parameter 'executor' must be one of events, single, got 'multi'" in run.stderr, run.stderr


def test_sim_bridge_rejects_bad_parameters_at_start_up(tmp_path):
    run = _run_node("elm_footstep.nodes.sim", "--ros-args", "-p", "physics:=moon", tmp_path=tmp_path)
    assert run.returncode != 0 and "physics" in run.stderr and "moon" in run.stderr
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    rate_factor: fast\n")
    run = _run_node("elm_footstep.nodes.sim", "--ros-args", "--params-file", str(params), tmp_path=tmp_path)
    assert run.returncode != 0 and "rate_factor" in run.stderr and str(params) in run.stderr
