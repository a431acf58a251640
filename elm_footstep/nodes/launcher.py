"""Start nodes of this package as separate processes (what ``ros2 launch`` does on a full install).

Used by the demo, the benchmarks and the tests on pip-only installs, where launch/ros2cli are not available:
each node runs as ``python -m elm_footstep.nodes.<name> --ros-args ...`` (the graceful ones, which stop
cleanly on SIGINT / SIGTERM, as ``python -m elm_footstep.nodes.entry <name> ...`` with both signals blocked
until its handlers are in place, see :mod:`elm_footstep.nodes.entry`) with the environment it
needs (the venv prefix on ``AMENT_PREFIX_PATH``, the ROS domain, localhost discovery), its output in
a log file, and is stopped with SIGINT (so it closes cleanly), then SIGKILL if it hangs.
"""
from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Sequence

from .entry import GRACEFUL

NODE_MODULES = {
    "sim_bridge": "elm_footstep.nodes.sim",
    "policy": "elm_footstep.nodes.policy",
    "record": "elm_footstep.nodes.record",
    "replay": "elm_footstep.nodes.replay",
    "teleop": "elm_footstep.nodes.teleop",
    "viewer": "elm_footstep.nodes.viewer",
}


def ros_environment(domain_id: int | None = None, log_dir: Path | None = None) -> dict[str, str]:
    """The environment for node processes: this interpreter's prefix in the ament index, localhost DDS."""
    env = dict(os.environ)
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(prefixes)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    env["PYTHONUNBUFFERED"] = "1"
    # run this very package (source tree or installed), whichever the caller imported
    pkg_root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (pkg_root, env.get("PYTHONPATH", "")) if p)
    return env


def private_domain_id() -> int:
    """A ROS domain for a self-contained run (benchmarks) that other graphs on the machine do not share."""
    return random.Random(os.getpid() ^ time.time_ns()).randint(30, 99)


def _signals_blocked(then: Callable[[], None] | None) -> Callable[[], None]:
    """A ``preexec_fn`` that blocks SIGINT and SIGTERM in the child (the mask survives exec), then runs
    ``then``: a signal sent while the interpreter starts stays pending instead of raising
    KeyboardInterrupt somewhere in Python's start-up, where it can be lost."""
    def apply() -> None:
        signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))
        if then is not None:
            then()
    return apply


class NodeProcess:
    """One node process; ``stop()`` sends SIGINT and waits (then kills)."""

    def __init__(self, node: str, ros_args: Sequence[str], env: dict[str, str], log_dir: Path,
                 preexec_fn: Callable[[], None] | None = None) -> None:
        """``preexec_fn``: run in the child before the node starts (a resource limit, signal dispositions)."""
        module = NODE_MODULES.get(node, node)
        self.name = node
        graceful = next((k for k, v in GRACEFUL.items() if module == f"elm_footstep.nodes.{v}"), None)
        log_dir.mkdir(parents=True, exist_ok=True)
        self.log_path = log_dir / f"{node}.log"
        self._log = open(self.log_path, "wb")
        cmd = [sys.executable, "-m", module]
        if graceful:  # SIGINT / SIGTERM blocked until the entry module's handlers take them (pending till then)
            cmd = [sys.executable, "-m", "elm_footstep.nodes.entry", graceful]
            preexec_fn = _signals_blocked(preexec_fn)
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        self.proc = subprocess.Popen(cmd, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, preexec_fn=preexec_fn)

    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def kill(self) -> None:
        """SIGKILL: the node dies at once, as in a crash (no close(), nothing flushed)."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait(self, timeout_s: float) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return int(self.proc.returncode)


def wait_for(predicate: Callable[[], bool], timeout: float, what: str, spin: Callable[[], None] | None = None) -> None:
    """Spin (or sleep) until ``predicate()``; AssertionError naming ``what`` after ``timeout`` wall seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if spin is not None:
            spin()
        else:
            time.sleep(0.02)
        if predicate():
            return
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class RosContext:
    """An rclpy context on its own domain, with one node, for the calling process itself (a test or
    a benchmark publishing and subscribing beside the node processes)."""

    def __init__(self, domain_id: int) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(f"probe_{os.getpid()}_{domain_id}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float = 0.02) -> None:
        deadline = time.monotonic() + seconds
        while True:
            left = deadline - time.monotonic()
            self.executor.spin_once(timeout_sec=max(left, 0.0))
            if left <= 0:
                break

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` (Linux /proc), MB; NaN when it cannot be read."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (Linux /proc), s; NaN when it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")
