"""The demo: a robot (``--robot``, default StarlETH) trots under the foothold policy node, is pushed and
hit by a ball, all recorded. The scripts' pushes are StarlETH's; another robot gets them scaled by its
mass (Go1: x 0.49), and the ball of its scene (Go1's: 2 kg).

Starts the sim bridge, the policy node and the bag recorder as separate processes on a private ROS
domain, drives them through a scripted command sequence (including v_x = 0.4 m/s with
ω_z = 0.25 rad/s, the paper's ball test), pushes the robot several times and throws the 4 kg ball
at 6 m/s, then writes into ``--out``: the bag (``bag/``), an MP4 and a contact sheet rendered from
the recorded states (where an OpenGL backend exists), PNG plots (velocity tracking, footholds of
the policy against the IP rule on the same states, disturbances) and ``summary.json``. The bag
holds ``/tf`` and ``/robot_description`` too (``record_arguments``). ``--live`` also starts the
viewer node and prints the ``ws://`` URL that shows the run in Foxglove as it happens.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from pathlib import Path

# (start s, v_x m/s, omega_z rad/s, label)
SCRIPTS = {
    "full": {
        "segments": [(0.0, 0.0, 0.0, "stand"), (2.0, 0.3, 0.0, "walk at 0.3 m/s"),
                     (6.0, 0.4, 0.25, "0.4 m/s turning at 0.25 rad/s"), (16.0, 0.6, 0.0, "0.6 m/s"),
                     (20.0, 0.2, -0.3, "0.2 m/s turning right"), (24.0, 0.0, 0.0, "stop")],
        # (time s, kind, value): push = (I_x, I_y) N s in the heading frame; ball = direction it comes from, rad
        "events": [(8.0, "push", (0.0, 10.0)), (11.0, "ball", math.pi / 2), (13.5, "push", (-8.0, -6.0)),
                   (18.0, "push", (12.0, 0.0))],
        "end_s": 26.0,
    },
    "short": {
        "segments": [(0.0, 0.0, 0.0, "stand"), (1.0, 0.4, 0.25, "0.4 m/s turning at 0.25 rad/s")],
        "events": [(3.0, "push", (0.0, 8.0)), (5.0, "ball", math.pi / 2)],
        "end_s": 8.0,
    },
}

TOPICS = ["/clock:rosgraph_msgs/msg/Clock", "/joint_states:sensor_msgs/msg/JointState", "/odom:nav_msgs/msg/Odometry",
          "/imu/data:sensor_msgs/msg/Imu", "/gait_state:sensor_msgs/msg/JointState",
          "/footholds:geometry_msgs/msg/PoseArray", "/footholds/markers:visualization_msgs/msg/MarkerArray",
          "/cmd_vel:geometry_msgs/msg/Twist", "/impulse:geometry_msgs/msg/Vector3Stamped",
          "/throw_ball:geometry_msgs/msg/Vector3Stamped", "/ball/pose:geometry_msgs/msg/PoseStamped",
          "/diagnostics:diagnostic_msgs/msg/DiagnosticArray", "/footholds/swing:visualization_msgs/msg/MarkerArray",
          "/robot_description:std_msgs/msg/String"]
LIVE_PORT = 8765  # Foxglove's default


def record_arguments(bag_dir: Path) -> list[str]:
    """The recorder's parameters: TOPICS, plus /tf. Where tf2_msgs is installed (a full ROS install)
    the sim bridge publishes /tf and the recorder records it; on pip-only installs the recorder
    derives it from /odom and /joint_states (``tf_from_state``): the bag holds /tf either way."""
    from ..frames import TF_TOPIC, TF_TYPE, tf_message_class

    topics = list(TOPICS)
    extra: list[str] = []
    if tf_message_class() is not None:
        topics.append(f"{TF_TOPIC}:{TF_TYPE}")
    else:
        extra = ["-p", "tf_from_state:=true"]
    return ["-p", f"output:={bag_dir}", "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]", *extra]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/demo", help="output folder (default out/demo; replaced)")
    parser.add_argument("--script", choices=sorted(SCRIPTS), default="full", help="command/disturbance script")
    parser.add_argument("--model", default="", help="the policy node's model parameter: any policy name 'evaluate --policy' takes, e.g. "
                             "ip-base:medium_tuned, or a model file (default: the robot's shipped model as its card runs it, "
                             "elm_footstep.policies.shipped_policy_name: trim:0.1:MODEL, Go1's behind its quiet rule)")
    from elm_footstep.robot_option import add_robot_argument

    add_robot_argument(parser)
    parser.add_argument("--rate", type=float, default=1.0, help="simulation rate factor (1 = real time)")
    parser.add_argument("--fps", type=int, default=25, help="video frame rate")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4 (plots and bag only)")
    parser.add_argument("--viewer", action="store_true", help="also open the MuJoCo viewer on the recorded run (needs a display)")
    parser.add_argument("--live", action="store_true", help="also serve the run live to Foxglove (the viewer node, "
                        "pip install '.[viewer]'): prints the ws:// URL to open")
    parser.add_argument("--live-port", type=int, default=LIVE_PORT, help=f"port of the live view (default {LIVE_PORT}; 0 = any free port)")
    parser.add_argument("--domain-id", type=int, default=None, help="ROS domain (default: a private one)")
    parser.add_argument("--json", metavar="PATH", help="also write summary.json here")


def segment_at(script: dict, t: float) -> tuple[float, float, str]:
    seg = [s for s in script["segments"] if s[0] <= t][-1]
    return seg[1], seg[2], seg[3]


def _drive(script: dict, domain_id: int, progress, push_scale: float = 1.0, ball_kg: float = 4.0) -> dict:
    """Publish the script against the running sim bridge, its pushes x ``push_scale`` (the robot's mass
    over StarlETH's); returns what was sent (sim times)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from geometry_msgs.msg import Twist, Vector3Stamped
    from nav_msgs.msg import Odometry
    from geometry_msgs.msg import PoseArray

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = rclpy.create_node("demo_driver", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    last = {"t": None, "footholds": 0}

    def on_odom(m):
        last["t"] = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec

    node.create_subscription(Odometry, "odom", on_odom, 10)
    node.create_subscription(PoseArray, "footholds", lambda m: last.__setitem__("footholds", last["footholds"] + 1), 10)
    cmd = node.create_publisher(Twist, "cmd_vel", 10)
    imp = node.create_publisher(Vector3Stamped, "impulse", 10)
    ball = node.create_publisher(Vector3Stamped, "throw_ball", 10)
    sent = {"events": [], "t0": None}
    try:
        deadline = time.monotonic() + 90
        while (last["t"] is None or last["footholds"] < 20 or node.count_subscribers("odom") < 3
               or node.count_subscribers("cmd_vel") < 2):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("the sim bridge, policy node and recorder did not come up within 90 s")
        t0 = last["t"]
        sent["t0"] = t0
        pending = list(script["events"])
        label = None
        next_cmd = 0.0
        next_report = 0.0
        while last["t"] - t0 < script["end_s"]:
            ex.spin_once(timeout_sec=0.01)
            t = last["t"] - t0
            vx, wz, lab = segment_at(script, t)
            if lab != label:
                label = lab
                progress(f"t = {t:5.1f} s  command: {lab}")
            if t >= next_cmd:
                tw = Twist()
                tw.linear.x, tw.angular.z = float(vx), float(wz)
                cmd.publish(tw)
                next_cmd = t + 0.05
            while pending and pending[0][0] <= t:
                when, kind, value = pending.pop(0)
                v = Vector3Stamped()
                v.header.frame_id = "base"
                if kind == "push":
                    value = (push_scale * value[0], push_scale * value[1])
                    v.vector.x, v.vector.y = float(value[0]), float(value[1])
                    imp.publish(v)
                    progress(f"t = {t:5.1f} s  push ({value[0]:+.1f}, {value[1]:+.1f}) N s")
                else:
                    v.vector.x, v.vector.y = -6.0 * math.cos(value), -6.0 * math.sin(value)
                    ball.publish(v)
                    progress(f"t = {t:5.1f} s  {ball_kg:g} kg ball thrown at 6 m/s")
                sent["events"].append((t0 + t, kind, value))
            if t >= next_report:
                next_report = t + 5.0
        stop = Twist()
        cmd.publish(stop)
        ex.spin_once(timeout_sec=0.1)
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    return sent


def _start_viewer(port: int, env: dict[str, str], logs: Path, progress, extra: list[str]) -> "NodeProcess":
    """Start the viewer node and wait until it serves; prints the URL to open in Foxglove."""
    from ..nodes.launcher import NodeProcess

    import re

    viewer = NodeProcess("viewer", ["-p", f"port:={port}", *extra], env, logs)
    deadline = time.monotonic() + 60
    while (found := re.search(r"Foxglove WebSocket server at (ws://\S+)", viewer.output())) is None:
        if not viewer.alive() or time.monotonic() > deadline:
            viewer.stop()
            raise RuntimeError(f"the viewer did not start:\n{viewer.output()[-1500:]}")
        time.sleep(0.2)
    progress(f"live view: Foxglove -> Open connection -> Foxglove WebSocket -> {found.group(1)}")
    return viewer


def run(args: argparse.Namespace) -> int:
    from ..nodes.launcher import NodeProcess, private_domain_id, ros_environment
    from ..report import write_json

    script = SCRIPTS[args.script]
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    logs = out / "logs"
    domain = args.domain_id if args.domain_id is not None else private_domain_id()
    env = ros_environment(domain, logs / "ros")

    def progress(text: str) -> None:
        print(f"[demo] {text}", flush=True)

    from sim_bridge.robot import Robot, load_model
    from sim_bridge.robots import RobotSpecError, load_robot_spec

    try:
        spec = load_robot_spec(args.robot)
        robot = Robot(load_model(with_ball=True, robot=spec), spec=spec)
    except RobotSpecError as exc:
        print(f"[demo] --robot: {exc}", file=sys.stderr)
        return 2
    push_scale = robot.mass_kg / Robot(load_model(with_ball=False)).mass_kg
    ball_kg = float(robot.model.body_mass[robot.ball_body])
    robot_arg = ["-p", f"robot:={args.robot}"]
    progress(f"ROS domain {domain}: starting sim_bridge, policy and record for {spec.title} (logs in {logs})")
    bag_dir = out / "bag"
    stats = out / "logs" / "sim_bridge_stats.json"
    procs = []
    try:
        procs.append(NodeProcess("policy", (["-p", f"model:={args.model}"] if args.model else []) + robot_arg,
                                 env, logs))
        procs.append(NodeProcess("record", record_arguments(bag_dir) + robot_arg, env, logs))
        sim = NodeProcess("sim_bridge", ["-p", f"rate_factor:={args.rate}", "-p", f"stats_file:={stats}",
                                         "-p", "reset_on_fall:=true", *robot_arg], env, logs)
        procs.append(sim)
        if args.live:
            procs.append(_start_viewer(args.live_port, env, logs, progress, robot_arg))
        sent = _drive(script, domain, progress, push_scale, ball_kg)
    except Exception as exc:
        for p in procs:
            p.stop()
        print(f"[demo] failed: {exc}", file=sys.stderr)
        for p in procs:
            print(f"--- {p.name} log (tail) ---\n{p.output()[-1500:]}", file=sys.stderr)
        return 1
    progress("script done: stopping the recorder, the sim bridge and the policy node")
    for p in (procs[1], procs[2], procs[0], *procs[3:]):  # recorder first: it finishes the bag while the others run
        p.stop()
    if not (bag_dir / "metadata.yaml").is_file():
        print(f"[demo] the recorder left no finished bag in {bag_dir}:\n{procs[1].output()[-2000:]}", file=sys.stderr)
        return 1
    sim_stats = json.loads(stats.read_text()) if stats.is_file() else {}

    from ..demo_report import analyse_bag, render_video, write_plots

    data = analyse_bag(bag_dir, sent)
    policy_line = [ln for ln in procs[0].output().splitlines() if "foothold policy:" in ln]
    data["policy"] = policy_line[-1].split("foothold policy:", 1)[1].strip() if policy_line else "unknown"
    plots = write_plots(data, out, script)
    video = None
    if not args.no_video:
        video, why = render_video(data, out, args.fps)
        if video is None:
            progress(why)
    summary = {
        "distance_m": data["distance_m"],
        "falls": int(sim_stats.get("falls", -1)),
        "footholds_received": int(sim_stats.get("footholds_received", 0)),
        "policy_latency_us_p50": data["policy_latency_us_p50"],
        "bag_path": str(bag_dir.resolve()),
        "sim_time_s": data["duration_s"],
        "messages_recorded": data["messages"],
        "round_trip_p50_ms": sim_stats.get("p50_ms", float("nan")),
        "ip_fallback_queries": int(sim_stats.get("ip_fallback_queries", 0)),
        "pushes": sum(1 for e in sent["events"] if e[1] == "push"),
        "balls": sum(1 for e in sent["events"] if e[1] == "ball"),
        "policy": data["policy"],
        "robot": spec.name,
    }
    write_json(out / "summary.json", summary)
    write_json(args.json, summary)
    print()
    print("[demo] summary")
    for k in ("distance_m", "falls", "footholds_received", "policy_latency_us_p50", "round_trip_p50_ms",
              "messages_recorded", "pushes", "balls"):
        v = summary[k]
        print(f"  {k:24s} {v:.3f}" if isinstance(v, float) else f"  {k:24s} {v}")
    print(f"  {'policy':24s} {summary['policy']}")
    print(f"[demo] bag:    {bag_dir}  (ros2 bag play / Foxglove / rosbags)")
    for pth in plots:
        print(f"[demo] plot:   {pth}")
    if video is not None:
        print(f"[demo] video:  {video}")
    print(f"[demo] output: {out.resolve()}")
    if args.viewer:
        from ..demo_report import view
        view(data)
    return 0
