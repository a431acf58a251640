"""The test root on sys.path (the helpers ``ros_testing`` and ``repo_paths`` live here, the tests in
subfolders that mirror the code), and the fixtures shared by the tests that run nodes over DDS."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

TEST_ROOT = str(Path(__file__).resolve().parent)
if TEST_ROOT not in sys.path:  # the tests import the helpers by name from any subfolder
    sys.path.insert(0, TEST_ROOT)

from ros_testing import NodeProcess, ros_session  # noqa: E402 - after the path


@pytest.fixture
def ros(tmp_path):
    """(context, start, env): an rclpy context on a private domain, a function starting node
    processes on it (stopped at teardown), and the environment those processes get."""
    with ros_session(tmp_path, lambda env, tmp, module, *ros_args, **kw:
                     NodeProcess(module, list(ros_args), env, tmp, **kw), NodeProcess.stop) as session:
        yield session
