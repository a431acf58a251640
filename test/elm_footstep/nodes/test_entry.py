"""The graceful nodes' console scripts (elm_footstep.nodes.entry) take SIGINT / SIGTERM before anything
heavy is imported: a signal that comes while the node's module is still being imported stops the node
cleanly once it is built (a recorder: a finished bag, exit 0) instead of raising KeyboardInterrupt
inside an import, where Python may print "Exception ignored" and lose it."""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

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


def test_entry_module_names_its_nodes():
    out = subprocess.run([sys.executable, "-m", "elm_footstep.nodes.entry", "nope"], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "record,replay,sim_bridge,viewer" in out.stderr, out.stderr


@pytest.mark.ros
@pytest.mark.parametrize("delay_s", [0.0, 0.15, 0.3, 0.6])
def test_launched_recorder_signalled_while_starting_ends_without_a_partial_bag(tmp_path, delay_s):
    """The launcher (demo, benchmarks, fault checks) starts the recorder through the entry module, so a
    SIGINT at any moment of its start-up ends it: no bag at all, or a finished one; never a recorder that
    runs on (the fault check's SIGINT 0.71 s after start was lost when it ran ``-m ...nodes.record``)."""
    from elm_footstep.nodes.launcher import NodeProcess, private_domain_id, ros_environment

    bag = tmp_path / "b"
    env = ros_environment(private_domain_id(), tmp_path / "log")
    rec = NodeProcess("record", ["-p", f"output:={bag}", "-p", "topics:=['/odom:nav_msgs/msg/Odometry']"], env,
                      tmp_path / "log")
    assert rec.proc.args[1:4] == ["-m", "elm_footstep.nodes.entry", "record"]
    time.sleep(delay_s)
    rec.signal(signal.SIGINT)
    code = rec.wait(60)
    out = rec.output()
    rec.stop()
    assert code is not None, out
    assert not partial_path(bag).exists(), out
    if bag.exists():
        assert code == 0 and BagReader(bag).finished, out


def test_launcher_starts_graceful_nodes_with_the_signals_blocked_until_their_handlers_exist():
    """The blocked mask survives exec, so a signal sent while the interpreter starts stays pending; the
    entry module unblocks both once its handlers are in place, and the pending one reaches the node."""
    from elm_footstep.nodes.launcher import _signals_blocked

    code = "import signal; print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))"
    out = subprocess.run([sys.executable, "-c", code], preexec_fn=_signals_blocked(None),
                         capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == str(sorted([int(signal.SIGINT), int(signal.SIGTERM)])), out.stderr
    code = ("import os, signal, sys; sys.argv = ['x', 'nope']\n"
            "os.kill(os.getpid(), signal.SIGINT)  # while blocked: pending, no KeyboardInterrupt\n"
            "from elm_footstep.nodes import entry\n"
            "import types; sys.modules['elm_footstep.nodes.nope'] = types.SimpleNamespace(main=lambda early_signals:"
            " print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])), early_signals) or 0)\n"
            "sys.exit(entry._graceful('nope'))")
    out = subprocess.run([sys.executable, "-c", code], preexec_fn=_signals_blocked(None), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"[] [{int(signal.SIGINT)}]", out.stdout + out.stderr
