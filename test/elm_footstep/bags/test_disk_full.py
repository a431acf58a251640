"""A full disk and split bags. Writes that fail (a file-size limit, RLIMIT_FSIZE with SIGXFSZ
ignored, so writes fail with EFBIG as on a full disk with ENOSPC) stop the BagWriter, and close()
still finishes a bag that BagReader, rosbags and mcap read: the messages up to the last complete
chunk, counted right in metadata.yaml. ``max_bag_size`` / ``max_bag_duration_s`` split a bag into
several .mcap files, all listed in metadata.yaml and read as one bag by BagReader and by rosbags."""
from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from elm_footstep.bags import BagReader, BagWriter, partial_path, read_metadata
from repo_paths import REPO

rosbags_highlevel = pytest.importorskip("rosbags.highlevel")

T0 = 1_700_000_000_000_000_000  # ns
PERIOD_NS = 2_500_000  # 400 Hz

# Runs in a child process under a file-size limit: writes JointStates (position[0] = their index)
# until a write fails, then closes the bag; prints what it did, exits 1 if a write failed.
_CHILD = r"""
import json, resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead of killing us
from sensor_msgs.msg import JointState
from elm_footstep.bags import BagWriteError, BagWriter
bag, limit, chunk_size, compression, n_max = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
writer = BagWriter(bag, chunk_size=chunk_size, compression=compression)
written, error, again = 0, "", ""
try:
    for i in range(n_max):
        writer.write("/joint_states", JointState(name=["LF_HAA"] * 12, position=[float(i)] * 12), T0 + i * PERIOD_NS)
        written += 1
except BagWriteError as exc:
    error = str(exc)
    try:  # a writer that failed takes no more messages
        writer.write("/joint_states", JointState(), T0 + n_max * PERIOD_NS)
    except BagWriteError as exc2:
        again = str(exc2)
writer.close()
print(json.dumps({"written": written, "kept": writer.message_count, "error": error, "again": again,
                  "errno": writer.failure.errno if writer.failure else None}))
sys.exit(1 if writer.failure else 0)
""".replace("T0", str(T0)).replace("PERIOD_NS", str(PERIOD_NS))


def _run_child(bag: Path, limit: int, chunk_size: int, compression: str = "none", n_max: int = 100_000):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    run = subprocess.run([sys.executable, "-c", _CHILD, str(bag), str(limit), str(chunk_size), compression, str(n_max)],
                         capture_output=True, text=True, timeout=120, env=env, cwd=REPO)
    lines = run.stdout.strip().splitlines()
    return run, (json.loads(lines[-1]) if lines else None)


def _check_readable(bag: Path, n: int, summary_expected: bool = True) -> None:
    """A finished bag holding exactly the first n messages, for BagReader, rosbags and mcap."""
    assert bag.is_dir() and not partial_path(bag).exists()
    reader = BagReader(bag)  # strict: any damage raises
    positions = [m.message.position[0] for m in reader.messages()]
    assert positions == [float(i) for i in range(n)]
    assert reader.damage is None and reader.finished
    assert (reader.unverified == []) == summary_expected  # its chunks matched the summary's chunk index
    info = read_metadata(bag / "metadata.yaml")
    assert info.message_count == n
    if n == 0:  # the topic's channel never reached the disk: metadata.yaml does not list it
        assert info.topics == {}
        return
    assert info.topics["/joint_states"].message_count == n
    with rosbags_highlevel.AnyReader([bag]) as rb:
        got = [rb.deserialize(raw, c.msgtype).position[0] for c, _, raw in rb.messages()]
    assert got == [float(i) for i in range(n)]
    from mcap.reader import make_reader
    with open(bag / info.files[0], "rb") as fh:
        mcap = make_reader(fh)
        summary = mcap.get_summary()
        if summary_expected:  # the summary written from what is on disk
            assert summary.statistics.message_count == n == sum(summary.statistics.channel_message_counts.values())
            assert len(summary.chunk_indexes) == summary.statistics.chunk_count
        else:  # no room for one: the file ends with a footer only
            assert summary is None
        assert sum(1 for _ in mcap.iter_messages()) == n


@pytest.mark.parametrize("compression, limit, summary", [
    ("none", 40_000, True),  # the chunk that failed left room for the summary
    ("none", 60_000, False),  # it did not: the file ends with a footer only
    ("zstd", 60_000, False),
])
def test_disk_full_while_recording_finishes_a_readable_bag(tmp_path, compression, limit, summary):
    bag = tmp_path / "full"
    run, out = _run_child(bag, limit=limit, chunk_size=4096, compression=compression)
    assert run.returncode == 1, run.stdout + run.stderr
    assert out["errno"] == errno.EFBIG and "File too large" in out["error"], out
    assert "already stopped by a failed write" in out["again"], out
    assert 0 < out["kept"] <= out["written"]  # the messages of the chunk that did not fit are lost
    assert "no more messages are written" in run.stderr and "lost with the failed write" in run.stderr
    assert ("no room for a summary" in run.stderr) == (not summary), run.stderr
    _check_readable(bag, out["kept"], summary)


def test_disk_full_when_finishing_still_finishes_the_bag(tmp_path):
    """Nothing written before close() (one big chunk in memory): the chunk cannot be written when
    the bag is finished; close() does not fail again but ends the file where the disk did."""
    bag = tmp_path / "late"
    run, out = _run_child(bag, limit=20_000, chunk_size=10_000_000, n_max=200)
    assert run.returncode == 1, run.stdout + run.stderr
    assert out["written"] == 200 and out["kept"] == 0 and out["errno"] == errno.EFBIG, out
    assert "finishing late_0.mcap failed" in run.stderr
    _check_readable(bag, 0)


def _joint_states(writer: BagWriter, n: int, period_ns: int = PERIOD_NS) -> None:
    from sensor_msgs.msg import JointState
    for i in range(n):
        writer.write("/joint_states", JointState(name=["LF_HAA"] * 12, position=[float(i)] * 12), T0 + i * period_ns)


def test_split_by_size(tmp_path):
    bag = tmp_path / "split"
    with BagWriter(bag, chunk_size=2048, max_bag_size=8_000) as writer:
        _joint_states(writer, 300)
    info = read_metadata(bag / "metadata.yaml")
    assert len(info.files) >= 4 and info.files == [f"split_{i}.mcap" for i in range(len(info.files))]
    assert sorted(p.name for p in bag.glob("*.mcap")) == sorted(info.files)
    sizes = [(bag / f).stat().st_size for f in info.files]
    assert all(s < 8_000 + 2 * 2048 + 4096 for s in sizes)  # the limit, passed by up to a chunk (+ the summary)
    document = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert sum(f["message_count"] for f in document["files"]) == 300 == info.message_count
    _check_readable_split(bag, 300)


def test_split_by_duration(tmp_path):
    bag = tmp_path / "minutes"
    with BagWriter(bag, max_bag_duration_s=1.0) as writer:
        _joint_states(writer, 35, period_ns=100_000_000)  # 3.5 s
    document = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert document["relative_file_paths"] == [f"minutes_{i}.mcap" for i in range(4)]
    assert [f["message_count"] for f in document["files"]] == [10, 10, 10, 5]
    assert [f["starting_time"]["nanoseconds_since_epoch"] for f in document["files"]] == [T0 + k * 10**9 for k in range(4)]
    assert document["duration"]["nanoseconds"] == 34 * 100_000_000
    _check_readable_split(bag, 35)


def _check_readable_split(bag: Path, n: int) -> None:
    reader = BagReader(bag)
    assert [m.message.position[0] for m in reader.messages()] == [float(i) for i in range(n)]
    assert reader.damage is None and reader.topics["/joint_states"].message_count == n
    with rosbags_highlevel.AnyReader([bag]) as rb:  # rosbags reads multi-file rosbag2 bags
        got = [rb.deserialize(raw, c.msgtype).position[0] for c, _, raw in rb.messages()]
        assert sum(c.msgcount for c in rb.connections) == n
    assert got == [float(i) for i in range(n)]


class _FullDisk:
    """A disk of ``free`` bytes shared by every file the writer makes: writes past it fail with
    ENOSPC after writing what fits (as a real full disk does)."""

    def __init__(self, free: int) -> None:
        self.free = free

    def sink(self, base):
        disk = self

        class Sink(base):
            def write(self, data):
                view = memoryview(data).cast("B")
                if view.nbytes > disk.free:
                    os.write(self.fd, view[:disk.free])
                    disk.free = 0
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                disk.free -= view.nbytes
                return super().write(data)
        return Sink


@pytest.mark.parametrize("free", [500, 3_000, 9_000, 17_000, 23_456, 31_000])
def test_full_disk_across_split_files(tmp_path, monkeypatch, free):
    """ENOSPC whichever file it hits (the first, a later one, while finishing one, while starting the
    next): the bag lists exactly the files on disk and every message it counts is readable."""
    from elm_footstep.bags import BagWriteError
    from elm_footstep.bags import writer as writer_module

    monkeypatch.setattr(writer_module, "_Sink", _FullDisk(free).sink(writer_module._Sink))
    bag = tmp_path / "enospc"
    writer = BagWriter(bag, chunk_size=2048, max_bag_size=6_000)
    with pytest.raises(BagWriteError, match="No space left on device"):
        _joint_states(writer, 5000)
    writer.close()
    assert writer.failure is not None and writer.failure.errno == errno.ENOSPC
    info = read_metadata(bag / "metadata.yaml")
    assert sorted(p.name for p in bag.glob("*.mcap")) == sorted(info.files) == sorted(writer.files)
    reader = BagReader(bag)
    positions = [m.message.position[0] for m in reader.messages()]
    assert positions == [float(i) for i in range(len(positions))] and len(positions) == info.message_count
    if positions:
        with rosbags_highlevel.AnyReader([bag]) as rb:
            assert sum(1 for _ in rb.messages()) == len(positions)
