"""``teleop``: keyboard teleoperation in the terminal, publishing ``cmd_vel`` like teleop_twist_keyboard.

Same keys and speed steps as ROS 2's teleop_twist_keyboard (not on PyPI): ``u i o / j k l / m , .``
move and turn, shift (``U I O / J K L / M < >``) moves holonomically, ``t``/``b`` up/down,
``q/z`` scale both speeds by 1.1/0.9, ``w/x`` linear only, ``e/c`` angular only; any other key
stops. Publishes geometry_msgs/Twist, or TwistStamped (``stamped: true``, stamped with the node's
clock, ``use_sim_time`` honoured) in ``frame_id``. Ctrl-C, SIGTERM or closing the terminal quits,
after sending a zero command.
With ``repeat_rate_hz`` > 0 the last command is re-sent at that rate, so a ``cmd_vel`` watchdog
(the sim bridge's) does not stop the robot between key presses.
"""
from __future__ import annotations

import os
import select
from dataclasses import dataclass
from typing import Sequence

from elm_footstep.nodes.common import AT_LEAST_0, NodeSpec, Param, StartupError, run_node

PARAMS = (
    Param("speed", 0.5, "initial linear speed, m/s", range=AT_LEAST_0),
    Param("turn", 1.0, "initial angular speed, rad/s", range=AT_LEAST_0),
    Param("speed_limit", 1000.0, "linear speed never exceeds this, m/s", range=AT_LEAST_0),
    Param("turn_limit", 1000.0, "angular speed never exceeds this, rad/s", range=AT_LEAST_0),
    Param("stamped", False, "publish geometry_msgs/TwistStamped instead of Twist"),
    Param("frame_id", "", "frame_id of TwistStamped messages"),
    Param("topic", "cmd_vel", "topic to publish on"),
    Param("repeat_rate_hz", 0.0, "re-send the current command at this rate, Hz (0 = only on key presses)", range=AT_LEAST_0),
)

# key -> (x, y, z, th), as in teleop_twist_keyboard
MOVE_BINDINGS: dict[str, tuple[int, int, int, int]] = {
    "i": (1, 0, 0, 0), "o": (1, 0, 0, -1), "j": (0, 0, 0, 1), "l": (0, 0, 0, -1),
    "u": (1, 0, 0, 1), ",": (-1, 0, 0, 0), ".": (-1, 0, 0, 1), "m": (-1, 0, 0, -1),
    "O": (1, -1, 0, 0), "I": (1, 0, 0, 0), "J": (0, 1, 0, 0), "L": (0, -1, 0, 0),
    "U": (1, 1, 0, 0), "<": (-1, 0, 0, 0), ">": (-1, -1, 0, 0), "M": (-1, 1, 0, 0),
    "t": (0, 0, 1, 0), "b": (0, 0, -1, 0),
}
# key -> (linear factor, angular factor)
SPEED_BINDINGS: dict[str, tuple[float, float]] = {
    "q": (1.1, 1.1), "z": (0.9, 0.9), "w": (1.1, 1.0), "x": (0.9, 1.0), "e": (1.0, 1.1), "c": (1.0, 0.9),
}
QUIT_KEYS = ("\x03", "\x04")  # Ctrl-C, Ctrl-D

BANNER = """
This node takes keypresses from the keyboard and publishes them
as Twist/TwistStamped messages. It works best with a US keyboard layout.
---------------------------
Moving around:
   u    i    o
   j    k    l
   m    ,    .

For Holonomic mode (strafing), hold down the shift key:
---------------------------
   U    I    O
   J    K    L
   M    <    >

t : up (+z)
b : down (-z)

anything else : stop

q/z : increase/decrease max speeds by 10%
w/x : increase/decrease only linear speed by 10%
e/c : increase/decrease only angular speed by 10%

CTRL-C to quit
"""


@dataclass(frozen=True)
class Command:
    """One velocity command: linear x, y, z in m/s, angular z in rad/s."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0


class TeleopKeys:
    """The keyboard state machine of teleop_twist_keyboard; no terminal, no ROS."""

    def __init__(self, speed: float = 0.5, turn: float = 1.0,
                 speed_limit: float = 1000.0, turn_limit: float = 1000.0) -> None:
        self.speed_limit, self.turn_limit = float(speed_limit), float(turn_limit)
        self.speed = min(float(speed), self.speed_limit)
        self.turn = min(float(turn), self.turn_limit)
        self.direction = (0, 0, 0, 0)

    @property
    def command(self) -> Command:
        x, y, z, th = self.direction
        return Command(x * self.speed, y * self.speed, z * self.speed, th * self.turn)

    def press(self, key: str) -> Command | None:
        """Apply one key; returns the command to publish, or None for a quit key."""
        if key in QUIT_KEYS:
            return None
        if key in MOVE_BINDINGS:
            self.direction = MOVE_BINDINGS[key]
        elif key in SPEED_BINDINGS:
            fl, fa = SPEED_BINDINGS[key]
            self.speed = min(self.speed_limit, self.speed * fl)
            self.turn = min(self.turn_limit, self.turn * fa)
        else:
            self.direction = (0, 0, 0, 0)
        return self.command

    def speeds_text(self) -> str:
        return f"currently:\tspeed {self.speed}\tturn {self.turn} "


class Terminal:
    """Reads single keys from a TTY kept in raw mode until :meth:`restore`.

    Raw for the whole session (teleop_twist_keyboard switches per key, and loses keys typed between
    two reads: switching modes flushes pending input). Ctrl-C arrives as a key, so the node can send
    its stop command before quitting.
    """

    def __init__(self, fd: int) -> None:
        import termios
        if not os.isatty(fd):
            raise StartupError("teleop needs an interactive terminal: stdin is not a TTY "
                               "(run it in its own shell, e.g. 'ros2 run elm_footstep teleop')")
        self.fd = fd
        self.saved = termios.tcgetattr(fd)
        self.raw = False

    def enter_raw(self) -> None:
        if not self.raw:
            import termios
            import tty
            tty.setraw(self.fd, termios.TCSANOW)
            self.raw = True

    def read_key(self, timeout_s: float) -> str:
        """One key, or '' if none came within ``timeout_s``."""
        self.enter_raw()
        ready, _, _ = select.select([self.fd], [], [], timeout_s)
        return os.read(self.fd, 1).decode("utf-8", "replace") if ready else ""

    def restore(self) -> None:
        import termios
        if self.raw:
            self.raw = False
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
            except (termios.error, OSError):  # the terminal is gone (SIGHUP): nothing to restore
                pass


SPEC = NodeSpec(
    name="teleop",
    executable="teleop",
    summary=__doc__ or "",
    params=PARAMS,
    node_class="elm_footstep.nodes.teleop_node:Teleop",  # imported when the node is built: --help needs no rclpy
    notes=BANNER.strip(),
)


def main(argv: Sequence[str] | None = None) -> int:
    return run_node(SPEC, argv)


if __name__ == "__main__":
    raise SystemExit(main())
