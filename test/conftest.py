"""Fixtures shared by the tests that run nodes over DDS."""
from __future__ import annotations

import pytest

from ros_testing import NodeProcess, RosContext, ros_env, unique_domain_id


@pytest.fixture
def ros(tmp_path):
    """(context, start, env): an rclpy context on a private domain, a function starting node
    processes on it (stopped at teardown), and the environment those processes get."""
    domain = unique_domain_id()
    ctx = RosContext(domain)
    procs: list[NodeProcess] = []
    env = ros_env(domain, tmp_path / "log")

    def start(module, *ros_args, **kw):
        p = NodeProcess(module, list(ros_args), env, tmp_path, **kw)
        procs.append(p)
        return p

    yield ctx, start, env
    for p in procs:
        p.stop()
    ctx.close()
