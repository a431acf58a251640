"""State → foothold round trip across processes over DDS: sim bridge (400 Hz state) ↔ policy node.

Starts the sim bridge and the policy node as separate processes on a private ROS domain, lets the
robot trot at 0.4 m/s for ``--seconds`` of real time, and reads the sim bridge's own measurement:
for every state it publishes after a 5 s warm-up (discovery), the wall time from the moment the
state is out (the publication of its last message, ``odom``, has returned; ``gait_state`` goes
first) until the foothold message stamped with that state comes back. ``lost`` counts states never
answered.

The peer, measured first in the same run (``--peer-seconds``): two bare rclpy processes exchanging the
same message types at 400 Hz with the same QoS, threading and executor (``--executor``)
(:mod:`elm_footstep.bench.echo_peer`), i.e. the round trip with no simulation, feature map or model in it: the floor of rclpy + DDS on this
machine, against which the product's figure is read.
"""
from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from ..nodes.common import EXECUTOR_PARAM, EXECUTORS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="PATH", help="write the figures as one flat JSON object")
    parser.add_argument("--seconds", type=float, default=60.0, help="measured duration, s (after warm-up)")
    parser.add_argument("--model", default="", help="policy node's model parameter (default: its default)")
    parser.add_argument("--peer-seconds", type=float, default=20.0,
                        help="duration of the bare rclpy echo peer, s (0 = skip it)")
    parser.add_argument("--executor", choices=EXECUTORS, default=EXECUTOR_PARAM.default,
                        help="rclpy executor of both nodes and of the peer (the nodes' 'executor' parameter)")


def _peer(env: dict[str, str], tmp_path: Path, seconds: float, executor: str) -> dict[str, float]:
    """Round trip of the bare rclpy echo (see the module docstring)."""
    import subprocess
    import sys

    out = tmp_path / "peer.json"
    peer = [sys.executable, "-m", "elm_footstep.bench.echo_peer"]
    pong = subprocess.Popen(peer + ["pong", executor], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        subprocess.run(peer + ["ping", str(seconds), str(out), executor], env=env, timeout=seconds + 90, check=True,
                       stdout=subprocess.DEVNULL)
    finally:
        pong.terminate()
        pong.wait(10)
    return json.loads(out.read_text())


def run(args: argparse.Namespace) -> int:
    from ..nodes.launcher import NodeProcess, private_domain_id, ros_environment
    from ..report import format_table, write_json

    warmup_s = 5.0
    with tempfile.TemporaryDirectory(prefix="elm_latency_") as tmp:
        tmp_path = Path(tmp)
        stats = tmp_path / "sim_stats.json"
        env = ros_environment(private_domain_id(), tmp_path / "ros_log")
        peer = None
        if args.peer_seconds > 0:
            print(f"[bench latency] peer: bare rclpy echo for {args.peer_seconds:.0f} s ...", flush=True)
            peer = _peer(env, tmp_path, args.peer_seconds, args.executor)
        executor = ["-p", f"executor:={args.executor}"]
        policy = NodeProcess("policy", executor + (["-p", f"model:={args.model}"] if args.model else []), env, tmp_path)
        time.sleep(1.0)
        sim = NodeProcess("sim_bridge", ["-p", f"duration_s:={warmup_s + args.seconds}", "-p", "rate_factor:=1.0",
                                         "-p", f"stats_file:={stats}", "-p", f"round_trip_from_s:={warmup_s}",
                                         "-p", "cmd_vel_timeout_s:=0.0", *executor],
                          env, tmp_path)
        print(f"[bench latency] sim bridge + policy node over DDS for {warmup_s + args.seconds:.0f} s ...", flush=True)
        code = sim.wait(warmup_s + args.seconds + 60.0)
        if code is None:
            sim.stop()
        policy.stop()
        if not stats.is_file():
            print(sim.output()[-3000:])
            print(policy.output()[-2000:])
            raise SystemExit("[bench latency] the sim bridge wrote no statistics (see its log above)")
        fig = json.loads(stats.read_text())
    figures = {"p50_ms": fig["p50_ms"], "p99_ms": fig["p99_ms"], "lost": fig["lost"],
               "answered": fig["answered"], "falls": fig["falls"], "seconds": warmup_s + args.seconds,
               "executor": args.executor}
    if peer is not None:
        figures.update({f"peer_{k}": v for k, v in peer.items()})
        figures["peer_seconds"] = args.peer_seconds

    def peer_cell(key: str, fmt: str = "{:.3f}") -> str:
        return fmt.format(peer[key]) if peer is not None else "-"
    print(format_table([
        ("p50 round trip (ms)", f"{fig['p50_ms']:.3f}", peer_cell("p50_ms"), "<= 1"),
        ("p99 round trip (ms)", f"{fig['p99_ms']:.3f}", peer_cell("p99_ms"), "<= 5"),
        ("lost", str(fig["lost"]), peer_cell("lost", "{}"), "0"),
        ("states answered", str(fig["answered"]), peer_cell("answered", "{}"),
         f"~{400 * args.seconds:.0f} at 400 Hz"),
    ], ("figure", "sim bridge <-> policy node", "peer: bare rclpy echo", "target")))
    write_json(args.json, figures)
    return 0
