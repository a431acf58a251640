"""Teleop: the teleop_twist_keyboard key map, and the node driven through a pseudo-terminal with a
subscriber checking the Twist / TwistStamped it publishes."""
from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from elm_footstep.nodes.teleop import Command, TeleopKeys
from ros_testing import REPO, NodeProcess, ros_env, ros_session, unique_domain_id, wait_for


def test_keymap_matches_teleop_twist_keyboard():
    keys = TeleopKeys()
    assert keys.press("i") == Command(0.5, 0, 0, 0)
    assert keys.press("o") == Command(0.5, 0, 0, -1.0)
    assert keys.press("m") == Command(-0.5, 0, 0, -1.0)
    assert keys.press("q") == Command(-0.55, 0, 0, -1.1)      # speed keys rescale the current motion
    assert keys.press("J") == Command(0, 0.55, 0, 0)           # shift: holonomic
    assert keys.press(">") == Command(-0.55, -0.55, 0, 0)
    assert keys.press("t") == Command(0, 0, 0.55, 0)
    assert keys.press("w").z == pytest.approx(0.605)
    keys.press("e")
    assert keys.turn == pytest.approx(1.21)
    keys.press("c")
    keys.press("c")
    assert keys.turn == pytest.approx(1.1 * 1.1 * 0.9 * 0.9)
    assert keys.press("k") == Command()                          # anything else stops
    assert keys.press(" ") == Command()
    assert keys.press("\x03") is None                            # Ctrl-C quits


def test_speed_limits():
    keys = TeleopKeys(speed=0.5, turn=1.0, speed_limit=0.6, turn_limit=1.05)
    for _ in range(5):
        keys.press("q")
    assert keys.speed == 0.6 and keys.turn == 1.05
    keys.press("i")
    assert keys.command.x == 0.6


class Pty:
    """A teleop process whose stdin/stdout is a pseudo-terminal."""

    def __init__(self, env, workdir: Path, *ros_args: str) -> None:
        master, slave = os.openpty()
        self.master = master
        self.node = NodeProcess("elm_footstep.nodes.teleop", list(ros_args), env, workdir,
                                stdin=slave, stdout=slave, stderr=slave)
        os.close(slave)
        self.text = ""

    def drain(self) -> None:
        while select.select([self.master], [], [], 0)[0]:
            try:
                chunk = os.read(self.master, 4096)
            except OSError:
                return
            if not chunk:
                return
            self.text += chunk.decode(errors="replace")

    def send(self, key: str) -> None:
        os.write(self.master, key.encode())

    def close(self) -> None:
        self.node.stop()
        os.close(self.master)


@pytest.fixture
def ros(tmp_path):
    """The shared fixture's session, its nodes started on a pseudo-terminal (``Pty``)."""
    with ros_session(tmp_path, Pty, Pty.close) as session:
        yield session


def _drive(ctx, pty, received, steps, value):
    def spin():
        ctx.spin(0.05)
        pty.drain()

    wait_for(lambda: "currently:" in pty.text, 20, "the teleop banner", spin=spin)
    # Discovery is not symmetric: we may see the publisher before it sees us, and a message sent
    # then is lost. The first key of each test is idempotent, so it is re-sent until one arrives.
    first_key, first_expected = steps[0]
    deadline = time.monotonic() + 20
    while not (received and value(received[-1]) == pytest.approx(first_expected)):
        assert time.monotonic() < deadline, f"no cmd_vel {first_expected} after key {first_key!r}"
        pty.send(first_key)
        for _ in range(20):
            spin()
            if received:
                break
    for key, expected in steps[1:]:
        count = len(received)
        pty.send(key)
        wait_for(lambda: len(received) > count and value(received[-1]) == pytest.approx(expected), 10,
                 f"cmd_vel {expected} after key {key!r}; got {[value(m) for m in received[-3:]]}", spin=spin)
    return spin


@pytest.mark.ros
def test_teleop_in_a_pty_publishes_twist(ros):
    from geometry_msgs.msg import Twist

    ctx, start, _ = ros
    received = []
    sub = ctx.node.create_subscription(Twist, "cmd_vel", received.append, 10)
    pty = start()
    wait_for(lambda: sub.get_publisher_count() > 0, 20, "the teleop publisher", spin=ctx.spin)

    def value(m):
        return (m.linear.x, m.linear.y, m.linear.z, m.angular.z)

    steps = [("i", (0.5, 0, 0, 0)), ("q", (0.55, 0, 0, 0)), ("J", (0, 0.55, 0, 0)),
             ("u", (0.55, 0, 0, 1.1)), ("x", (0.495, 0, 0, 1.1)), ("k", (0, 0, 0, 0)), ("l", (0, 0, 0, -1.1))]
    spin = _drive(ctx, pty, received, steps, value)
    assert "speed 0.55" in pty.text and "u    i    o" in pty.text
    pty.send("\x03")
    wait_for(lambda: pty.node.proc.poll() is not None, 10, "teleop to quit on Ctrl-C", spin=spin)
    assert pty.node.proc.returncode == 0, pty.text
    ctx.spin(0.3)
    assert value(received[-1]) == (0, 0, 0, 0)   # a stop command on exit


@pytest.mark.ros
def test_teleop_stamped_from_params_file(ros):
    from geometry_msgs.msg import TwistStamped

    ctx, start, _ = ros
    received = []
    sub = ctx.node.create_subscription(TwistStamped, "cmd_vel", received.append, 10)
    pty = start("--params-file", str(REPO / "config" / "teleop.yaml"), "-p", "stamped:=true")
    wait_for(lambda: sub.get_publisher_count() > 0, 20, "the teleop publisher", spin=ctx.spin)

    def value(m):
        return (m.twist.linear.x, m.twist.angular.z)

    spin = _drive(ctx, pty, received, [("o", (0.2, -0.25)), ("e", (0.2, -0.275)), ("e", (0.2, -0.3025))], value)
    assert received[-1].header.frame_id == "base"
    assert received[-1].header.stamp.sec > 0
    count = len(received)
    wait_for(lambda: len(received) >= count + 3, 5, "repeats at repeat_rate_hz", spin=spin)  # 10 Hz in the file
    assert value(received[-1]) == pytest.approx((0.2, -0.3025))
    pty.node.signal(signal.SIGTERM)
    wait_for(lambda: pty.node.proc.poll() is not None, 10, "teleop to quit on SIGTERM", spin=spin)
    assert pty.node.proc.returncode == 0, pty.text
    ctx.spin(0.3)
    assert value(received[-1]) == (0.0, 0.0)   # the stop command, on SIGTERM too


@pytest.mark.ros
def test_teleop_without_a_terminal_fails_clearly(tmp_path):
    env = ros_env(unique_domain_id(), tmp_path / "log")
    env["PYTHONPATH"] = str(REPO)
    result = subprocess.run([sys.executable, "-m", "elm_footstep.nodes.teleop"], stdin=subprocess.DEVNULL,
                            capture_output=True, text=True, env=env, timeout=60, cwd=tmp_path)
    assert result.returncode == 2
    assert "stdin is not a TTY" in result.stderr
