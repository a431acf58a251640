"""The graceful nodes' console scripts (elm_footstep.nodes.entry) take SIGINT / SIGTERM before anything
heavy is imported: a signal that comes while the node's module is still being imported stops the node
cleanly once it is built (a recorder: a finished bag, exit 0) instead of raising KeyboardInterrupt
inside an import, where Python may print "Exception ignored" and lose it."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from elm_footstep.bags import BagReader, partial_path


def test_entry_imports_nothing_heavy():
    code = "import sys, elm_footstep.nodes.entry; print(sorted({'numpy', 'yaml', 'rclpy'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stderr


@pytest.mark.ros
def test_signal_while_the_node_module_imports_stops_the_recorder_cleanly(tmp_path):
    bag = tmp_path / "early"
    code = textwrap.dedent(f"""
        import os, signal, sys
        from elm_footstep.nodes import entry

        class SignalOnImport:  # SIGINT to this process the moment the recorder's module is imported
            def find_spec(self, name, path=None, target=None):
                if name == "elm_footstep.nodes.record":
                    os.kill(os.getpid(), signal.SIGINT)
                return None

        sys.meta_path.insert(0, SignalOnImport())
        sys.argv = ["record", "--ros-args", "-p", "output:={bag}", "-p", "topics:=['/odom:nav_msgs/msg/Odometry']"]
        sys.exit(entry.record())
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "KeyboardInterrupt" not in out.stderr, out.stderr
    assert bag.exists() and not partial_path(bag).exists(), out.stdout + out.stderr
    assert BagReader(bag).finished and BagReader(bag).info.message_count == 0
