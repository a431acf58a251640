"""Fault scenarios of the node suite, each injecting one kind of fault into real node processes
(or files) and measuring how the system degrades: the one definition the fault tests
(``test/faults/``) run and ``elm-footstep bench faults`` reports.

Every scenario returns an :class:`Outcome`: faults injected, faults survived (by the scenario's own
criterion, stated in its docstring), figures and a one-line summary. The figures hold each condition
of the criterion, so that a test can state its pass conditions (and thresholds) itself. Waits are
measured in simulated time (from ``/clock`` or the sim bridge's diagnostics) where the criterion is
about the robot, with generous wall-clock limits, so a loaded machine slows a scenario down but does
not fail it.
"""
from __future__ import annotations

import math
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from elm_footstep.nodes.launcher import NodeProcess, RosContext, private_domain_id, ros_environment, wait_for


@dataclass
class Outcome:
    name: str
    injected: int
    survived: int
    figures: dict[str, Any] = field(default_factory=dict)
    summary: str = ""
    logs: dict[str, str] = field(default_factory=dict)  # node outputs, for a failing test's message

    @property
    def ok(self) -> bool:
        return self.survived == self.injected

    def explain(self) -> str:
        tails = "\n".join(f"--- {k}:\n{v[-2500:]}" for k, v in self.logs.items())
        return f"{self.name}: {self.summary}\nfigures {self.figures}\n{tails}"


class Graph:
    """Node processes on a private domain plus an in-process probe: /clock, /diagnostics, odom."""

    def __init__(self, workdir: Path, domain_id: int | None = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock

        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.domain = domain_id if domain_id is not None else private_domain_id()
        self.env = ros_environment(self.domain, self.workdir / "ros_log")
        self.ros = RosContext(self.domain)
        self.procs: list[NodeProcess] = []
        self.sim_time = -1.0
        self.diag: dict[str, dict[str, str]] = {}
        self.odom: Any = None
        node = self.ros.node
        node.create_subscription(Clock, "/clock", self._on_clock, 10)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        node.create_subscription(Odometry, "odom", self._on_odom, 10)

    def _on_clock(self, msg: Any) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            self.diag[st.name] = {kv.key: kv.value for kv in st.values}

    def _on_odom(self, msg: Any) -> None:
        self.odom = msg

    def start(self, node: str, *args: str, preexec_fn: Callable[[], None] | None = None) -> NodeProcess:
        n = sum(p.name == node for p in self.procs)
        proc = NodeProcess(node, list(args), self.env, self.workdir / f"{node}_{n}", preexec_fn=preexec_fn)
        self.procs.append(proc)
        return proc

    def spin(self, seconds: float = 0.05) -> None:
        self.ros.spin(seconds)

    def until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        wait_for(predicate, timeout_s, what, self.spin)

    def until_sim_time(self, t_s: float, wall_timeout_s: float) -> None:
        self.until(lambda: self.sim_time >= t_s, wall_timeout_s, f"simulated time {t_s:.1f} s")

    def value(self, node: str, key: str, default: float = float("nan")) -> float:
        try:
            return float(self.diag[node][key])
        except (KeyError, ValueError):
            return default

    def position(self) -> tuple[float, float]:
        p = self.odom.pose.pose.position
        return p.x, p.y

    def publish_periodically(self, msg_type: Any, topic: str, msg: Any, period_s: float) -> Any:
        pub = self.ros.node.create_publisher(msg_type, topic, 10)
        self.ros.node.create_timer(period_s, lambda: pub.publish(msg))
        return pub

    def run(self, body: Callable[[], Any], fig: dict[str, Any], failed: Any) -> tuple[Any, dict[str, str]]:
        """(body(), the nodes' logs), then close the graph; a wait that timed out (AssertionError)
        gives ``failed`` and its text in ``fig['error']``."""
        try:
            return body(), self.logs()
        except AssertionError as exc:
            fig["error"] = str(exc)
            return failed, self.logs()
        finally:
            self.close()

    def logs(self) -> dict[str, str]:
        return {f"{p.name}[{i}]": p.output() for i, p in enumerate(self.procs)}

    def close(self) -> None:
        for p in reversed(self.procs):
            p.stop()
        self.ros.close()


def _twist(vx: float, vy: float = 0.0, wz: float = 0.0) -> Any:
    from geometry_msgs.msg import Twist

    t = Twist()
    t.linear.x, t.linear.y, t.angular.z = float(vx), float(vy), float(wz)
    return t


# ---------------------------------------------------------------------------------- nodes
def policy_killed(workdir: Path, speed_mps: float = 0.4, trot_s: float = 10.0) -> Outcome:
    """The policy node is SIGKILLed while the robot trots at ``speed_mps``: the sim bridge must fall
    back to the IP rule within its stale-foothold timeout (plus the wait for the next swing leg's
    query, at most one swing), trot ``trot_s`` simulated seconds with no fall covering at least 70 %
    of the commanded distance; a restarted policy node's footholds must be taken again."""
    from geometry_msgs.msg import Twist

    timeout_s = 0.1
    g = Graph(workdir)
    fig: dict[str, Any] = {"foothold_timeout_s": timeout_s, "trot_s": trot_s}

    def body() -> bool:
        g.start("sim_bridge", "-p", "reset_on_fall:=false", "-p", f"foothold_timeout_s:={timeout_s}",
                "-p", "cmd_vel_timeout_s:=0.0")
        g.start("policy")
        g.publish_periodically(Twist, "cmd_vel", _twist(speed_mps), 0.1)
        g.until(lambda: g.diag.get("sim_bridge", {}).get("foothold_source") == "external"
                and g.value("sim_bridge", "footholds_received", 0) > 200, 120, "footholds from the policy node")
        g.until_sim_time(g.sim_time + 3.0, 60)  # up to speed
        received = g.value("sim_bridge", "footholds_received")
        t_kill, (x0, y0) = g.sim_time, g.position()
        g.procs[1].kill()
        # the count of received footholds once what was in flight at the kill has arrived (the sim
        # bridge's diagnostics come once a second, so ``received`` above may be up to a second old)
        g.until(lambda: g.value("sim_bridge", "sim_time_s", 0) >= t_kill + 1.0, 60, "diagnostics after the kill")
        settled = g.value("sim_bridge", "footholds_received")
        g.until_sim_time(t_kill + trot_s, 20 * trot_s + 30)
        g.until(lambda: g.value("sim_bridge", "sim_time_s", 0) >= t_kill + trot_s, 30, "diagnostics after the trot")
        x1, y1 = g.position()
        fig.update(falls=g.value("sim_bridge", "falls"), fallbacks=g.value("sim_bridge", "fallbacks"),
                   fallback_delay_s=g.value("sim_bridge", "last_fallback_delay_s"),
                   source_after_kill=g.diag["sim_bridge"]["foothold_source"],
                   distance_m=math.hypot(x1 - x0, y1 - y0),
                   footholds_after_kill=g.value("sim_bridge", "footholds_received") - received,
                   footholds_late=g.value("sim_bridge", "footholds_received") - settled)
        t_restart = g.sim_time
        received = g.value("sim_bridge", "footholds_received")
        g.start("policy")
        g.until(lambda: g.diag.get("sim_bridge", {}).get("foothold_source") == "external"
                and g.value("sim_bridge", "footholds_received", 0) > received + 100, 120,
                "footholds from the restarted policy node")
        fig["resumed_after_sim_s"] = g.sim_time - t_restart
        fig["falls_total"] = g.value("sim_bridge", "falls")
        swing_s = 0.4  # longest swing of the trot (sim_bridge.gait): a query comes within one
        return (fig["falls_total"] == 0 and fig["fallbacks"] >= 1 and fig["source_after_kill"] == "fallback"
                and fig["fallback_delay_s"] <= timeout_s + swing_s
                and fig["distance_m"] >= 0.7 * speed_mps * trot_s)

    survived, logs = g.run(body, fig, False)
    summary = (f"policy killed at {speed_mps} m/s: IP rule after {fig.get('fallback_delay_s', float('nan')):.3f} s "
               f"(timeout {timeout_s} s), {fig.get('distance_m', float('nan')):.2f} m in {trot_s:.0f} s, "
               f"falls {fig.get('falls_total', '?')}, footholds again {fig.get('resumed_after_sim_s', float('nan')):.2f} s "
               "after the restart")
    return Outcome("policy node killed", 1, int(survived), fig, summary, logs)


def sim_bridge_killed(workdir: Path, state_timeout_s: float = 0.5) -> Outcome:
    """The sim bridge is SIGKILLed: the policy node (``use_sim_time``, so /clock stops with it) must
    report stale state in its log and on /diagnostics and publish no foothold after the state
    timeout; a restarted sim bridge (time starting again at zero) must get footholds from the same
    policy process."""
    from geometry_msgs.msg import PoseArray

    g = Graph(workdir)
    feet: list[tuple[float, float]] = []  # (wall arrival, stamp)
    g.ros.node.create_subscription(PoseArray, "footholds", lambda m: feet.append(
        (time.monotonic(), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec)), 100)
    fig: dict[str, Any] = {"state_timeout_s": state_timeout_s}

    def body() -> bool:
        policy = g.start("policy", "-p", "use_sim_time:=true", "-p", f"state_timeout_s:={state_timeout_s}",
                         "-p", "diagnostics_period_s:=0.2")
        sim = g.start("sim_bridge")
        g.until(lambda: len(feet) > 200, 120, "footholds from the policy node")
        g.until(lambda: g.diag.get("policy", {}).get("stale") == "False", 30, "policy diagnostics")
        sim.kill()
        t_kill = time.monotonic()
        g.until(lambda: g.diag.get("policy", {}).get("stale") == "True", 30, "the policy node to report stale state")
        fig["stale_reported_after_s"] = time.monotonic() - t_kill
        # The policy's own count, from the diagnostics that report the stale state and from those
        # 1 s later: arrival times here would also count footholds published before the timeout
        # that this (busy) process only took off the wire later.
        published_at_stale = g.value("policy", "footholds_published")
        g.spin(1.0)
        fig["footholds_after_timeout"] = int(g.value("policy", "footholds_published") - published_at_stale)
        fig["footholds_arriving_after_timeout"] = sum(1 for t, _ in feet if t > t_kill + state_timeout_s + 0.2)
        fig["stale_logged"] = "state stale" in policy.output()
        n_before = len(feet)
        g.start("sim_bridge")
        g.until(lambda: len(feet) > n_before + 200 and g.diag.get("policy", {}).get("stale") == "False", 120,
                "footholds for the restarted sim bridge")
        fig["resumed"] = True
        fig["policy_restarts"] = 0 if policy.alive() else 1
        fig["stale_events"] = g.value("policy", "stale_events")
        return (fig["footholds_after_timeout"] == 0 and fig["stale_logged"] and policy.alive()
                and fig["stale_events"] >= 1)

    survived, logs = g.run(body, fig, False)
    summary = (f"sim bridge killed: stale reported after {fig.get('stale_reported_after_s', float('nan')):.2f} s "
               f"(timeout {state_timeout_s} s), {fig.get('footholds_after_timeout', '?')} footholds after it, "
               f"resumed without a restart: {fig.get('resumed', False)}")
    return Outcome("sim bridge killed", 1, int(survived), fig, summary, logs)


def cmd_vel_chaos(workdir: Path, flood_s: float = 2.0, rate_hz: float = 1000.0, seed: int = 0) -> Outcome:
    """``cmd_vel`` publishers come and go (four in turn, 1 s each), then two flood at ``rate_hz``
    with flapping, out-of-range and NaN/inf commands, then all go silent. The command the controller
    follows (``cmd_vel/applied``) must stay within the command limits, change no faster than the
    rate limits, decay to zero after the silence, and the policy node must keep answering states."""
    from geometry_msgs.msg import Twist, TwistStamped

    from sim_bridge.command import CommandLimits

    lim = CommandLimits()
    g = Graph(workdir)
    applied: list[tuple[float, float, float, float]] = []
    g.ros.node.create_subscription(TwistStamped, "cmd_vel/applied", lambda m: applied.append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.twist.linear.x, m.twist.linear.y, m.twist.angular.z)),
        100)
    rng = random.Random(seed)
    fig: dict[str, Any] = {"flood_rate_hz": rate_hz}

    def body() -> bool:
        sent = 0
        sim = g.start("sim_bridge", "-p", "command_rate_hz:=100.0")
        g.start("policy", "-p", "diagnostics_period_s:=0.2")
        g.until(lambda: g.value("sim_bridge", "footholds_received", 0) > 100 and len(applied) > 10, 120,
                "the sim bridge and the policy node")
        node = g.ros.node
        for k in range(4):  # publishers come and go
            pub = node.create_publisher(Twist, "cmd_vel", 10)
            t_end = time.monotonic() + 1.0
            while time.monotonic() < t_end:
                pub.publish(_twist(0.2 + 0.1 * k, 0.05 * (k - 1)))
                sent += 1
                g.spin(0.05)
            node.destroy_publisher(pub)
        footholds_before = g.value("policy", "footholds_published", 0)
        floods = [node.create_publisher(Twist, "cmd_vel", 10) for _ in range(2)]
        bad = (float("nan"), float("inf"), -float("inf"), 1e308)
        t0 = time.monotonic()
        period = 1.0 / rate_hz
        i = 0
        while time.monotonic() - t0 < flood_s:
            for j, pub in enumerate(floods):
                if j == 0:
                    v = (rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-2, 2))
                    if rng.random() < 0.05:
                        v = (rng.choice(bad), v[1], rng.choice(bad))
                else:
                    v = (0.4 if (i // 100) % 2 else -0.2, 0.0, 0.3)
                pub.publish(_twist(*v))
                sent += 1
            i += 1
            lag = t0 + i * period - time.monotonic()
            if lag > 0:
                time.sleep(lag)
            if i % 50 == 0:
                g.spin(0.0)
        fig["flood_achieved_hz"] = i / (time.monotonic() - t0)
        for pub in floods:
            node.destroy_publisher(pub)
        t_quiet = g.sim_time
        g.until_sim_time(t_quiet + 3.0, 120)  # watchdog 0.5 s + ramp to zero at 1 m/s^2 (<= 1 s)
        g.spin(0.5)
        g.until(lambda: g.value("policy", "footholds_published", 0) > footholds_before, 30, "policy diagnostics")
        fig["footholds_during_flood"] = g.value("policy", "footholds_published") - footholds_before
        fig["commands_sent"] = sent
        fig["applied_samples"] = len(applied)
        worst_bound = worst_rate = 0.0
        bounds = (lim.max_heading_mps, lim.max_lateral_mps, lim.max_turning_radps)
        rates = (lim.heading_accel_mps2, lim.lateral_accel_mps2, lim.turning_accel_radps2)
        for (t_a, *a), (t_b, *b) in zip(applied, applied[1:]):
            dt = t_b - t_a
            for k in range(3):
                worst_bound = max(worst_bound, abs(b[k]) / bounds[k])
                if dt > 0:
                    worst_rate = max(worst_rate, abs(b[k] - a[k]) / (rates[k] * dt))
        fig["applied_max_over_limit"] = worst_bound  # <= 1: within the limits
        fig["applied_max_over_rate_limit"] = worst_rate  # <= 1: no faster than the rate limits
        fig["applied_final"] = max(abs(v) for v in applied[-1][1:])
        fig["falls"] = g.value("sim_bridge", "falls")
        fig["rejected_commands"] = g.value("sim_bridge", "rejected_commands")
        fig["sim_bridge_alive"] = sim.alive()
        return (fig["sim_bridge_alive"] and worst_bound <= 1.0 + 1e-9 and worst_rate <= 1.0 + 1e-6
                and fig["applied_final"] < 1e-9 and fig["footholds_during_flood"] > 0)

    survived, logs = g.run(body, fig, False)
    summary = (f"cmd_vel publishers come and go, then flood at {fig.get('flood_achieved_hz', 0):.0f} Hz: applied command "
               f"at most {fig.get('applied_max_over_limit', float('nan')):.2f} of the limits and "
               f"{fig.get('applied_max_over_rate_limit', float('nan')):.2f} of the rate limits, "
               f"{fig.get('applied_final', float('nan')):.1g} after the silence")
    return Outcome("cmd_vel chaos", 1, int(survived), fig, summary, logs)


# ---------------------------------------------------------------------------------- recorder
def recorder_signalled(workdir: Path, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM),
                       seed: int = 0, rate_hz: float = 1000.0) -> Outcome:
    """A recorder recording a ``rate_hz`` stream is stopped with each signal at a random moment
    (from its start-up on): it must leave either no bag at all (signalled before it made one) or a
    finished bag: no ``.partial``, metadata.yaml and the MCAP summary agreeing with the messages read."""
    from mcap.reader import make_reader
    from nav_msgs.msg import Odometry

    from elm_footstep.bags import BagReader, partial_path

    rng = random.Random(seed)
    g = Graph(workdir)
    fig: dict[str, Any] = {}

    def body() -> int:
        survived = 0
        pub = g.ros.node.create_publisher(Odometry, "/odom", 100)
        msg = Odometry()
        for n, sig in enumerate(signals):
            bag = Path(workdir) / f"rec_{n}"
            rec = g.start("record", "-p", f"output:={bag}", "-p", "topics:=['/odom:nav_msgs/msg/Odometry']")
            t_signal = time.monotonic() + rng.uniform(0.2, 4.0)
            signalled = False
            i = 0
            while time.monotonic() < t_signal + 0.3:
                if not signalled and time.monotonic() >= t_signal:
                    rec.signal(sig)
                    signalled = True
                msg.pose.pose.position.x = float(i)
                pub.publish(msg)
                i += 1
                time.sleep(1.0 / rate_hz)
                if i % 100 == 0:
                    g.spin(0.0)
            code = rec.wait(30)
            name = signal.Signals(sig).name
            fig[f"{name}_exit"] = code  # None: still running 30 s after the signal
            fig[f"{name}_bag"] = bag.exists()
            if not fig[f"{name}_bag"]:
                fig[f"{name}_partial_left"] = partial_path(bag).exists()
                ok = not fig[f"{name}_partial_left"] and code is not None
                fig[f"{name}_messages"] = 0
            else:
                reader = BagReader(bag)
                count = sum(1 for _ in reader.messages(decode="raw"))
                with open(next(bag.glob("*.mcap")), "rb") as fh:
                    stats = make_reader(fh).get_summary().statistics.message_count
                fig[f"{name}_finished"] = reader.finished
                fig[f"{name}_damaged"] = reader.damage is not None
                fig[f"{name}_partial_left"] = partial_path(bag).exists()
                fig[f"{name}_metadata_count"] = reader.info.message_count  # messages metadata.yaml lists
                fig[f"{name}_summary_count"] = stats  # messages the MCAP summary counts
                ok = (code == 0 and reader.finished and not fig[f"{name}_damaged"] and not fig[f"{name}_partial_left"]
                      and reader.info.message_count == stats == count)
                fig[f"{name}_messages"] = count
            survived += int(ok)
        return survived

    survived, logs = g.run(body, fig, 0)
    summary = ", ".join(f"{k}: {v}" for k, v in fig.items() if k.endswith(("_exit", "_messages")) or k == "error")
    return Outcome("recorder signalled", len(signals), survived, fig, summary, logs)


def file_size_limit(limit_bytes: int) -> Callable[[], None]:
    """A ``preexec_fn`` giving a process a file-size limit (RLIMIT_FSIZE) with SIGXFSZ ignored, so a
    write past it fails with EFBIG, as one on a full disk fails with ENOSPC."""
    def apply() -> None:  # in the child, before exec: both survive it
        import resource

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return apply


def recorder_disk_full(workdir: Path, limit_bytes: int = 60_000, rate_hz: float = 400.0,
                       max_messages: int = 5000) -> Outcome:
    """The recorder's disk fills while it records a ``rate_hz`` stream (a file-size limit of
    ``limit_bytes``: its writes fail with EFBIG). It must stop recording by itself, say so, finish a
    bag of what reached the disk (no ``.partial``; read without damage, strictly; metadata.yaml
    counting exactly the messages in it, some but not all of those sent, in order) and exit 1."""
    from sensor_msgs.msg import JointState

    from elm_footstep.bags import BagError, BagReader, partial_path, read_metadata

    g = Graph(workdir)
    bag = Path(workdir) / "full"
    fig: dict[str, Any] = {"limit_bytes": limit_bytes}

    def body() -> bool:
        rec = g.start("record", "-p", f"output:={bag}", "-p", "topics:=['/joint_states:sensor_msgs/msg/JointState']",
                      "-p", "chunk_size:=4096", "-p", "flush_period_s:=0.2", preexec_fn=file_size_limit(limit_bytes))
        pub = g.ros.node.create_publisher(JointState, "/joint_states", 1000)
        g.until(lambda: pub.get_subscription_count() > 0, 60, "the recorder to subscribe")
        g.spin(1.0)
        sent = 0
        while sent < max_messages and rec.alive():
            pub.publish(JointState(name=["LF_HAA"] * 12, position=[float(sent)] * 12))
            sent += 1
            g.spin(1.0 / rate_hz)
        fig["sent"] = sent
        fig["stopped_by_itself"] = sent < max_messages
        code = fig["exit"] = rec.wait(30)  # None: still running
        out = rec.output()
        fig["said_so"] = "cannot write the bag" in out and "recording stopped" in out
        fig["partial_left"] = partial_path(bag).exists()
        try:
            positions = [m.message.position[0] for m in BagReader(bag).messages()]  # strict: damage raises
            fig["metadata_count"] = read_metadata(bag / "metadata.yaml").message_count
            fig["readable"] = True
        except BagError as exc:
            positions, fig["readable"], fig["error"] = [], False, str(exc)
        fig["kept"] = len(positions)
        in_order = all(a < b for a, b in zip(positions, positions[1:]))  # each once, in order
        return bool(code == 1 and fig["stopped_by_itself"] and fig["said_so"] and not fig["partial_left"]
                    and fig["readable"] and in_order and 0 < len(positions) == fig["metadata_count"] < sent)

    survived, logs = g.run(body, fig, False)
    summary = (f"exit {fig.get('exit')}; a finished bag of {fig.get('kept', 0)} of {fig.get('sent', 0)} messages "
               f"(the chunk that did not fit lost), read strictly, metadata.yaml counting "
               f"{fig.get('metadata_count', '?')}" + (f" ({fig['error']})" if "error" in fig else ""))
    return Outcome(f"recorder on a full disk (file-size limit {limit_bytes // 1000} kB: writes fail with EFBIG)",
                   1, int(survived), fig, summary, logs)


# ---------------------------------------------------------------------------------- bags
def truncated_bags(workdir: Path, offsets: int = 20, seed: int = 0) -> Outcome:
    """A recorder-format bag (uncompressed chunks, the sim bridge's topics and footholds) cut at
    ``offsets`` random bytes, as a recorder killed mid-write leaves it: the reader must return
    exactly the messages whose records end before the cut (in order, unaltered), then name the file
    and a damage offset at or before the cut; the trainer's dataset must use the tuples before the
    damage (a prefix of the intact bag's) and name the damage."""
    from sim_bridge import Case, InvertedPendulumPolicy, Simulation

    from elm_footstep.bags import BagDamagedError, BagReader, BagWriter
    from elm_footstep.trainer import bag_tuples
    from elm_footstep.trainer.recording import record_rollout

    workdir = Path(workdir)
    src = workdir / "intact"
    if src.exists():
        shutil.rmtree(src)
    with BagWriter(src, compression="none", chunk_size=64 * 1024) as bag:
        record_rollout(Simulation(), Case(command=(0.4, 0.0, 0.0), duration_s=1.5), InvertedPendulumPolicy(), bag)
    mcap = next(src.glob("*.mcap"))
    data = mcap.read_bytes()
    full = list(BagReader(src).messages(decode="raw"))
    ends, pos = [], 0
    for m in full:  # where each message's record ends (uncompressed chunks hold the payloads verbatim)
        pos = data.index(m.message, pos) + len(m.message)
        ends.append(pos)
    whole = bag_tuples(src, window_only=False)
    rng = random.Random(seed)
    survived = 0
    worst_loss = 0
    read = exact = named = dataset = 0  # cuts meeting each condition of the criterion
    for k in range(offsets):
        cut = rng.randrange(len(data))
        dmg = workdir / f"cut_{k}"
        if dmg.exists():
            shutil.rmtree(dmg)
        dmg.mkdir()  # a killed recorder's bag: no metadata.yaml, the .mcap ends anywhere
        (dmg / mcap.name).write_bytes(data[:cut])
        reader = BagReader(dmg, strict=False)
        try:
            got = list(reader.messages(decode="raw"))
        except Exception:  # noqa: BLE001 - any exception in non-strict mode is a failure of the scenario
            continue
        read += 1
        expect = sum(1 for e in ends if e <= cut)
        damage = reader.damage
        same = all(a.topic == b.topic and a.message == b.message and a.timestamp_ns == b.timestamp_ns
                   for a, b in zip(got, full))
        ok_prefix = len(got) == expect and same
        ok_named = isinstance(damage, BagDamagedError) and damage.offset <= cut and str(dmg / mcap.name) in str(damage)
        part = bag_tuples(dmg, window_only=False, strict=False)
        ok_data = (part.damage is not None and len(part.X) <= len(whole.X)
                   and (part.X == whole.X[:len(part.X)]).all())
        exact, named, dataset = exact + int(ok_prefix), named + int(ok_named), dataset + int(bool(ok_data))
        worst_loss = max(worst_loss, expect - len(got))
        survived += int(ok_prefix and ok_named and ok_data)
        shutil.rmtree(dmg)
    fig = {"bag_bytes": len(data), "messages": len(full), "cuts": offsets, "worst_messages_lost": worst_loss,
           "cuts_read": read,  # the reader raised nothing (non-strict)
           "cuts_exact_prefix": exact,  # exactly the messages whose records end before the cut, unaltered
           "cuts_damage_named": named,  # a BagDamagedError naming the file, offset at or before the cut
           "cuts_dataset_prefix": dataset}  # the dataset's tuples a prefix of the intact bag's, damage named
    return Outcome("bag truncated", offsets, survived, fig,
                   f"{survived}/{offsets} random cuts of a {len(data)}-byte bag read to the exact prefix, damage named")


# ---------------------------------------------------------------------------------- trainer
def finished_cases(out: Path) -> dict[str, tuple[int, int]]:
    bags = out / "bags"
    if not bags.is_dir():
        return {}
    return {p.name: (p.stat().st_ino, (p / "metadata.yaml").stat().st_mtime_ns)
            for p in bags.iterdir() if p.name.startswith("case_") and (p / "metadata.yaml").is_file()
            and (out / "results" / f"{p.name}.json").is_file()}


def _bags_readable(out: Path) -> bool:
    from elm_footstep.bags import BagError, BagReader

    bags = out / "bags"
    if not bags.is_dir():
        return True
    for b in bags.iterdir():
        if not b.name.startswith("case_") or b.name.endswith(".partial"):
            return False
        try:
            reader = BagReader(b)
            for _ in reader.messages(decode="raw"):
                pass
        except BagError:
            return False
        if not reader.finished:
            return False
    return True


def trainer_killed(workdir: Path, seeds: Sequence[int] = (1, 2, 3), kills_per_seed: int = 2,
                   preset: str = "tiny", max_kill_s: float = 14.0) -> Outcome:
    """``elm-footstep train --preset tiny`` SIGKILLed (its whole process group, workers included) at
    random moments, ``kills_per_seed`` times per seed, then run to the end. After every kill each bag
    on disk must be a finished, readable bag (never a partial one); at the end every case must have
    exactly one bag and result, every case finished before a kill must be the same bag (not re-run),
    and the run must exit 0."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH", "")) if p))
    injected = survived = 0
    fig: dict[str, Any] = {}
    for seed in seeds:
        out = workdir / f"campaign_{seed}"
        if out.exists():
            shutil.rmtree(out)
        cmd = [sys.executable, "-m", "elm_footstep.cli", "train", "--preset", preset, "--out", str(out),
               "--workers", "2", "--seed", str(seed), "--no-progress"]
        rng = random.Random(seed)
        seen: dict[str, tuple[int, int]] = {}
        ok = True
        kills = unreadable = lost = 0  # kills after which a bag was unreadable; finished cases lost or re-run
        log = workdir / f"train_{seed}.log"
        for _ in range(kills_per_seed):
            with open(log, "ab") as fh:
                proc = subprocess.Popen(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
                try:
                    proc.wait(rng.uniform(1.0, max_kill_s))
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(30)
                    kills += 1
                    now = finished_cases(out)
                    readable = _bags_readable(out)
                    changed = sum(now.get(k) != v for k, v in seen.items())
                    unreadable, lost = unreadable + (not readable), lost + changed
                    ok &= readable and changed == 0
                    seen = now
                    continue
            break  # finished before the kill came
        with open(log, "ab") as fh:
            final = subprocess.run(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, timeout=600)
        after = finished_cases(out)
        n_cases = len(list((out / "results").glob("case_*.json")))
        readable = _bags_readable(out)
        in_order = sorted(after) == [f"case_{i:05d}" for i in range(len(after))]
        changed = sum(after.get(k) != v for k, v in seen.items())
        lost += changed
        ok &= (final.returncode == 0 and readable and n_cases == len(after) and in_order and len(after) > 0
               and changed == 0)
        fig[f"seed{seed}_cases"] = len(after)  # cases with a finished bag and a result
        fig[f"seed{seed}_results"] = n_cases  # result files
        fig[f"seed{seed}_case_names_in_order"] = in_order  # case_00000, case_00001, ...: none missing
        fig[f"seed{seed}_exit"] = final.returncode  # of the last run, to the end
        fig[f"seed{seed}_unreadable_after_kill"] = unreadable
        fig[f"seed{seed}_bags_readable"] = readable  # at the end
        fig[f"seed{seed}_lost_or_rerun"] = lost  # finished before a kill, then gone or a new bag
        fig[f"seed{seed}_kept_through_kills"] = len(seen)
        fig[f"seed{seed}_kills"] = kills
        fig[f"seed{seed}_ok"] = ok
        injected += kills
        survived += kills if ok else 0
    logs = {f"train seed {s}": (workdir / f"train_{s}.log").read_text(errors="replace") for s in seeds}
    return Outcome("trainer killed", injected, survived, fig,
                   f"{injected} random SIGKILLs over {len(seeds)} seeds; every campaign completed, bags readable, "
                   f"no case lost, re-run or duplicated: {all(fig[f'seed{s}_ok'] for s in seeds)}", logs)
