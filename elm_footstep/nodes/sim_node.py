"""The ``sim_bridge`` node's rclpy class, :class:`SimBridge`: a thin adapter over
``sim_bridge.live.LiveSimulation``. Its parameters, ``--help`` and ``main()`` are in
``elm_footstep.nodes.sim``, which imports this module only when it builds the node.
"""
from __future__ import annotations

import collections
import json
import math
import sys
import threading
import time
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray, PoseStamped, Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from elm_footstep import frames as F
from elm_footstep import messages as M
from elm_footstep.nodes.common import StartupError, Window, declare_parameters, input_file, output_file
from elm_footstep.nodes.sim import PARAMS
from sim_bridge.config import load_sim_config
from sim_bridge.live import LiveSimulation
from sim_bridge.simulation import PhysicsVariant

ROUND_TRIP_WINDOW = 200_000  # round trips kept for the statistics (over 8 min at 400 Hz)


class SimBridge(Node):
    """The simulated StarlETH: steps the LiveSimulation in its own thread, publishes its state, takes
    commands, footholds, pushes and balls."""

    def __init__(self) -> None:
        super().__init__("sim_bridge")
        p = self.p = declare_parameters(self, PARAMS)
        if p.rate_factor < 0 or not math.isfinite(p.rate_factor):
            raise StartupError(f"parameter 'rate_factor' must be >= 0, got {p.rate_factor}")
        if p.publish_every_ticks < 1:
            raise StartupError("parameter 'publish_every_ticks' must be >= 1")
        try:
            physics = PhysicsVariant.named(p.physics)
        except ValueError as exc:
            raise StartupError(f"parameter 'physics': {exc}") from None
        sim_yaml = input_file("sim_config", p.sim_config) if p.sim_config else None
        cost_yaml = input_file("cost_config", p.cost_config) if p.cost_config else None
        if p.stats_file:
            output_file("stats_file", p.stats_file)
        try:
            config = load_sim_config(sim_yaml, cost_yaml, robot=p.robot)
        except (OSError, ValueError, TypeError, KeyError) as exc:  # RobotSpecError included
            raise StartupError(f"cannot load the simulation parameters: {exc}") from None
        config.physics = physics
        try:
            physics.check_timestep(config.controller.control_period_s)
        except ValueError as exc:
            raise StartupError(f"parameter 'physics': {exc}") from None
        try:
            self.live = LiveSimulation(config,
                                       foothold_timeout_s=p.foothold_timeout_s,
                                       command_timeout_s=p.cmd_vel_timeout_s, reset_on_fall=p.reset_on_fall,
                                       momentum_budget_kgmps=p.momentum_budget_kgmps,
                                       momentum_refill_kgmps_per_s=p.momentum_refill_kgmps_per_s)
        except ValueError as exc:
            raise StartupError(str(exc)) from None
        self.lock = threading.Lock()
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_clock = self.create_publisher(Clock, "/clock", 10)
        self.pub_joints = self.create_publisher(JointState, "joint_states", qos)
        self.pub_odom = self.create_publisher(Odometry, "odom", qos)
        self.pub_imu = self.create_publisher(Imu, "imu/data", qos)
        self.pub_gait = self.create_publisher(JointState, "gait_state", qos)
        self.pub_markers = self.create_publisher(MarkerArray, "footholds/markers", 10)
        self.pub_swing = self.create_publisher(MarkerArray, "footholds/swing", 10)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_description = self.create_publisher(String, F.ROBOT_DESCRIPTION_TOPIC, latched)
        self.pub_description.publish(F.robot_description_message(config.robot))
        # /tf where tf2_msgs is installed (a full ROS install); rclpy publishes the package's own
        # serialisation (frames.TfPayload) as it is. Pip-only installs have no tf2_msgs: there the
        # recorder and the viewer derive the same transforms from odom + joint_states.
        tf_class = F.tf_message_class()
        self.pub_tf = None
        if tf_class is not None and p.tf_rate_hz > 0:
            self.pub_tf = self.create_publisher(tf_class, F.TF_TOPIC, 100)
            self._frames = F.RobotFrames(p.odom_frame, p.base_frame, config.robot)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_ball = self.create_publisher(PoseStamped, "ball/pose", 10)
        self.pub_command = self.create_publisher(TwistStamped, "cmd_vel/applied", 10)
        self._applied = TwistStamped()
        self._applied.header.frame_id = "heading"
        cmd_type = TwistStamped if p.cmd_vel_stamped else Twist
        self.create_subscription(cmd_type, "cmd_vel", self._on_cmd_vel, 10)
        # raw payloads, decoded by the package's CDR codec (M.raw_decoder: 4x faster than rclpy's)
        self._decode_footholds = M.raw_decoder(PoseArray)
        self.create_subscription(PoseArray, "footholds", self._on_footholds, qos, raw=True)
        self.create_subscription(Vector3Stamped, "impulse", self._on_impulse, 10)
        self.create_subscription(Vector3Stamped, "throw_ball", self._on_ball, 10)
        self._payloads: dict[str, Any] = {}  # the state messages' serialised templates (made at the first tick)
        self._sent: collections.OrderedDict[int, float] = collections.OrderedDict()
        self._round_trips = Window(ROUND_TRIP_WINDOW)
        self._fallbacks_warned = 0
        self.lost = 0
        self.answered = 0
        self._first_answer = False
        self.finished = Future()
        self.exit_code = 0
        self._stop = threading.Event()
        self.create_timer(1.0, self._publish_diagnostics)
        self._thread = threading.Thread(target=self._run, name="sim_bridge", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"{self.live.sim.robot.spec.title} simulation running (physics {p.physics}, rate factor "
            f"{p.rate_factor if p.rate_factor > 0 else 'as fast as possible'}, state at "
            f"{400.0 / p.publish_every_ticks:.0f} Hz)")

    # ------------------------------------------------------------ inputs
    def _on_cmd_vel(self, msg: Any) -> None:
        tw = msg.twist if hasattr(msg, "twist") else msg
        try:
            with self.lock:
                self.live.set_command(tw.linear.x, tw.linear.y, tw.angular.z)
        except ValueError as exc:
            self.get_logger().warning(f"cmd_vel rejected: {exc}", throttle_duration_sec=2.0)

    def _on_footholds(self, data: bytes) -> None:
        now = time.perf_counter()
        try:
            msg = self._decode_footholds(data)
            xy, stamp = M.footholds_from_msg(msg)
        except ValueError as exc:
            with self.lock:
                self.live.counters.rejected_footholds += 1
            self.get_logger().warning(f"footholds rejected: {exc}", throttle_duration_sec=2.0)
            return
        key = M.stamp_key(msg.header.stamp)
        try:
            with self.lock:  # taken only as the answer to a state published here lately (LiveSimulation)
                self.live.set_footholds(xy, stamp, state_key=key)
        except ValueError as exc:
            self.get_logger().warning(f"footholds rejected: {exc}", throttle_duration_sec=2.0)
            return
        with self.lock:
            sent = self._sent.pop(key, None)
            if sent is not None:
                self._round_trips.append(now - sent)
                self.answered += 1
                if not self._first_answer:  # footholds flow from here: states published before
                    self._first_answer = True  # (the policy node not yet matched) are not lost
                    for k in [k for k in self._sent if k < key]:
                        del self._sent[k]

    def _horizontal(self, msg: Any, what: str) -> tuple[float, float]:
        """(x, y) of a Vector3Stamped in the heading frame; ValueError for NaN, an unknown frame or a
        non-zero z (pushes and throws act in the horizontal plane: a z would be ignored)."""
        x, y, z = M.vector_in_heading(msg, self.live.sim.controller.state.yaw_rad)
        if z != 0.0:
            raise ValueError(f"{what} has z = {z:g}: only horizontal {what}s are applied (x, y); "
                             "send z = 0 (nothing of this message was applied)")
        return x, y

    def _on_impulse(self, msg: Any) -> None:
        try:
            with self.lock:
                ix, iy = self._horizontal(msg, "impulse")
                self.live.push(ix, iy)  # within the momentum budget (momentum_budget_kgmps, ..._refill_...)
            self.get_logger().info(f"impulse ({ix:.1f}, {iy:.1f}) N s applied (heading frame)")
        except ValueError as exc:
            self.get_logger().warning(f"impulse rejected: {exc}", throttle_duration_sec=1.0)

    def _on_ball(self, msg: Any) -> None:
        try:
            with self.lock:
                vx, vy = self._horizontal(msg, "ball velocity")
                speed = math.hypot(vx, vy)
                self.live.throw_ball(speed_mps=speed, direction_rad=math.atan2(-vy, -vx))
            self.get_logger().info(f"4 kg ball thrown at {speed:.1f} m/s")
        except ValueError as exc:
            self.get_logger().warning(f"ball throw rejected: {exc}", throttle_duration_sec=1.0)

    # -------------------------------------------------------------- loop
    def _run(self) -> None:
        p, live = self.p, self.live
        dt = live.dt_s
        marker_every = int(round(1.0 / (p.marker_rate_hz * dt))) if p.marker_rate_hz > 0 else 0
        tf_every = max(1, int(round(1.0 / (p.tf_rate_hz * dt)))) if self.pub_tf is not None else 0
        command_every = max(1, int(round(1.0 / (p.command_rate_hz * dt)))) if p.command_rate_hz > 0 else 0
        wall0, sim0 = time.perf_counter(), live.time_s
        tick = 0
        try:
            while not self._stop.is_set() and rclpy.ok():
                if p.rate_factor > 0:
                    due = wall0 + (live.time_s + dt - sim0) / p.rate_factor
                    lag = time.perf_counter() - due
                    if lag < 0:
                        time.sleep(-lag)
                    elif lag > 0.25:  # far behind real time: do not try to catch up
                        self.get_logger().warning(
                            f"simulation runs {lag:.2f} s behind real time x{p.rate_factor}",
                            throttle_duration_sec=5.0)
                        wall0, sim0 = time.perf_counter(), live.time_s
                with self.lock:
                    live.step()
                    tick += 1
                    snap = live.snapshot() if tick % p.publish_every_ticks == 0 else None
                    fallbacks = live.counters.fallbacks
                    delay = live.counters.last_fallback_delay_s
                    applied = tuple(live.sim.controller.command.current) if command_every and \
                        tick % command_every == 0 else None
                publish_state = snap is not None
                markers_due = marker_every and tick % marker_every == 0
                tf_due = tf_every and tick % tf_every == 0
                # outside the lock, as the markers were: only this thread steps the simulation
                if (markers_due or tf_due) and snap is None:
                    snap = live.snapshot()
                swing = live.sim.controller.planned_swing_paths() if markers_due else None
                if applied is not None:
                    self._publish_command(applied, live.time_s)
                if publish_state:
                    self._publish_state(snap)
                if tf_due:
                    self.pub_tf.publish(self._frames.payload(snap.time_s, snap.base_position_world,
                                                             snap.base_quaternion_wxyz, snap.joint_positions))
                if markers_due:
                    self.pub_markers.publish(M.foothold_markers(
                        snap.foot_target_world, live.time_s, "foothold_targets", (0.1, 0.8, 0.2, 0.9),
                        legs=snap.leg_names))
                    self.pub_swing.publish(M.swing_markers(swing, live.time_s, self.p.odom_frame, legs=snap.leg_names))
                if fallbacks != self._fallbacks_warned:
                    self._fallbacks_warned = fallbacks
                    self.get_logger().warning(
                        f"footholds are stale (newest {delay:.3f} s old, timeout {p.foothold_timeout_s} s): "
                        f"the IP rule is stepping ({fallbacks} fallbacks so far)", throttle_duration_sec=2.0)
                if p.duration_s > 0 and live.time_s >= p.duration_s:
                    self._await_answers(0.2)
                    break
        except Exception as exc:  # noqa: BLE001 - reported; the node exits non-zero
            self.get_logger().error(f"simulation loop failed: {exc!r}")
            self.exit_code = 1
        finally:
            if not self.finished.done():
                self.finished.set_result(True)

    def _await_answers(self, timeout_s: float) -> None:
        """At the end of a run of ``duration_s``, give the footholds for the last states (in flight)
        up to ``timeout_s`` to come back while the executor still spins, so that they are not
        counted as lost."""
        end = time.perf_counter() + timeout_s
        while self._first_answer and time.perf_counter() < end:
            with self.lock:
                if not self._sent:
                    return
            time.sleep(0.002)

    def _publish_state(self, snap: Any) -> None:
        sec, nsec = M.stamp_parts(snap.time_s)  # every message's stamp, computed once
        key = sec * 1_000_000_000 + nsec  # (M.stamp_key of that stamp)
        if not self._payloads:  # the state's messages are published as bytes, refilled every tick (M.TickPayload)
            base = {"frame_id": self.p.base_frame}
            odom = {"odom_frame": self.p.odom_frame, "base_frame": self.p.base_frame}
            self._payloads = {kind: M.TickPayload(kind, snap, **frames) for kind, frames in
                              (("clock", {}), ("joint_state", base), ("imu", base), ("gait_state", {}),
                               ("odometry", odom))}
        payloads = self._payloads
        self.pub_clock.publish(payloads["clock"].payload_stamped(snap, sec, nsec))
        self.pub_joints.publish(payloads["joint_state"].payload_stamped(snap, sec, nsec))
        self.pub_imu.publish(payloads["imu"].payload_stamped(snap, sec, nsec))
        # the state's two halves: gait_state first, odom last; a state is out when its last half is,
        # and its round trip is timed from there (the policy node pairs the halves in either order)
        self.pub_gait.publish(payloads["gait_state"].payload_stamped(snap, sec, nsec))
        odom_bytes = payloads["odometry"].payload_stamped(snap, sec, nsec)
        timed = snap.time_s >= self.p.round_trip_from_s  # before: a warm-up, not timed
        with self.lock:  # entered before the publication, so that no answer can come before it
            self.live.state_published(key)  # the footholds that answer it are taken
            if timed:
                self._sent[key] = time.perf_counter()
                while len(self._sent) > 200:  # unanswered for 200 ticks: lost (once footholds flow)
                    self._sent.popitem(last=False)
                    if self._first_answer:
                        self.lost += 1
        self.pub_odom.publish(odom_bytes)
        if timed:
            out = time.perf_counter()
            with self.lock:
                if key in self._sent:  # not answered yet (else timed from just before the publication)
                    self._sent[key] = out
        if snap.ball_position_world is not None and snap.ball_position_world[2] < 20.0:
            self.pub_ball.publish(M.ball_pose(snap.ball_position_world, snap.time_s, self.p.odom_frame))

    def _publish_command(self, command: tuple[float, float, float], t_s: float) -> None:
        msg = self._applied
        msg.header.stamp = M.time_msg(t_s)
        msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = (float(v) for v in command)
        self.pub_command.publish(msg)

    def round_trip_figures(self) -> dict[str, float]:
        with self.lock:
            p50, p99 = self._round_trips.percentiles(50, 99)
        return {"p50_ms": p50 * 1e3, "p99_ms": p99 * 1e3, "answered": self.answered, "lost": self.lost}

    def _publish_diagnostics(self) -> None:
        fig = self.round_trip_figures()
        c = self.live.counters
        arr = DiagnosticArray()
        arr.header.stamp = M.time_msg(self.live.time_s)
        status = DiagnosticStatus(name="sim_bridge", hardware_id=f"{self.live.sim.robot.spec.name}_mujoco")
        status.level = DiagnosticStatus.OK if c.falls == 0 else DiagnosticStatus.WARN
        status.message = f"{c.falls} falls" if c.falls else "trotting"
        values = {"sim_time_s": self.live.time_s, "falls": c.falls, "impulses": c.impulses, "balls": c.balls,
                  "rejected_impulses": c.rejected_impulses, "rejected_balls": c.rejected_balls,
                  "footholds_received": c.footholds_received, "rejected_footholds": c.rejected_footholds,
                  "ip_fallback_queries": self.live.external.stale_count,
                  "command_timeouts": c.command_timeouts, "rejected_commands": c.rejected_commands,
                  "foothold_source": self.live.foothold_source, "fallbacks": c.fallbacks,
                  "last_fallback_delay_s": c.last_fallback_delay_s,
                  **{f"round_trip_{k}": v for k, v in fig.items()}}
        status.values = [KeyValue(key=k, value=f"{v:.4g}" if isinstance(v, float) else str(v))
                         for k, v in values.items()]
        arr.status.append(status)
        self.pub_diag.publish(arr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        c = self.live.counters
        with self.lock:  # states still unanswered after 0.1 s count as lost
            cutoff = time.perf_counter() - 0.1
            if self._first_answer:
                self.lost += sum(1 for sent in self._sent.values() if sent < cutoff)
            self._sent.clear()
        if self.p.stats_file:
            figures = {"sim_time_s": self.live.time_s, "falls": c.falls, "fall_reasons": c.fall_reasons,
                       "impulses": c.impulses, "balls": c.balls, "footholds_received": c.footholds_received,
                       "rejected_footholds": c.rejected_footholds, "rejected_impulses": c.rejected_impulses,
                       "rejected_balls": c.rejected_balls,
                       "ip_fallback_queries": self.live.external.stale_count, "fallbacks": c.fallbacks,
                       "last_fallback_delay_s": c.last_fallback_delay_s, **self.round_trip_figures()}
            Path(self.p.stats_file).write_text(json.dumps(figures, indent=2))
        sys.stderr.write(  # plain stderr: after SIGINT the context (and /rosout) may already be gone
            f"[sim_bridge] stopped at t = {self.live.time_s:.2f} s: {c.falls} falls, "
            f"{c.footholds_received} foothold messages, round trip {self.round_trip_figures()}\n")
