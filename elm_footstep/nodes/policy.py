"""``policy``: the foothold policy node: state messages in, footholds for the four legs out.

Loads an SLFN model file (parameter ``model``; empty = the shipped model when the package has one,
``ip`` = the inverted-pendulum rule through the same interface) and answers every state of the sim
bridge (``odom`` + ``gait_state`` with the same stamp, and the latest ``cmd_vel``) with a
``footholds`` PoseArray stamped like that state (leg order LF, RF, LH, RH; positions relative to
each hip in the heading frame, see ``elm_footstep.messages``) and ``footholds/markers``. The state
goes through the same message → feature map as the trainer's dataset builder
(``elm_footstep.features``). A state with NaN/inf or wrong sizes gives no foothold: it is counted
and warned about (throttled). The command is the one the sim bridge's controller follows: ``cmd_vel``
targets bounded and rate-limited by the controller's own ``VelocityCommand`` (advanced with the
states' stamps), so floods, flapping publishers or garbage give a bounded, smooth command feature.
When the state stops (``state_timeout_s`` of wall time: the sim bridge died or hangs) the node
reports it stale (log and ``/diagnostics``, on the wall clock, so also with ``use_sim_time`` when
``/clock`` stops) and publishes nothing; it resumes by itself when states return, also from a
restarted sim bridge whose time starts again at zero. The evaluation latency is logged and published
on ``/diagnostics``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from elm_footstep.nodes.common import (EXECUTOR_PARAM, NodeSpec, Param, StartupError, Window, declare_parameters,
                                       run_node, wall_timer)

PARAMS = (
    Param("model", "", "SLFN model file (.xml or .slfn); empty = the shipped model if any, else the IP rule; "
                       "'ip' = the inverted-pendulum rule"),
    Param("cmd_vel_stamped", False, "subscribe cmd_vel as geometry_msgs/TwistStamped instead of Twist"),
    Param("cmd_vel_timeout_s", 0.5, "a cmd_vel silent this long (wall s) counts as a zero command (as the sim bridge does)"),
    Param("state_timeout_s", 0.5, "no state for this long (wall s): report it stale"),
    Param("marker_rate_hz", 20.0, "rate of footholds/markers, Hz (0 = off)"),
    Param("state_queue_depth", 40, "states queued per topic (reliable, keep last; 40 = 100 ms at 400 Hz): a stall "
                                   "of the process shorter than that loses no state (its backlog is answered in a "
                                   "few ms); a longer one answers the newest states instead of the whole backlog"),
    Param("diagnostics_period_s", 1.0, "period of the latency report on /diagnostics and the log, s"),
    EXECUTOR_PARAM,
)

SHIPPED_MODEL = "config/models/starleth_footholds.slfn"


class StateHalves:
    """Pairs the two messages of one state, ``odom`` and ``gait_state``, by their stamp.

    Each topic arrives in order but the two are not synchronised: either half may come first, and
    the other half of a state may come after halves of later states. Every state whose two halves
    both arrive is returned exactly once; since each topic is in order, states complete in stamp
    order, so a half older than a completed state can no longer complete and is dropped. At most
    ``keep`` unpaired halves per topic are kept (a half whose partner never comes).
    """

    def __init__(self, keep: int = 8) -> None:
        self.keep = keep
        self._odom: dict[tuple[int, int], Any] = {}
        self._gait: dict[tuple[int, int], Any] = {}
        self.dropped = 0  # halves that never found their partner

    def add_odom(self, msg: Any) -> tuple[Any, Any] | None:
        """(odom, gait) when ``msg`` completes a state, else None."""
        other = self._add(msg, self._gait, self._odom)
        return None if other is None else (msg, other)

    def add_gait(self, msg: Any) -> tuple[Any, Any] | None:
        """(odom, gait) when ``msg`` completes a state, else None."""
        other = self._add(msg, self._odom, self._gait)
        return None if other is None else (other, msg)

    def clear(self) -> None:
        self.dropped += len(self._odom) + len(self._gait)
        self._odom.clear()
        self._gait.clear()

    def _add(self, msg: Any, others: dict, mine: dict) -> Any:
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        other = others.pop(stamp, None)
        if other is None:
            mine[stamp] = msg
            while len(mine) > self.keep:
                del mine[next(iter(mine))]
                self.dropped += 1
            return None
        for d in (others, mine):
            old = [k for k in d if k < stamp]
            for k in old:
                del d[k]
            self.dropped += len(old)
        return other


def shipped_model() -> Path | None:
    """The model shipped with the package (installed share/ or the source tree), if any."""
    from elm_footstep.share import share_file

    return share_file(SHIPPED_MODEL)


def resolve_policy(spec: str) -> tuple[Any, str]:
    """(policy, description) for the ``model`` parameter; StartupError names a bad path."""
    from sim_bridge.footholds import InvertedPendulumPolicy

    from elm_footstep.opelm import ModelFileError
    from elm_footstep.policies import load_policy

    spec = spec.strip()
    if spec.lower() == "ip":
        return InvertedPendulumPolicy(), "the inverted-pendulum rule"
    path = Path(spec) if spec else shipped_model()
    if path is None:
        return InvertedPendulumPolicy(), "the inverted-pendulum rule (no model ships with this package yet)"
    try:
        return load_policy(path), f"SLFN model {path}"
    except ModelFileError as exc:
        raise StartupError(f"cannot load the foothold model: {exc}") from None
    except ValueError as exc:
        raise StartupError(f"{path}: not a foothold model: {exc}") from None


def _make_node() -> Any:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseArray, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from elm_footstep import messages as M
    from elm_footstep.features import StateError, state_from_messages
    from elm_footstep.opelm.slfn import single_thread_blas
    from sim_bridge.command import VelocityCommand
    from sim_bridge.footholds import FootholdState

    class PolicyNode(Node):
        def __init__(self) -> None:
            super().__init__("policy")
            p = self.p = declare_parameters(self, PARAMS)
            self.policy, what = resolve_policy(p.model)
            single_thread_blas()  # small products: one thread is fastest (see SLFN docs)
            if p.state_queue_depth < 1:
                raise StartupError("parameter 'state_queue_depth' must be >= 1")
            qos = QoSProfile(depth=p.state_queue_depth, reliability=ReliabilityPolicy.RELIABLE)
            self.pub_footholds = self.create_publisher(PoseArray, "footholds",
                                                       QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
            self.pub_markers = self.create_publisher(MarkerArray, "footholds/markers/policy", 10)
            self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
            # raw payloads, decoded by the package's CDR codec (M.raw_decoder: 4-7x faster than rclpy's)
            self._halves = StateHalves()
            for msg_type, topic, add in ((Odometry, "odom", self._halves.add_odom),
                                         (JointState, "gait_state", self._halves.add_gait)):
                decode = M.raw_decoder(msg_type)
                self.create_subscription(msg_type, topic, lambda data, d=decode, a=add, t=topic: self._on_half(data, d, a, t),
                                         qos, raw=True)
            cmd_type = TwistStamped if p.cmd_vel_stamped else Twist
            self.create_subscription(cmd_type, "cmd_vel", self._on_cmd, 10)
            self._diag_types = (DiagnosticArray, DiagnosticStatus, KeyValue)
            self._command = VelocityCommand()  # the controller's limits and rate limits
            self._command_t: float | None = None  # state stamp the command was last advanced to
            self._cmd_wall = -1e9
            self.commands_rejected = 0
            self.stale_events = 0
            self._state = FootholdState()
            self._footholds = M.FootholdsPayload()  # published serialised: cheaper than a PoseArray object
            self._xy = np.zeros((4, 2))
            self._latency_us = Window(10_000)
            self.published = 0
            self.rejected = 0
            self._last_state_wall: float | None = None
            self._stale = False
            self._last_marker = 0.0
            self._M, self._StateError, self._state_from = M, StateError, state_from_messages
            # wall-clock timers: with use_sim_time a dead sim bridge stops /clock, and ROS-time timers with it
            wall_timer(self, p.diagnostics_period_s, self._report)
            wall_timer(self, 0.1, self._watch)
            self.get_logger().info(f"foothold policy: {what}")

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
                c.advance(min(max(t_s - self._command_t, 0.0), 1.0))  # time may restart with the sim bridge
            self._command_t = t_s
            return c.current[0], c.current[1], c.current[2]

        def _on_half(self, data: bytes, decode: Any, add: Any, topic: str) -> None:
            """One half of a state (raw ``odom`` or ``gait_state``): decoded, paired, answered when complete."""
            try:
                msg = decode(data)
            except ValueError as exc:
                self._reject(f"{topic} payload undecodable: {exc}")
                return
            state = add(msg)
            if state is not None:
                self._answer(*state)

        def _reject(self, reason: Any) -> None:
            self.rejected += 1
            self.get_logger().warning(f"state rejected, no foothold: {reason}", throttle_duration_sec=2.0)

        def _answer(self, odom: Any, gait: Any) -> None:
            t0 = time.perf_counter()
            now = time.monotonic()
            cmd = self._command_at(self._M.stamp_s(odom.header.stamp), now)
            try:
                st = self._state_from(odom, gait, cmd, self._state)
                self.policy.footholds(st, out=self._xy)
                if not np.all(np.isfinite(self._xy)):
                    raise self._StateError("the policy produced a non-finite foothold")
            except self._StateError as exc:
                self._reject(exc)
                return
            self.pub_footholds.publish(self._footholds.payload(self._xy, st.time_s))
            self._latency_us.append((time.perf_counter() - t0) * 1e6)
            self.published += 1
            self._last_state_wall = now
            if self._stale:
                self._stale = False
                self.get_logger().info("state is back: publishing footholds again")
            if self.p.marker_rate_hz > 0 and now - self._last_marker >= 1.0 / self.p.marker_rate_hz:
                self._last_marker = now
                yaw = st.yaw_rad
                c, s = np.cos(yaw), np.sin(yaw)
                world = st.hip_position_world.copy()
                world[:, 0] += c * self._xy[:, 0] - s * self._xy[:, 1]
                world[:, 1] += s * self._xy[:, 0] + c * self._xy[:, 1]
                world[:, 2] = st.terrain_height_m
                self.pub_markers.publish(self._M.foothold_markers(world, st.time_s, "policy_footholds",
                                                                  (0.9, 0.3, 0.1, 0.9)))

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
            DiagnosticArray, DiagnosticStatus, KeyValue = self._diag_types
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

    return PolicyNode()


SPEC = NodeSpec(
    name="policy",
    executable="policy",
    summary=__doc__ or "",
    params=PARAMS,
    factory=_make_node,
    notes="Example: policy --ros-args -p model:=config/models/starleth_footholds.slfn",
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
