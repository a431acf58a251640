"""The ``teleop`` node's rclpy class, :class:`Teleop`: publishes the
:class:`~elm_footstep.nodes.teleop.TeleopKeys` command on every key (and at ``repeat_rate_hz``). Its
parameters, ``--help``, ``main()``, the key map and the terminal are in ``elm_footstep.nodes.teleop``,
which imports this module only when it builds the node.
"""
from __future__ import annotations

import signal
import sys

import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.duration import Duration
from rclpy.node import Node

from elm_footstep.nodes.common import StartupError, declare_parameters, wall_timer
from elm_footstep.nodes.teleop import BANNER, PARAMS, SPEED_BINDINGS, Command, TeleopKeys, Terminal


class Teleop(Node):
    """Publishes the TeleopKeys command on every key (and at repeat_rate_hz)."""

    def __init__(self) -> None:
        super().__init__("teleop")
        self.p = declare_parameters(self, PARAMS)
        for name in ("speed", "turn", "speed_limit", "turn_limit"):
            if getattr(self.p, name) < 0:
                raise StartupError(f"parameter {name!r} must be >= 0 (got {getattr(self.p, name)})")
        self.terminal = Terminal(sys.stdin.fileno())
        self.keys = TeleopKeys(self.p.speed, self.p.turn, self.p.speed_limit, self.p.turn_limit)
        self.pub = self.create_publisher(TwistStamped if self.p.stamped else Twist, self.p.topic, 10)
        self.current = Command()
        if self.p.repeat_rate_hz > 0:
            wall_timer(self, 1.0 / self.p.repeat_rate_hz, lambda: self.send(self.current))
        self.exit_code = 0

    def send(self, command: Command) -> None:
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.linear.z = command.x, command.y, command.z
        twist.angular.z = command.yaw
        if self.p.stamped:
            msg = TwistStamped()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.header.frame_id = self.p.frame_id
            msg.twist = twist
            self.pub.publish(msg)
        else:
            self.pub.publish(twist)

    def _say(self, text: str) -> None:
        # The terminal is this node's user interface.
        sys.stdout.write(text.replace("\n", "\r\n") + "\r\n")
        sys.stdout.flush()

    def foreground(self) -> None:
        # SIGTERM or a closed terminal (SIGHUP) end the loop like Ctrl-C, so the stop command
        # is still sent on the way out.
        quit_signal: list[int] = []
        for sig in (signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, lambda signum, frame: quit_signal.append(signum))
        self.terminal.enter_raw()  # before the banner: raw output needs (and gets) \r\n
        self._say(BANNER)
        self._say(self.keys.speeds_text())
        status = 0
        while rclpy.ok() and not quit_signal:
            key = self.terminal.read_key(0.1)
            if not key:
                continue
            command = self.keys.press(key)
            if command is None:
                break
            if key in SPEED_BINDINGS:
                self._say(self.keys.speeds_text())
                if status == 14:
                    self._say(BANNER)
                status = (status + 1) % 15
            self.current = command
            self.send(command)

    def close(self) -> None:
        self.terminal.restore()
        if rclpy.ok():
            self.current = Command()
            self.send(self.current)
            # the stop command is the last thing this node says: wait (up to 1 s) until every reliable
            # subscriber has it, so that quitting right after does not drop it under load
            self.pub.wait_for_all_acked(Duration(seconds=1.0))
