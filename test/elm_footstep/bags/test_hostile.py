"""Hostile bags and schemas (issue 19): every failure is a BagError naming the file (and, for damage,
the byte offset); nothing hangs, allocates without bound or loops without bound."""
from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from elm_footstep.bags import BagCorruptError, BagDecodeError, BagError, BagFormatError, BagReader, BagWriter
from repo_paths import REPO
from elm_footstep.bags.cdr import CodecError, codec_for


# --- CDR strings ---------------------------------------------------------------------------------
STRINGS = "string a\nstring b\n"


def test_string_without_nul_terminator_is_refused():
    codec = codec_for("foo_msgs/msg/Strings", STRINGS)
    good = codec.encode({"a": "xy", "b": ""})
    assert codec.decode(good, ros=False).a == "xy"
    # "xy\0" -> "xyz": same length, the terminator is no longer NUL
    bad = good.replace(b"xy\0", b"xyz")
    with pytest.raises(CodecError, match="NUL"):
        codec.decode(bad, ros=False)
    # a zero length (no terminator at all) still reads as the empty string, as other readers do
    empty = b"\x00\x01\x00\x00" + struct.pack("<I", 0) + struct.pack("<I", 1) + b"\0"
    assert codec.decode(empty, ros=False).a == ""


# --- helpers -------------------------------------------------------------------------------------
T0 = 1_000_000_000


def _write_bag(path, n=6, compression="none", topic="/joint_states"):
    from sensor_msgs.msg import JointState

    with BagWriter(path, compression=compression) as w:
        for i in range(n):
            w.write(topic, JointState(name=["LF_KFE"], position=[float(i)]), T0 + i)
    return path


def _mcap(bag):
    return next(bag.glob("*.mcap"))


# --- metadata.yaml -------------------------------------------------------------------------------
def _metadata(bag):
    return bag / "metadata.yaml"


def test_metadata_not_utf8_is_a_format_error(tmp_path):
    bag = _write_bag(tmp_path / "b")
    _metadata(bag).write_bytes(_metadata(bag).read_bytes().replace(b"jazzy", b"jazz\xff"))
    with pytest.raises(BagFormatError, match="not UTF-8"):
        BagReader(bag)


def test_metadata_aliases_are_refused(tmp_path):
    bag = _write_bag(tmp_path / "b")
    text = _metadata(bag).read_text()
    laughs = "\n".join(f"x{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 12))
    _metadata(bag).write_text("x0: &a0 [lol]\n" + laughs + "\n" + text)
    with pytest.raises(BagFormatError, match="alias"):
        BagReader(bag)


def test_metadata_listing_a_file_twice_is_refused(tmp_path):
    bag = _write_bag(tmp_path / "b")
    doc = yaml.safe_load(_metadata(bag).read_text())
    info = doc["rosbag2_bagfile_information"]
    info["relative_file_paths"] = info["relative_file_paths"] * 50
    _metadata(bag).write_text(yaml.safe_dump(doc))
    with pytest.raises(BagFormatError, match="more than once"):
        BagReader(bag)


@pytest.mark.parametrize("value", [
    ".inf", "-.inf", ".nan", "9" * 5000,  # an integer field that int() cannot take: OverflowError, ValueError
    "2001-13-45", "!!float abc", "!!int abc", "!!timestamp x",  # PyYAML's constructors fail (ValueError, AttributeError)
    "[1, 2]", "{a: 1}",  # a list or a mapping for a number
])
def test_metadata_values_that_do_not_build_are_format_errors(tmp_path, value):
    """Found by the bench's generated-metadata fuzz target: these escaped as OverflowError, ValueError
    or AttributeError."""
    bag = _write_bag(tmp_path / "b")
    text = _metadata(bag).read_text()
    assert "  version: 9\n" in text
    _metadata(bag).write_text(text.replace("  version: 9\n", f"  version: {value}\n"))
    with pytest.raises(BagFormatError, match="metadata.yaml"):
        BagReader(bag)


@pytest.mark.parametrize("info", ["[1, 2]", "abc", "~", "{topics_with_message_count: [abc]}"])
def test_metadata_of_the_wrong_shape_is_a_format_error(tmp_path, info):
    bag = _write_bag(tmp_path / "b")
    _metadata(bag).write_text(f"rosbag2_bagfile_information: {info}\n")
    with pytest.raises(BagFormatError, match="metadata.yaml"):
        BagReader(bag)


def test_metadata_that_is_a_fifo_is_refused(tmp_path):
    bag = _write_bag(tmp_path / "b")
    _metadata(bag).unlink()
    os.mkfifo(_metadata(bag))
    with pytest.raises(BagFormatError, match="FIFO"):
        BagReader(bag)


# --- storage files that are not regular files ----------------------------------------------------
_FIFO_SCRIPT = """
import sys
from elm_footstep.bags import BagError, BagReader
try:
    list(BagReader(sys.argv[1]).messages())
except BagError as exc:
    print("BagError:", exc)
"""


@pytest.mark.parametrize("where", ["lone", "in_dir"])
def test_fifo_mcap_is_refused_without_hanging(tmp_path, where):
    """Run in a child with a timeout: a regression must fail the test, not hang the suite."""
    fifo_dir = tmp_path / "bag"
    fifo_dir.mkdir()
    fifo = fifo_dir / "x.mcap"
    os.mkfifo(fifo)
    target = fifo if where == "lone" else fifo_dir
    repo = REPO
    done = subprocess.run([sys.executable, "-c", _FIFO_SCRIPT, str(target)], capture_output=True, text=True,
                          timeout=60, cwd=repo)
    assert done.returncode == 0, done.stderr
    assert "BagError:" in done.stdout and str(target) in done.stdout


def test_directory_named_mcap_is_a_format_error(tmp_path):
    bag = tmp_path / "bag"
    (bag / "x.mcap").mkdir(parents=True)
    with pytest.raises(BagFormatError, match="not regular files"):
        BagReader(bag)


def test_fifo_replacing_a_file_after_resolution_is_refused(tmp_path):
    bag = _write_bag(tmp_path / "b")
    reader = BagReader(bag)
    _mcap(bag).unlink()
    os.mkfifo(_mcap_path := bag / "b_0.mcap")
    with pytest.raises(BagFormatError, match="FIFO"):
        list(reader.messages())
    assert _mcap_path.exists()


# --- schemas that give no codec ------------------------------------------------------------------
SEP = "\n" + "=" * 80 + "\n"


def _schema_bag(path, definition, payloads, type_name="foo_msgs/msg/Foo"):
    with BagWriter(path) as w:
        w.add_topic("/foo", type_name, definition=definition)
        for i, data in enumerate(payloads):
            w.write_serialized("/foo", data, T0 + i)
    return path


@pytest.mark.parametrize("definition, reason", [
    ("int32 x y z\n", "does not parse"),
    ("foo_msgs/Missing m\n", "lacks foo_msgs/Missing"),
    ("int32 class\n", "keyword"),
    ("foo_msgs/Foo again\n" + SEP + "MSG: foo_msgs/Foo\nfoo_msgs/Foo again\n", "recursive|lacks"),
])
def test_schema_without_codec_is_a_decode_error_naming_file_and_offset(tmp_path, definition, reason):
    bag = _schema_bag(tmp_path / "b", definition, [b"\x00\x01\x00\x00\x01\x00\x00\x00"] * 2)
    with pytest.raises(BagDecodeError, match=reason) as info:
        list(BagReader(bag).messages(decode="dynamic"))
    assert info.value.path == _mcap(bag) and info.value.offset > 0
    reader = BagReader(bag, strict=False)  # lenient: each message is skipped and reported
    assert list(reader.messages(decode="dynamic")) == [] and len(reader.skipped) == 2
    assert list(BagReader(bag).messages(decode="raw"))  # the bytes are still there


def test_schema_nesting_deeper_than_the_limit_is_refused(tmp_path):
    from elm_footstep.bags.cdr import MAX_NESTING

    chain = "foo_msgs/T1 t\n" + "".join(f"{SEP}MSG: foo_msgs/T{i}\nfoo_msgs/T{i + 1} t\n" for i in range(1, MAX_NESTING + 2))
    chain += f"{SEP}MSG: foo_msgs/T{MAX_NESTING + 2}\nint32 x\n"
    with pytest.raises(CodecError, match="nests more than"):
        codec_for("foo_msgs/msg/Foo", chain)


@pytest.mark.parametrize("definition", [
    "float64[2000000000] x\n",
    "string[2000000000] s\n",
    "foo_msgs/E[2000000000] e\n" + SEP + "MSG: foo_msgs/E\n",
    "foo_msgs/E[] e\n" + SEP + "MSG: foo_msgs/E\n",
])
def test_huge_declared_arrays_are_bounded_by_the_payload(tmp_path, definition):
    """A schema may declare two billion elements: neither building the codec nor decoding a small
    payload may allocate or loop in proportion (the first probe of this reached 15 GB)."""
    import resource
    import time

    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.monotonic()
    payload = b"\x00\x01\x00\x00" + struct.pack("<I", 0xFFFFFFF0) + b"\0" * 60
    bag = _schema_bag(tmp_path / "b", definition, [payload])
    with pytest.raises(BagDecodeError, match="payload end|past"):
        list(BagReader(bag).messages(decode="dynamic"))
    assert time.monotonic() - start < 10
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 200 * 1024  # kB


SOLID_PRIMITIVE = """uint8 BOX=1
uint8 SPHERE=2
uint8 CYLINDER=3
uint8 CONE=4
uint8 PRISM=5
uint8 type
float64[<=3] dimensions
uint8 BOX_X=0
uint8 BOX_Y=1
uint8 BOX_Z=2
geometry_msgs/Polygon polygon
""" + SEP + """MSG: geometry_msgs/Polygon
geometry_msgs/Point32[] points
""" + SEP + """MSG: geometry_msgs/Point32
float32 x
float32 y
float32 z
"""


def test_solid_primitive_and_bounded_and_fixed_arrays_round_trip(tmp_path):
    """The standard shape_msgs/msg/SolidPrimitive (a bounded sequence) and every array kind whose
    generated checks used to be mis-quoted: fixed and bounded strings, fixed and bounded nested."""
    arrays = ("string[2] names\nstring[<=2] more\nstring<=4 short\nfoo_msgs/P[2] pair\nfoo_msgs/P[<=2] few\n"
              "int16[<=3] small\n" + SEP + "MSG: foo_msgs/P\nint32 x\n")
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/shape", "shape_msgs/msg/SolidPrimitive", definition=SOLID_PRIMITIVE)
        w.add_topic("/arrays", "foo_msgs/msg/Arrays", definition=arrays)
        w.write("/shape", {"type": 1, "dimensions": [1.0, 2.0, 3.0],
                           "polygon": {"points": [{"x": 1.0, "y": 2.0, "z": 3.0}]}}, T0)
        w.write("/arrays", {"names": ["a", "b"], "more": ["c"], "short": "ab", "pair": [{"x": 1}, {"x": 2}],
                            "few": [{"x": 3}], "small": [1, 2]}, T0 + 1)
        from elm_footstep.bags import BagWriteError
        for topic, bad, reason in (("/shape", {"type": 1, "dimensions": [1.0] * 4}, "at most 3 values"),
                                   ("/arrays", {"names": ["a"]}, "needs 2 strings"),
                                   ("/arrays", {"names": ["a", "b"], "more": ["x"] * 3}, "at most 2 strings"),
                                   ("/arrays", {"names": ["a", "b"], "pair": [{"x": 1}]}, "needs 2 messages"),
                                   ("/arrays", {"names": ["a", "b"], "pair": [{}, {}], "few": [{}] * 3},
                                    "at most 2 messages")):
            with pytest.raises(BagWriteError, match=reason):
                w.write(topic, bad, T0 + 2)
    shape, arr = [m.message for m in BagReader(tmp_path / "b").messages(decode="dynamic")]
    assert shape.type == 1 and list(shape.dimensions) == [1.0, 2.0, 3.0] and shape.polygon.points[0].z == 3.0
    assert arr.names == ["a", "b"] and arr.more == ["c"] and [p.x for p in arr.pair] == [1, 2]
    assert [p.x for p in arr.few] == [3] and list(arr.small) == [1, 2]


def test_bounded_sequence_longer_than_its_bound_is_refused_on_decode():
    codec = codec_for("foo_msgs/msg/B", "float64[] d\n")
    data = codec.encode({"d": [1.0, 2.0, 3.0, 4.0]})
    with pytest.raises(CodecError, match="at most 3"):
        codec_for("shape_msgs/msg/SolidPrimitive", "uint8 type\nfloat64[<=3] d\n").decode(
            data[:4] + b"\x01\0\0\0" + data[4:], ros=False)


# --- compressed chunks -----------------------------------------------------------------------------
def _records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records of an MCAP file."""
    out, pos = [], 8
    while pos + 9 <= len(data) - 8:
        opcode, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], "little")
        out.append((pos, opcode, length))
        pos += 9 + length
    return out


def _first_chunk(data: bytes) -> int:
    return next(pos for pos, opcode, _ in _records(data) if opcode == 0x06)


def test_chunk_expansion_is_bounded(tmp_path, monkeypatch):
    """A chunk may not declare (nor hold) more than its compressed size allows: zeros compress
    ~30000x, so without the bound a 14 kB file expands to hundreds of MB."""
    from elm_footstep.bags import reader as reader_module

    with BagWriter(tmp_path / "b", compression="zstd") as w:
        w.add_topic("/z", "foo_msgs/msg/Z", definition="uint8[] z\n")
        w.write_serialized("/z", b"\x00\x01\x00\x00" + b"\0" * 2_000_000, T0)
    assert _mcap(tmp_path / "b").stat().st_size < 20_000
    assert len(list(BagReader(tmp_path / "b").messages(decode="raw"))) == 1
    monkeypatch.setattr(reader_module, "CHUNK_SLACK_BYTES", 64 * 1024)
    with pytest.raises(BagCorruptError, match="may expand to"):
        list(BagReader(tmp_path / "b").messages(decode="raw"))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_declared_uncompressed_size_must_match(tmp_path, compression):
    bag = _write_bag(tmp_path / "b", compression=compression)
    mcap = _mcap(bag)
    data = bytearray(mcap.read_bytes())
    at = _first_chunk(data) + 9 + 16  # after opcode, length, start and end times
    declared = int.from_bytes(data[at:at + 8], "little")
    data[-12:-8] = b"\0\0\0\0"  # the footer's summary CRC: without it the chunk index is not used
    for wrong in (declared - 1, declared + 1, 15_000_000):
        data[at:at + 8] = wrong.to_bytes(8, "little")
        mcap.write_bytes(bytes(data))
        with pytest.raises(BagCorruptError, match="header says|may expand to") as info:
            list(BagReader(mcap).messages(decode="raw"))
        assert info.value.offset == _first_chunk(data)


# --- damage that chunk CRCs do not cover -----------------------------------------------------------
N_MSG = 40


@pytest.fixture(scope="module", params=["none", "zstd"])
def chunked(request, tmp_path_factory):
    """An MCAP of many small chunks, two topics; message k carries value k // 2 at time 1000 + k // 2."""
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState

    path = tmp_path_factory.mktemp(f"chunks_{request.param}") / "b"
    with BagWriter(path, compression=request.param, chunk_size=1024) as w:
        for i in range(N_MSG):
            w.write("/joint_states", JointState(name=["LF_KFE"], position=[float(i)]), 1000 + i)
            t = Twist()
            t.linear.x = float(i)
            w.write("/cmd_vel", t, 1000 + i)
    return _mcap(path).read_bytes()


EXPECTED = [("/joint_states" if k % 2 == 0 else "/cmd_vel", 1000 + k // 2, float(k // 2)) for k in range(2 * N_MSG)]


def _read_checked(tmp_path, blob):
    """Read ``blob`` leniently; assert every message handed out is right and in place (an exact
    prefix: nothing wrong, duplicated or skipped), and that the count in the damage agrees."""
    path = tmp_path / "d.mcap"
    path.write_bytes(blob)
    reader = BagReader(path, strict=False)
    got = [(m.topic, m.timestamp_ns, m.message.position[0] if m.topic == "/joint_states" else m.message.linear.x)
           for m in reader.messages(decode="dynamic")]
    assert got == EXPECTED[:len(got)]
    assert reader.skipped == []
    if reader.damage is not None:
        assert reader.damage.messages_read == len(got) and reader.damage.path == path
    return got, reader


def _no_summary(blob: bytes) -> bytes:
    """The file cut just before its Data End record: no summary, no chunk index."""
    data_end = next(pos for pos, opcode, _ in _records(blob) if opcode == 0x0F)
    return blob[:data_end]


def test_duplicated_chunk_is_found_before_its_messages_are_handed_out(chunked, tmp_path):
    records = _records(chunked)
    chunks = [(pos, length) for pos, opcode, length in records if opcode == 0x06]
    pos, length = chunks[2]
    after_indexes = chunks[3][0]  # the chunk and its message index records
    for blob in (chunked[:pos + 9 + length] + chunked[pos:pos + 9 + length] + chunked[pos + 9 + length:],
                 chunked[:after_indexes] + chunked[pos:after_indexes] + chunked[after_indexes:]):
        for variant in (blob, _no_summary(blob)):
            got, reader = _read_checked(tmp_path, variant)
            assert isinstance(reader.damage, BagCorruptError), reader.damage
            assert len(got) < 2 * N_MSG


@pytest.mark.parametrize("opcode", [0x00, 0x01, 0x02, 0x05, 0x07, 0x08, 0x09, 0x0B, 0x0D, 0x0E, 0x0F])
def test_flipped_record_opcode_never_yields_wrong_messages(chunked, tmp_path, opcode):
    """Flip the opcode byte of every top-level record in turn (with and without the summary)."""
    for variant in (chunked, _no_summary(chunked)):
        for pos, original, _ in _records(variant):
            if original == opcode or original in (0x01,):  # the header is checked with the magic
                continue
            blob = bytearray(variant)
            blob[pos] = opcode
            got, reader = _read_checked(tmp_path, bytes(blob))
            if original in (0x06, 0x07) and variant is chunked:
                assert reader.damage is not None and reader.damage.offset <= pos + 9, (pos, original)


@pytest.mark.parametrize("page", [512, 4096])
def test_zero_filled_tail_never_yields_wrong_messages(chunked, tmp_path, page):
    for start in range(len(chunked) - 1, 0, -page):
        blob = chunked[:start // page * page]
        blob += b"\0" * (len(chunked) - len(blob))
        got, reader = _read_checked(tmp_path, blob)
        assert isinstance(reader.damage, BagError)


def test_message_outside_its_chunks_declared_time_range(chunked, tmp_path):
    blob = bytearray(chunked)
    blob[-12:-8] = b"\0\0\0\0"  # no summary CRC: the chunk index is not used (and says so)
    pos = _first_chunk(blob)
    end_time = int.from_bytes(blob[pos + 17:pos + 25], "little")
    blob[pos + 17:pos + 25] = (end_time - 1).to_bytes(8, "little")  # not covered by the chunk CRC
    got, reader = _read_checked(tmp_path, bytes(blob))
    assert isinstance(reader.damage, BagCorruptError) and "outside its chunk's declared range" in reader.damage.reason
    assert got == []
    assert any("chunk index" in note for note in reader.unverified)


def test_what_cannot_be_verified_is_said(chunked, tmp_path):
    got, reader = _read_checked(tmp_path, chunked)
    assert len(got) == 2 * N_MSG and reader.damage is None and reader.unverified == []
    got, reader = _read_checked(tmp_path, _no_summary(chunked))
    assert len(got) == 2 * N_MSG and isinstance(reader.damage, BagError)
    assert any("not checked against a chunk index" in note for note in reader.unverified)


# --- the command line and the replay node get the clear error ------------------------------------
def _bags_cli(*args):
    repo = REPO
    return subprocess.run([sys.executable, "-m", "elm_footstep.bags", *map(str, args)],
                          capture_output=True, text=True, timeout=60, cwd=repo)


def test_info_command_reports_hostile_bags(chunked, tmp_path):
    fifo_bag = tmp_path / "fifo"
    fifo_bag.mkdir()
    os.mkfifo(fifo_bag / "x.mcap")
    done = _bags_cli("info", fifo_bag)
    assert done.returncode == 2 and "error:" in done.stderr and "not regular files" in done.stderr
    records = _records(chunked)
    pos, _, length = [r for r in records if r[1] == 0x06][1]
    (tmp_path / "dup.mcap").write_bytes(chunked[:pos + 9 + length] + chunked[pos:])
    done = _bags_cli("info", tmp_path / "dup.mcap")
    assert done.returncode == 1 and "Damage:" in done.stdout and "repeats the chunk" in done.stdout
    (tmp_path / "cut.mcap").write_bytes(_no_summary(chunked))
    done = _bags_cli("info", tmp_path / "cut.mcap")
    assert done.returncode == 1 and "Unverified:" in done.stdout


@pytest.mark.ros
def test_replay_refuses_hostile_bags_at_startup(ros, tmp_path):
    _, start, _ = ros
    fifo_bag = tmp_path / "fifo"
    fifo_bag.mkdir()
    os.mkfifo(fifo_bag / "x.mcap")
    aliased = _write_bag(tmp_path / "aliased")
    _metadata(aliased).write_text("x: &a [1]\ny: *a\n" + _metadata(aliased).read_text())
    procs = [(start("elm_footstep.nodes.replay", "-p", f"bag:={fifo_bag}"), "not regular files"),
             (start("elm_footstep.nodes.replay", "-p", f"bag:={aliased}"), "alias")]
    for proc, text in procs:
        assert proc.wait(30) == 2, proc.output()
        assert text in proc.output()


def test_metadata_nested_too_deeply_is_refused(tmp_path):
    bag = _write_bag(tmp_path / "b")
    _metadata(bag).write_text("x: " + "[" * 50_000 + "]" * 50_000 + "\n" + _metadata(bag).read_text())
    with pytest.raises(BagFormatError, match="nested more than"):
        BagReader(bag)
