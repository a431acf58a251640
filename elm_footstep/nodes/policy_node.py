"""The ``policy`` node's rclpy class, :class:`PolicyNode`: state messages in, footholds out. Its
parameters, ``--help``, ``main()`` and the ROS-free parts (:class:`~elm_footstep.nodes.policy.StateHalves`,
the ``model`` parameter's resolution) are in ``elm_footstep.nodes.policy``, which imports this module
only when it builds the node.
"""
from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from elm_footstep import messages as M
from elm_footstep.features import StateError
from elm_footstep.nodes.common import StartupError, Window, declare_parameters, wall_timer
from elm_footstep.nodes.policy import PARAMS, StateAnswerer, StateHalves, resolve_policy, resolve_robot
from elm_footstep.opelm.slfn import single_thread_blas
from sim_bridge.command import VelocityCommand


class PolicyNode(Node):
    """Answers every state (odom + gait_state) with the policy's footholds."""

    def __init__(self) -> None:
        super().__init__("policy")
        p = self.p = declare_parameters(self, PARAMS)
        self.policy, what = resolve_policy(p.model, p.robot)
        frame = resolve_robot(p.robot, self.policy)
        single_thread_blas()  # small products: one thread is fastest (see SLFN docs)
        if p.state_queue_depth < 1:
            raise StartupError("parameter 'state_queue_depth' must be >= 1")
        qos = QoSProfile(depth=p.state_queue_depth, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_footholds = self.create_publisher(PoseArray, "footholds",
                                                   QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_markers = self.create_publisher(MarkerArray, "footholds/markers/policy", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # raw payloads: their fields read straight from the bytes (M.StateFieldReader: no message object
        # per half; the package's CDR codec for anything unusual), one bound method per topic
        self._halves = StateHalves()
        self._reader = M.StateFieldReader(frame.legs)
        self.create_subscription(Odometry, "odom", self._on_odom, qos, raw=True)
        self.create_subscription(JointState, "gait_state", self._on_gait, qos, raw=True)
        cmd_type = TwistStamped if p.cmd_vel_stamped else Twist
        self.create_subscription(cmd_type, "cmd_vel", self._on_cmd, 10)
        self._command = VelocityCommand()  # the controller's limits and rate limits
        self._command_t: float | None = None  # state stamp the command was last advanced to
        self._cmd_wall = -1e9
        self.commands_rejected = 0
        self.stale_events = 0
        # the state -> footholds work (ROS-free: elm_footstep.nodes.policy), published serialised
        self._answerer = StateAnswerer(self.policy, frame)
        self._xy = self._answerer.xy
        self._latency_us = Window(10_000)
        self.published = 0
        self.rejected = 0
        self._last_state_wall: float | None = None
        self._stale = False
        self._last_marker = 0.0
        # wall-clock timers: with use_sim_time a dead sim bridge stops /clock, and ROS-time timers with it
        wall_timer(self, p.diagnostics_period_s, self._report)
        wall_timer(self, 0.1, self._watch)
        self.get_logger().info(f"foothold policy: {what}, for {frame.spec.title}")

    def _on_cmd(self, msg: Any) -> None:
        tw = msg.twist if hasattr(msg, "twist") else msg
        try:
            self._command.set(tw.linear.x, tw.linear.y, tw.angular.z)  # clamped to the limits
        except ValueError as exc:
            self.commands_rejected += 1
            self.get_logger().warning(f"cmd_vel ignored: {exc}", throttle_duration_sec=2.0)
            return
        self._cmd_wall = time.monotonic()

    def _command_at(self, t_s: float, now: float) -> tuple[float, float, float]:
        """The smoothed command at state time ``t_s`` (zero target once cmd_vel is silent)."""
        c = self._command
        if now - self._cmd_wall > self.p.cmd_vel_timeout_s and any(c.target):
            c.set(0.0, 0.0, 0.0)
        if self._command_t is not None:
            dt = t_s - self._command_t  # min(max(dt, 0.0), 1.0): time may restart with the sim bridge
            dt = 0.0 if 0.0 > dt else dt
            c.advance(1.0 if 1.0 < dt else dt)
        self._command_t = t_s
        return c.current[0], c.current[1], c.current[2]

    def _on_odom(self, data: bytes) -> None:
        self._on_half(data, self._reader.odom, self._halves.add_odom_half, "odom")

    def _on_gait(self, data: bytes) -> None:
        self._on_half(data, self._reader.gait, self._halves.add_gait_half, "gait_state")

    def _on_half(self, data: bytes, read: Any, add: Any, topic: str) -> None:
        """One half of a state (raw ``odom`` or ``gait_state``): read, paired, answered when complete;
        never raises (a payload the node cannot read is rejected, counted and reported)."""
        try:
            half = read(data)
        except ValueError as exc:
            self._reject(f"{topic} payload undecodable: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 - a state the node cannot read is rejected, never fatal
            self._reject(f"{topic} payload unreadable: {exc!r}")
            return
        state = add((half[0], half[1]), half)
        if state is not None:
            self._answer(*state)

    def _reject(self, reason: Any) -> None:
        self.rejected += 1
        self.get_logger().warning(f"state rejected, no foothold: {reason}", throttle_duration_sec=2.0)

    def _answer(self, odom: tuple, gait: tuple) -> None:
        """Footholds for the state of the two halves (fields of M.StateFieldReader), published stamped
        exactly as the state. Whatever goes wrong with one state (a StateError, or anything else: a
        stamp, a policy that raises) rejects that state, counted and reported; the node goes on."""
        t0 = time.perf_counter()
        now = time.monotonic()
        sec, nsec = odom[0], odom[1]
        try:
            time_s = sec + 1e-9 * nsec
            data, st = self._answerer.answer(time_s, odom, gait, self._command_at(time_s, now))
        except StateError as exc:
            self._reject(exc)
            return
        except Exception as exc:  # noqa: BLE001 - one state the node cannot answer must not end it
            self._reject(f"cannot answer the state stamped ({sec}, {nsec}): {exc!r}")
            return
        self.pub_footholds.publish(data)
        self._latency_us.append((time.perf_counter() - t0) * 1e6)
        self.published += 1
        self._last_state_wall = now
        if self._stale:
            self._stale = False
            self.get_logger().info("state is back: publishing footholds again")
        if self.p.marker_rate_hz > 0 and now - self._last_marker >= 1.0 / self.p.marker_rate_hz:
            self._last_marker = now
            self._publish_markers(st)

    def _publish_markers(self, st: Any) -> None:
        yaw = st.yaw_rad
        c, s = np.cos(yaw), np.sin(yaw)
        world = st.hip_position_world.copy()
        world[:, 0] += c * self._xy[:, 0] - s * self._xy[:, 1]
        world[:, 1] += s * self._xy[:, 0] + c * self._xy[:, 1]
        world[:, 2] = st.terrain_height_m
        try:
            msg = M.foothold_markers(world, st.time_s, "policy_footholds", (0.9, 0.3, 0.1, 0.9),
                                      legs=self._answerer.frame.legs)
        except ValueError as exc:  # a stamp no Time carries (the footholds themselves went out)
            self.get_logger().warning(f"no markers: {exc}", throttle_duration_sec=2.0)
            return
        self.pub_markers.publish(msg)

    def _watch(self) -> None:
        if self._last_state_wall is None or self._stale:
            return
        if time.monotonic() - self._last_state_wall > self.p.state_timeout_s:
            self._stale = True
            self.stale_events += 1
            self._halves.clear()  # halves of states from a sim bridge that is gone
            self.get_logger().warning(f"state stale (none for {self.p.state_timeout_s:.2f} s): "
                                      "no footholds until it returns")

    def latency_figures(self) -> dict[str, float]:
        p50, p99 = self._latency_us.percentiles(50, 99)
        return {"latency_us_p50": p50, "latency_us_p99": p99}

    def _report(self) -> None:
        fig = self.latency_figures()
        values = {"footholds_published": self.published, "states_rejected": self.rejected,
                  "commands_rejected": self.commands_rejected, "stale": self._stale,
                  "stale_events": self.stale_events, "state_halves_dropped": self._halves.dropped, "command_vx": self._command.current[0],
                  "command_wz": self._command.current[2], **fig}
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        status = DiagnosticStatus(name="policy", hardware_id="foothold_policy")
        status.level = DiagnosticStatus.WARN if (self._stale or self.rejected) else DiagnosticStatus.OK
        status.message = "state stale" if self._stale else f"{self.published} footholds"
        status.values = [KeyValue(key=k, value=f"{v:.4g}" if isinstance(v, float) else str(v))
                         for k, v in values.items()]
        arr.status.append(status)
        self.pub_diag.publish(arr)
        if self.published:
            self.get_logger().debug(f"evaluation latency p50 {fig['latency_us_p50']:.1f} us, "
                                    f"p99 {fig['latency_us_p99']:.1f} us ({self.published} footholds)")

    def close(self) -> None:
        fig = self.latency_figures()
        # plain stderr: after SIGINT the context (and /rosout) may already be gone
        sys.stderr.write(f"[policy] {self.published} footholds published, {self.rejected} states rejected, "
                         f"evaluation latency p50 {fig['latency_us_p50']:.1f} us "
                         f"p99 {fig['latency_us_p99']:.1f} us\n")
