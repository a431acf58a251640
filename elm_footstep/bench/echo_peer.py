"""The latency benchmark's peer: the floor that rclpy and DDS set on this machine.

Two bare rclpy processes exchange the same messages as the sim bridge and the policy node, with the
same QoS (reliable) and the same threading: ``ping`` publishes a ``nav_msgs/Odometry`` from a
400 Hz loop thread while its main thread spins the executor; ``pong`` answers each one at once with
a ``geometry_msgs/PoseArray`` of four poses carrying the same stamp. No simulation, no features, no
model: what remains is the cost of two publications, two deliveries and two Python callbacks. Each
round trip is timed as the sim bridge times its states: from the return of the publication. Both
processes spin the executor the nodes do (``EXECUTOR``: ``events``, the default, or ``single``; see
:func:`elm_footstep.nodes.common.make_executor`).

    python -m elm_footstep.bench.echo_peer pong [EXECUTOR]
    python -m elm_footstep.bench.echo_peer ping SECONDS OUT.json [EXECUTOR]
"""
from __future__ import annotations

import json
import sys
import threading
import time
from typing import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    n_args = {"pong": (1, 2), "ping": (3, 4)}
    if not argv or argv[0] not in n_args or len(argv) not in n_args[argv[0]]:
        sys.stderr.write("usage: echo_peer pong [EXECUTOR] | echo_peer ping SECONDS OUT.json [EXECUTOR]\n")
        return 2
    import rclpy
    from geometry_msgs.msg import Pose, PoseArray
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from elm_footstep.nodes.common import EXECUTOR_PARAM, Window, make_executor, spin_executor

    rclpy.init()
    qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
    role = argv[0]
    node = rclpy.create_node(f"latency_echo_{role}")
    node.declare_parameter("executor", argv[-1] if len(argv) in (2, 4) else EXECUTOR_PARAM.default)
    executor = make_executor(node)
    executor.add_node(node)
    try:
        if role == "pong":
            pub = node.create_publisher(PoseArray, "echo/footholds", qos)
            answer = PoseArray()
            answer.poses = [Pose() for _ in range(4)]

            def on_state(msg: Odometry) -> None:
                answer.header.stamp = msg.header.stamp
                pub.publish(answer)
            node.create_subscription(Odometry, "echo/odom", on_state, qos)
            spin_executor(executor)
            return 0

        seconds, out = float(argv[1]), argv[2]
        pub = node.create_publisher(Odometry, "echo/odom", qos)
        lock = threading.Lock()
        sent: dict[int, float] = {}
        rtts = Window(int(seconds * 400) + 1000)  # every answer of the run
        state = {"first": False, "lost": 0}

        def on_answer(msg: PoseArray) -> None:
            now = time.perf_counter()
            key = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            with lock:
                t = sent.pop(key, None)
                if t is not None:
                    rtts.append(now - t)
                    state["first"] = True
        node.create_subscription(PoseArray, "echo/footholds", on_answer, qos)
        done = threading.Event()

        def loop() -> None:
            while pub.get_subscription_count() < 1 or node.count_publishers("echo/footholds") < 1:
                time.sleep(0.05)
            time.sleep(1.0)  # discovery is one-sided: let both connections match
            msg = Odometry()
            dt, k = 0.0025, 0
            t0 = time.perf_counter()
            end = t0 + seconds
            while time.perf_counter() < end:
                k += 1
                wait = t0 + k * dt - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                key = k * 2_500_000
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(key, 1_000_000_000)
                with lock:  # entered before the publication, so that no answer can come before it
                    sent[key] = time.perf_counter()
                    while len(sent) > 200:
                        sent.pop(next(iter(sent)))
                        if state["first"]:
                            state["lost"] += 1
                pub.publish(msg)
                out_t = time.perf_counter()  # timed from here, as the sim bridge times a state
                with lock:
                    if key in sent:
                        sent[key] = out_t
            time.sleep(0.5)
            done.set()
        thread = threading.Thread(target=loop, daemon=True)
        thread.start()
        while not done.is_set():
            executor.spin_once(timeout_sec=0.05)
        with lock:
            p50, p99 = rtts.percentiles(50, 99)
            figures = {"p50_ms": p50 * 1e3, "p99_ms": p99 * 1e3, "answered": len(rtts),
                       "lost": state["lost"] + len(sent) if state["first"] else -1}
        with open(out, "w") as fh:
            json.dump(figures, fh)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
