"""Damaged bags: a file cut at any byte yields every complete message before the cut, then a typed
error naming the file and the offset where the damage starts; garbage never crashes the reader."""
from __future__ import annotations

import shutil

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from elm_footstep.bags import (
    BagCorruptError,
    BagDamagedError,
    BagError,
    BagReader,
    BagTruncatedError,
    BagWriter,
)
from repo_paths import REPO

N = 60


def _write(path, compression="none", chunk_size=2048):
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState

    with BagWriter(path, compression=compression, chunk_size=chunk_size) as w:
        for i in range(N):
            w.write("/joint_states", JointState(name=["LF_KFE"], position=[float(i)]), 1000 + i)
            t = Twist()
            t.linear.x = float(i)
            w.write("/cmd_vel", t, 1000 + i)
    return path / f"{path.name}_0.mcap"


@pytest.fixture(scope="module", params=["none", "zstd"])
def mcap(request, tmp_path_factory):
    return _write(tmp_path_factory.mktemp(f"dmg_{request.param}") / "b", compression=request.param)


def _values(messages):
    out = []
    for m in messages:
        out.append(m.message.position[0] if m.topic == "/joint_states" else m.message.linear.x)
    return out


def _expected_prefix(n):
    """The first n messages in write order."""
    return [float(i // 2) for i in range(n)]


def _cut(src, dst, size):
    data = src.read_bytes()[:size]
    dst.write_bytes(data)
    return dst


@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.25, 0.5, 0.77, 0.999])
def test_truncated_file_yields_prefix_then_names_offset(mcap, tmp_path, fraction):
    total = mcap.stat().st_size
    size = int(total * fraction)
    cut = _cut(mcap, tmp_path / "cut.mcap", size)
    reader = BagReader(cut, strict=False)
    got = _values(reader.messages())
    assert got == _expected_prefix(len(got))   # complete messages, in order, nothing invented
    damage = reader.damage
    assert isinstance(damage, BagTruncatedError)
    assert damage.path == cut and 0 <= damage.offset <= size
    assert damage.messages_read == len(got)
    assert str(cut) in str(damage) and f"byte {damage.offset}" in str(damage)
    # strict mode: the same messages, then the error
    seen = []
    with pytest.raises(BagTruncatedError) as info:
        for m in BagReader(cut).messages():
            seen.append(m)
    assert len(seen) == len(got) and info.value.offset == damage.offset


def test_uncompressed_cut_loses_only_the_cut_message(tmp_path):
    """With no compression, a cut inside a chunk still gives every message before the cut record."""
    src = _write(tmp_path / "b", chunk_size=1 << 20)  # one big chunk, never finished before the cut
    data = src.read_bytes()
    full = list(BagReader(src).messages(decode="raw"))
    assert len(full) == 2 * N
    ends, pos = [], 0
    for m in full:  # where each message's payload ends in the file (one uncompressed chunk)
        pos = data.index(m.message, pos) + len(m.message)
        ends.append(pos)
    for size in (ends[10] - 1, ends[10], ends[70] + 3, ends[-1]):
        reader = BagReader(_cut(src, tmp_path / "cut.mcap", size), strict=False)
        got = _values(reader.messages())
        assert len(got) == sum(1 for e in ends if e <= size), size
        assert got == _expected_prefix(len(got))
        assert reader.damage.offset <= size


def test_complete_file_reports_no_damage(mcap):
    reader = BagReader(mcap)
    assert _values(reader.messages()) == _expected_prefix(2 * N)
    assert reader.damage is None


def test_truncated_summary_keeps_all_messages(mcap, tmp_path):
    cut = _cut(mcap, tmp_path / "cut.mcap", mcap.stat().st_size - 10)
    reader = BagReader(cut, strict=False)
    assert len(list(reader.messages())) == 2 * N
    assert isinstance(reader.damage, BagTruncatedError)


@pytest.mark.parametrize("where", [0, 3, 0.4])
def test_corrupt_bytes_are_reported(mcap, tmp_path, where):
    data = bytearray(mcap.read_bytes())
    pos = where if isinstance(where, int) else int(len(data) * where)
    data[pos:pos + 16] = b"\xff" * 16
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    reader = BagReader(bad, strict=False)
    got = _values(reader.messages())
    assert got == _expected_prefix(len(got))
    assert isinstance(reader.damage, BagCorruptError)
    if "CRC does not match" in reader.damage.reason and "data section" in reader.damage.reason:
        # bytes no record structure covers (e.g. index timestamps): found by the section CRC,
        # after every message, which all passed their chunk CRCs
        assert got == _expected_prefix(2 * N)
    else:
        assert reader.damage.offset <= pos + 16
    with pytest.raises(BagCorruptError, match="bad.mcap"):
        list(BagReader(bad).messages())


def test_bag_dir_with_truncated_file(mcap, tmp_path):
    bag = tmp_path / "bag"
    shutil.copytree(mcap.parent, bag)
    target = bag / mcap.name
    target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    with pytest.raises(BagTruncatedError, match=str(target)):
        list(BagReader(bag).messages())


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="no bag"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "empty")
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "metadata.yaml").write_text("rosbag2_bagfile_information: [1, 2")
    with pytest.raises(BagError, match="not valid YAML"):
        BagReader(tmp_path / "m")
    (tmp_path / "m" / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}")
    with pytest.raises(BagError, match="storage"):
        BagReader(tmp_path / "m")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_damage_never_crashes(mcap, tmp_path, data):
    raw = bytearray(mcap.read_bytes())
    full = len(raw)
    size = data.draw(st.integers(0, full), label="cut")
    raw = raw[:size]
    flips = data.draw(st.integers(0, 3), label="flips") if raw else 0
    for _ in range(flips):
        pos = data.draw(st.integers(0, len(raw) - 1))
        raw[pos] = data.draw(st.integers(0, 255))
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(bytes(raw))
    seen = []
    try:
        for m in BagReader(path).messages(decode="dynamic"):
            assert m.topic in ("/joint_states", "/cmd_vel")
            seen.append(m)
        error = None
    except BagDamagedError as exc:
        assert exc.path == path and 0 <= exc.offset <= len(raw)
        error = exc
    except BagError as exc:  # e.g. a flipped byte made a schema unusable: still typed, and named
        assert flips, exc
        error = exc
    if not flips:  # a pure cut: exactly a prefix, then a truncation (none for the whole file)
        values = [m.message.position[0] if m.topic == "/joint_states" else m.message.linear.x for m in seen]
        assert values == _expected_prefix(len(values))
        assert (error is None) == (size == full) and (error is None or isinstance(error, BagTruncatedError))


def test_salvage_makes_a_finished_bag_of_a_damaged_one(mcap, tmp_path):
    from elm_footstep.bags import salvage_bag

    damaged = tmp_path / "half"
    damaged.mkdir()
    (damaged / "half_0.mcap").write_bytes(mcap.read_bytes()[: mcap.stat().st_size * 2 // 3])
    target, copied, damage = salvage_bag(damaged, tmp_path / "fixed")
    assert isinstance(damage, BagTruncatedError) and copied == damage.messages_read > 0
    reader = BagReader(target)
    assert reader.finished and reader.info.message_count == copied
    assert _values(reader.messages()) == _expected_prefix(copied)
    rosbags_highlevel = pytest.importorskip("rosbags.highlevel")
    with rosbags_highlevel.AnyReader([target]) as r:
        assert sum(1 for _ in r.messages()) == copied


def test_every_cut_inside_the_first_chunk_header_is_a_truncation(tmp_path):
    src = _write(tmp_path / "b")  # uncompressed chunks
    data = src.read_bytes()
    first_chunk = 8 + 9 + int.from_bytes(data[9:17], "little")  # magic, then the Header record
    assert data[first_chunk] == 0x06
    chunk_header = 9 + 8 + 8 + 8 + 4 + 4 + 0 + 8  # up to the records (compression '' is 0 bytes)
    for size in range(first_chunk, first_chunk + chunk_header):
        reader = BagReader(_cut(src, tmp_path / "cut.mcap", size), strict=False)
        assert list(reader.messages()) == []
        assert isinstance(reader.damage, BagTruncatedError), (size, reader.damage)
        assert reader.damage.offset == first_chunk


def test_info_and_salvage_commands(mcap, tmp_path):
    import subprocess
    import sys

    def run(*args):
        return subprocess.run([sys.executable, "-m", "elm_footstep.bags", *map(str, args)],
                              capture_output=True, text=True, timeout=60, cwd=REPO)

    ok = run("info", mcap.parent)
    assert ok.returncode == 0, ok.stderr
    assert "Messages:   120" in ok.stdout and "/joint_states" in ok.stdout and "sensor_msgs/msg/JointState" in ok.stdout
    cut = _cut(mcap, tmp_path / "cut.mcap", mcap.stat().st_size // 2)
    bad = run("info", cut)
    assert bad.returncode == 1 and "Damage:" in bad.stdout and "truncated at byte" in bad.stdout
    fixed = run("salvage", cut, tmp_path / "fixed")
    assert fixed.returncode == 0 and "lost from" in fixed.stdout
    assert run("info", tmp_path / "fixed").returncode == 0
    missing = run("info", tmp_path / "nothing")
    assert missing.returncode == 2 and "no bag at" in missing.stderr
