"""Faults, bad input and load: inject every fault scenario into real node processes, fuzz every
input reader, and hold the policy node and the sim bridge under load; print what survived.

Faults (``elm_footstep.bench.fault_scenarios``, the same the tests assert on): the policy node
killed while trotting, the sim bridge killed, cmd_vel publishers that come and go and flood at
1 kHz, the recorder signalled at random moments, the recorder's disk full (a file-size limit), bags
cut at random bytes, the trainer killed at random moments. Bad input
(``elm_footstep.bench.fuzz_targets``): hypothesis inputs to the model loaders, the bag reader, the
feature map, parameter files and path parameters (mutations of good files and values), and generated
CDR schemas, bag metadata documents and message stamps. Load: the policy
node under 1 kHz state input on reliable QoS (lost, p99 latency, resident memory growth) and the sim
bridge at its highest rate (``rate_factor`` 0: as fast as possible) for minutes of simulated time
(memory growth, /clock monotonic); the policy row also runs with the default queue and with one core
kept busy by another process (``policy_load_busy``). ``--quick`` shortens every check (load seconds, fuzz inputs,
seeds) for a smoke run.
"""
from __future__ import annotations

import argparse
import json
import re
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

CHECKS = ("policy", "sim", "cmd_vel", "recorder", "disk_full", "bags", "trainer", "fuzz", "policy_load", "sim_load")
RSS_LIMIT_MB = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="PATH", help="write the figures as one flat JSON object")
    parser.add_argument("--quick", action="store_true", help="short durations and counts (a smoke run, minutes)")
    parser.add_argument("--only", default="", help=f"comma-separated subset of: {', '.join(CHECKS)}")
    parser.add_argument("--policy-load-s", type=float, default=None, help="policy node load duration, s (60; quick 10)")
    parser.add_argument("--sim-load-s", type=float, default=None,
                        help="sim bridge load duration, simulated s (600; quick 60)")
    parser.add_argument("--fuzz-examples", type=int, default=None, help="inputs per fuzz target (1000; quick 100)")
    parser.add_argument("--workdir", default="", help="keep the scenarios' files and logs here (default: a temp dir)")


# ---------------------------------------------------------------------------------- load
def busy_processes(n: int) -> list[Any]:
    """``n`` processes that keep one core each busy (a plain Python loop), to be terminated by the caller:
    the machine a robot's computer is, with other work on it."""
    import subprocess
    import sys

    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
            for _ in range(n)]


def policy_load(workdir: Path, seconds: float, rate_hz: float = 1000.0, queue_depth: int = 1000,
                busy_cores: int = 0) -> dict[str, Any]:
    """State pairs (odom + gait_state, from a trotting simulation) at ``rate_hz`` into the policy node
    on reliable QoS; every foothold is matched to its state by stamp. ``busy_cores``: that many other
    processes keep a core busy each meanwhile (:func:`busy_processes`)."""
    import numpy as np
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from elm_footstep import messages as M
    from elm_footstep.bench.fault_scenarios import Graph
    from elm_footstep.nodes.launcher import cpu_s, rss_mb
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.4)
    states = []
    for tick in range(1200):
        live.step()
        if tick >= 400:
            snap = live.snapshot()
            states.append((M.odometry(snap), M.gait_state(snap)))
    g = Graph(workdir)
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    answered: dict[int, float] = {}
    g.ros.node.create_subscription(PoseArray, "footholds", lambda m: answered.setdefault(
        m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, time.perf_counter()), qos)
    po = g.ros.node.create_publisher(Odometry, "odom", qos)
    pg = g.ros.node.create_publisher(JointState, "gait_state", qos)
    policy = g.start("policy", "-p", "diagnostics_period_s:=5.0", "-p", f"state_queue_depth:={queue_depth}")
    fig: dict[str, Any] = {"rate_hz": rate_hz, "seconds": seconds, "state_queue_depth": queue_depth,
                           "busy_cores": busy_cores}
    busy: list[Any] = []
    try:
        g.until(lambda: po.get_subscription_count() > 0 and pg.get_subscription_count() > 0, 60, "the policy node")
        g.spin(1.0)
        stop = threading.Event()

        def spin() -> None:  # receive footholds in a thread while this one publishes
            while not stop.is_set():
                g.ros.executor.spin_once(timeout_sec=0.05)
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        busy = busy_processes(busy_cores)
        sent: dict[int, float] = {}
        period_ns = int(round(1e9 / rate_hz))
        t0 = time.perf_counter()
        rss_start = cpu_start = float("nan")
        i_start = 0
        rss_samples = []
        i = 0
        while True:
            now = time.perf_counter()
            if now - t0 >= seconds:
                break
            due = t0 + i / rate_hz
            if due > now:
                time.sleep(due - now)
            odom, gait = states[i % len(states)]
            stamp_ns = 10_000_000_000 + i * period_ns  # unique stamps, 1 ms apart
            odom.header.stamp = gait.header.stamp = M.time_msg(stamp_ns * 1e-9)
            key = odom.header.stamp.sec * 1_000_000_000 + odom.header.stamp.nanosec
            sent[key] = time.perf_counter()
            po.publish(odom)
            pg.publish(gait)
            i += 1
            if i % int(rate_hz) == 0:
                rss_samples.append(rss_mb(policy.pid))
                if i == 2 * int(rate_hz):
                    rss_start = rss_samples[-1]  # after warm-up (imports, first allocations)
                    cpu_start, i_start = cpu_s(policy.pid), i
        fig["achieved_hz"] = i / (time.perf_counter() - t0)
        fig["policy_cpu_us_per_state"] = (cpu_s(policy.pid) - cpu_start) / max(i - i_start, 1) * 1e6
        for b in busy:
            b.kill()
        time.sleep(2.0)  # let the last answers arrive
        stop.set()
        spinner.join(5)
        rss_end = rss_mb(policy.pid)
        lat = np.array([answered[k] - t for k, t in sent.items() if k in answered]) * 1e3
        fig.update(sent=len(sent), answered=len(lat), lost=len(sent) - len(lat),
                   latency_ms_p50=float(np.percentile(lat, 50)) if lat.size else float("nan"),
                   latency_ms_p99=float(np.percentile(lat, 99)) if lat.size else float("nan"),
                   rss_start_mb=rss_start, rss_end_mb=rss_end, rss_growth_mb=rss_end - rss_start,
                   alive=policy.alive())
        # a deep reliable queue must lose nothing; the default keep-last queue answers fresh states
        # and drops a backlog by design, so there only the memory and liveness criteria apply
        fig["held"] = bool((fig["lost"] == 0 or queue_depth < 100) and fig["rss_growth_mb"] < RSS_LIMIT_MB
                           and fig["alive"])
    except AssertionError as exc:
        fig.update(error=str(exc), held=False)
    finally:
        for b in busy:
            b.kill()
            b.wait(5)
        g.close()
    return fig


def sim_load(workdir: Path, sim_seconds: float) -> dict[str, Any]:
    """The sim bridge as fast as it can run (rate_factor 0) with the policy node, for ``sim_seconds``
    of simulated time: resident memory from 10 % of the run to its end, /clock strictly increasing."""
    from rosgraph_msgs.msg import Clock

    from elm_footstep.bench.fault_scenarios import Graph
    from elm_footstep.nodes.launcher import rss_mb

    g = Graph(workdir)
    clock: list[float] = []
    back = [0]

    def on_clock(msg: Any) -> None:
        t = msg.clock.sec + 1e-9 * msg.clock.nanosec
        if clock and t <= clock[-1]:
            back[0] += 1
        clock.append(t)
    g.ros.node.create_subscription(Clock, "/clock", on_clock, 100)
    fig: dict[str, Any] = {"sim_seconds": sim_seconds}
    try:
        g.start("policy", "-p", "diagnostics_period_s:=5.0")
        time.sleep(1.0)
        sim = g.start("sim_bridge", "-p", "rate_factor:=0.0", "-p", f"duration_s:={sim_seconds}",
                      "-p", "cmd_vel_timeout_s:=0.0", "-p", f"stats_file:={Path(workdir) / 'sim_stats.json'}")
        t0 = time.monotonic()
        rss_start = float("nan")
        rss = []
        while sim.alive():
            g.spin(0.5)
            r = rss_mb(sim.pid)
            if r == r:
                rss.append(r)
            if rss_start != rss_start and clock and clock[-1] >= 0.1 * sim_seconds:
                rss_start = rss[-1]
            if time.monotonic() - t0 > 20 * sim_seconds + 120:
                raise AssertionError("the sim bridge did not finish its run")
        wall = time.monotonic() - t0
        stats = json.loads((Path(workdir) / "sim_stats.json").read_text())
        fig.update(wall_s=wall, real_time_factor=stats["sim_time_s"] / wall, clock_messages=len(clock),
                   clock_backwards=back[0], clock_last_s=clock[-1] if clock else float("nan"),
                   rss_start_mb=rss_start, rss_end_mb=rss[-1] if rss else float("nan"),
                   falls=stats["falls"], footholds_received=stats["footholds_received"])
        fig["rss_growth_mb"] = fig["rss_end_mb"] - rss_start
        fig["held"] = bool(back[0] == 0 and len(clock) > 0 and fig["rss_growth_mb"] < RSS_LIMIT_MB)
    except AssertionError as exc:
        fig.update(error=str(exc), held=False)
    finally:
        g.close()
    return fig


# ---------------------------------------------------------------------------------- the run
def run(args: argparse.Namespace) -> int:
    from ..report import format_table, write_json
    from . import fault_scenarios as F
    from .fuzz_targets import TARGETS, fuzz

    only = [c.strip() for c in args.only.split(",") if c.strip()] or list(CHECKS)
    unknown = sorted(set(only) - set(CHECKS))
    if unknown:
        raise SystemExit(f"bench faults: unknown check(s) {unknown}; choose from {', '.join(CHECKS)}")
    q = args.quick
    policy_s = args.policy_load_s or (10.0 if q else 60.0)
    sim_s = args.sim_load_s or (60.0 if q else 600.0)
    examples = args.fuzz_examples or (100 if q else 1000)
    tmp = tempfile.TemporaryDirectory(prefix="elm_faults_") if not args.workdir else None
    root = Path(args.workdir or tmp.name)
    rows: list[tuple[str, ...]] = []
    figures: dict[str, Any] = {"quick": q}
    held_all = True

    def fault(key: str, make) -> None:
        nonlocal held_all
        t0 = time.monotonic()
        print(f"[bench faults] {key} ...", flush=True)
        try:
            out = make(root / key)
        except Exception as exc:  # noqa: BLE001 - a scenario that breaks is a fault not survived; go on
            import traceback
            traceback.print_exc()
            out = F.Outcome(key, 1, 0, {"error": repr(exc)}, f"the scenario itself failed: {exc!r}")
        held_all &= out.ok
        if not out.ok:
            print(out.explain()[-4000:])
        figures[f"{key}_injected"], figures[f"{key}_survived"] = out.injected, out.survived
        figures[f"{key}_wall_s"] = time.monotonic() - t0
        for k, v in out.figures.items():
            if isinstance(v, (int, float, str, bool)):
                figures[f"{key}_{k}"] = v
        rows.append(("fault", out.name, str(out.injected), str(out.survived), out.summary))

    try:
        if "policy" in only:
            fault("policy", lambda d: F.policy_killed(d))
        if "sim" in only:
            fault("sim", lambda d: F.sim_bridge_killed(d))
        if "cmd_vel" in only:
            fault("cmd_vel", lambda d: F.cmd_vel_chaos(d, flood_s=2.0 if q else 10.0))
        if "recorder" in only:
            fault("recorder", lambda d: F.recorder_signalled(d, seed=0) if q else _recorder_seeds(F, d))
        if "disk_full" in only:
            fault("disk_full", lambda d: F.recorder_disk_full(d))
        if "bags" in only:
            fault("bags", lambda d: F.truncated_bags(d, offsets=10 if q else 100))
        if "trainer" in only:
            fault("trainer", lambda d: F.trainer_killed(d, seeds=(1,) if q else (1, 2, 3), kills_per_seed=1 if q else 2))
        if "fuzz" in only:
            for name, target in TARGETS.items():
                print(f"[bench faults] fuzz {name} ({examples} inputs) ...", flush=True)
                r = fuzz(target, examples)
                key = "fuzz_" + re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
                for k in ("inputs", "accepted", "refused", "crashes"):
                    figures[f"{key}_{k}"] = r[k]
                held_all &= r["crashes"] == 0
                for c in r["first_crashes"]:
                    print(f"  crash: {c}")
                rows.append(("bad input", name, str(r["inputs"]), str(r["crashes"]),
                             f"{r['refused']} refused with the typed error, {r['accepted']} accepted and usable"))
        def policy_text(f: dict[str, Any]) -> str:
            return (f"lost {f.get('lost', '?')}, latency p50 {f.get('latency_ms_p50', float('nan')):.2f} ms p99 "
                    f"{f.get('latency_ms_p99', float('nan')):.2f} ms ({f.get('achieved_hz', 0):.0f} Hz, "
                    f"{f.get('policy_cpu_us_per_state', float('nan')):.0f} us CPU a state)")

        loads = (("policy_load", f"policy node, 1 kHz states, reliable, queue 1000, {policy_s:.0f} s",
                  lambda d: policy_load(d, policy_s), "sent",
                  policy_text),
                 ("policy_load_default", f"policy node, 1 kHz states, default queue 5, {policy_s:.0f} s",
                  lambda d: policy_load(d, policy_s, queue_depth=5), "sent",
                  policy_text),
                 ("policy_load_busy", f"policy node, 1 kHz states, reliable, queue 1000, {policy_s:.0f} s, "
                                      "one core kept busy by another process",
                  lambda d: policy_load(d, policy_s, busy_cores=1), "sent",
                  policy_text),
                 ("sim_load", f"sim bridge at rate_factor 0 for {sim_s:.0f} simulated s",
                  lambda d: sim_load(d, sim_s), "clock_messages",
                  lambda f: f"x{f.get('real_time_factor', float('nan')):.2f} real time, /clock backwards "
                            f"{f.get('clock_backwards', '?')} times"))
        for key, what, measure, count, text in loads:
            if key.replace("_default", "").replace("_busy", "") not in only:  # variants of their row
                continue
            print(f"[bench faults] {what} ...", flush=True)
            f = measure(root / key)
            figures.update({f"{key}_{k}": v for k, v in f.items()})
            held_all &= f["held"]
            rows.append(("load", what, str(f.get(count, "-")), "held" if f["held"] else "NOT held",
                         f"{text(f)}, RSS {f.get('rss_growth_mb', float('nan')):+.1f} MB"
                         + (f" ({f['error']})" if "error" in f else "")))
    finally:
        if tmp is not None:
            tmp.cleanup()
    print(format_table(rows, ("kind", "check", "injected / inputs", "survived / crashes", "figures")))
    figures["all_held"] = held_all
    write_json(args.json, figures)
    return 0 if held_all else 1


def _recorder_seeds(F: Any, workdir: Path) -> Any:
    """Three seeds of the recorder scenario, as one outcome."""
    outs = [F.recorder_signalled(Path(workdir) / f"seed{s}", seed=s) for s in range(3)]
    figures = {f"seed{s}_{k}": v for s, o in enumerate(outs) for k, v in o.figures.items()}
    return F.Outcome(outs[0].name, sum(o.injected for o in outs), sum(o.survived for o in outs), figures,
                     "; ".join(o.summary for o in outs), {k: v for o in outs for k, v in o.logs.items()})
