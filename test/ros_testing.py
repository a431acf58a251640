"""Helpers for tests that run nodes over DDS: an isolated ROS domain per test, node subprocesses,
and an in-process rclpy context (its own domain id) for publishing and subscribing."""
from __future__ import annotations

import contextlib
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from elm_footstep.nodes.launcher import RosContext, wait_for  # noqa: F401 - one definition, re-exported
from repo_paths import REPO  # noqa: F401 - re-exported

_counter = itertools.count()


def unique_domain_id() -> int:
    """A ROS_DOMAIN_ID no parallel test run shares (0..101 are the valid Fast DDS ids)."""
    return 1 + (os.getpid() * 7 + next(_counter)) % 100


@contextlib.contextmanager
def ros_session(tmp_path: Path, make: Callable[..., Any], stop: Callable[[Any], None]) -> Iterator[tuple]:
    """(context, start, env): an rclpy context on a private domain, ``start(*args, **kw)`` =
    ``make(env, tmp_path, *args, **kw)`` (each one ``stop``ped at the end), and the environment
    the started processes get."""
    domain = unique_domain_id()
    ctx = RosContext(domain)
    started: list[Any] = []
    env = ros_env(domain, tmp_path / "log")

    def start(*args, **kw):
        p = make(env, tmp_path, *args, **kw)
        started.append(p)
        return p

    yield ctx, start, env
    for p in started:
        stop(p)
    ctx.close()


def ros_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    venv = Path(sys.prefix)
    prefixes = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    if str(venv) not in prefixes:
        prefixes.append(str(venv))
    env.update(
        AMENT_PREFIX_PATH=os.pathsep.join(prefixes),
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(log_dir),
        PYTHONPATH=os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep),
        PYTHONUNBUFFERED="1",
    )
    return env


class NodeProcess:
    """A node started as ``python -m MODULE --ros-args ...``; output kept in files for messages."""

    def __init__(self, module: str, ros_args: Sequence[str], env: dict[str, str], workdir: Path, **popen: Any) -> None:
        name = module.rsplit(".", 1)[-1]
        self.out_path = workdir / f"{name}.{next(_counter)}.log"
        self._out = open(self.out_path, "wb")
        args = [sys.executable, "-m", module]
        if ros_args:
            args += ["--ros-args", *ros_args]
        popen.setdefault("stdout", self._out)
        popen.setdefault("stderr", subprocess.STDOUT)
        self.proc = subprocess.Popen(args, env=env, cwd=workdir, **popen)

    def output(self) -> str:
        self._out.flush()
        return self.out_path.read_text(errors="replace")

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"node did not exit within {timeout} s; output:\n{self.output()}") from None

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._out.close()
