"""Fuzz targets for everything that reads outside input: the model loaders (XML and binary), the bag
reader, the message → feature map, node parameter files and path parameters.

Each target is a :class:`Target`: a hypothesis strategy of inputs (built lazily: hypothesis is a
test dependency) and a ``check(input)`` that feeds one input to the product code. ``check`` returns
normally when the input is accepted or refused with the component's own typed error
(``ModelFileError``, ``BagError``, ``StateError``, ``StartupError``); any other exception is a
crash. The tests (``test/faults/test_fuzz_targets.py``) run every target under hypothesis with a deadline;
``elm-footstep bench faults`` runs them through :func:`fuzz` and counts inputs and crashes.
"""
from __future__ import annotations

import functools
import json
import os
import re
import shutil
import struct
import tempfile
import zlib
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Any, Callable

#: Text that has broken XML and YAML parsers: entities, DTDs, external references, odd numbers.
HOSTILE_SNIPPETS = (
    '<!DOCTYPE slfn [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">]>', "&a;&b;",
    '<!DOCTYPE slfn [<!ENTITY x SYSTEM "file:///etc/passwd">]>', "&x;",
    '<xi:include xmlns:xi="http://www.w3.org/2001/XInclude" href="/etc/passwd"/>',
    "nan", "inf", "-inf", "1e999", "-0", "99999999999999999999", "0x10", "", '"', "'", "<", ">", "]]>",
    "<?xml version='1.0'?>", "<kernels>", "</slfn>", "<sigmoid/>", "\x00", "\ufeff", " " * 50,
)

DEADLINE = timedelta(seconds=10)  # one input; a hang fails it (generous: the machine may be loaded)


@dataclass(frozen=True)
class Target:
    name: str
    strategy: Callable[[], Any]  # () -> hypothesis strategy
    check: Callable[[Any], str]  # one input -> "accepted" | "refused"; any other exception is a crash


@functools.lru_cache(maxsize=1)
def _model_files() -> tuple[bytes, bytes]:
    """(XML, binary) of one small SLFN with all three kernel types."""
    import numpy as np

    from elm_footstep.opelm import OPELM, save_model

    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (200, 3))
    Y = np.c_[np.sin(X[:, 0]) + X[:, 1], X[:, 2]]
    model = OPELM(n_kernels=12, n_sigmoid=20, n_gaussian=8, random_state=0).fit(X, Y).model_
    with tempfile.TemporaryDirectory() as tmp:
        return (save_model(model, Path(tmp) / "m.xml").read_bytes(), save_model(model, Path(tmp) / "m.slfn").read_bytes())


def _scratch() -> Path:
    path = Path(tempfile.gettempdir()) / f"elm_footstep_fuzz_{os.getpid()}"
    path.mkdir(exist_ok=True)
    return path


def _mutate(data: bytes, ops: list[tuple[str, float, bytes]]) -> bytes:
    out = bytearray(data)
    for kind, where, payload in ops:
        pos = int(where * len(out))
        if kind == "cut":
            del out[pos:]
        elif kind == "delete":
            del out[pos:pos + max(1, len(payload))]
        elif kind == "insert":
            out[pos:pos] = payload
        elif kind == "overwrite" and out:
            out[pos:pos + len(payload)] = payload
    return bytes(out)


def _mutations():
    from hypothesis import strategies as st

    payload = st.sampled_from([s.encode("utf-8") for s in HOSTILE_SNIPPETS]) | st.binary(max_size=24)
    op = st.tuples(st.sampled_from(["cut", "delete", "insert", "overwrite"]), st.floats(0, 1), payload)
    return st.lists(op, min_size=1, max_size=4)


def _load_model_bytes(data: bytes, suffix: str) -> str:
    import numpy as np

    from elm_footstep.opelm import ModelFileError, load_model

    path = _scratch() / f"fuzz{suffix}"
    path.write_bytes(data)
    try:
        model = load_model(path)
    except ModelFileError:
        return "refused"
    y = model.predict_one(np.zeros(model.n_inputs))  # a model that loads is usable
    assert np.shape(y) == (model.n_outputs,)
    return "accepted"


# -------------------------------------------------------------------------------- XML model
def _xml_strategy():
    from hypothesis import strategies as st

    numbers = st.sampled_from(["nan", "inf", "1e999", "-1", "0", "", "abc", "1 2 3", "4294967296", "1e-320"])
    attr = st.sampled_from(["inputs", "outputs", "kernels", "version", "bias", "beta", "weights", "width",
                            "centre", "mean", "scale", "input", "dtype"])
    return st.tuples(_mutations(), st.lists(st.tuples(attr, numbers), max_size=3), st.booleans())


def _check_xml(case: tuple) -> str:
    ops, attrs, raw = case
    text = _model_files()[0].decode("utf-8")
    for name, value in attrs:  # set an attribute (its first occurrence) to a hostile value
        text = re.sub(rf'\b{name}="[^"]*"', f'{name}="{value}"', text, count=1)
    data = text.encode("utf-8")
    return _load_model_bytes(_mutate(data, ops) if raw else data, ".xml")


# -------------------------------------------------------------------------------- binary model
def _binary_strategy():
    from hypothesis import strategies as st

    json_value = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70)
                              | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6),
                              lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                          max_size=3), max_leaves=6)
    field = st.sampled_from(["format", "dtype", "inputs", "outputs", "counts", "arrays", "card", "input_names",
                             "arrays.0.shape", "arrays.0.dtype", "arrays.1.name", "counts.sigmoid", "x"])
    return st.tuples(_mutations(), st.lists(st.tuples(field, json_value), max_size=3), st.booleans(), st.booleans())


def _check_binary(case: tuple) -> str:
    ops, edits, fix_crc, raw = case
    data = _model_files()[1]
    hlen = struct.unpack_from("<I", data, 12)[0]
    header = json.loads(data[16:16 + hlen])
    for path, value in edits:  # edit the JSON header (kept consistent in length and CRC below)
        node, keys = header, path.split(".")
        try:
            for k in keys[:-1]:
                node = node[int(k)] if isinstance(node, list) else node[k]
            node[int(keys[-1]) if isinstance(node, list) else keys[-1]] = value
        except (KeyError, IndexError, TypeError, ValueError):
            pass
    hb = json.dumps(header, separators=(",", ":")).encode()
    body = data[:12] + struct.pack("<I", len(hb)) + hb + data[16 + hlen:-4]
    if raw:
        body = _mutate(body, ops)
    crc = zlib.crc32(body) if fix_crc else struct.unpack_from("<I", data, len(data) - 4)[0]
    return _load_model_bytes(body + struct.pack("<I", crc), ".slfn")


# -------------------------------------------------------------------------------- bag reader
@functools.lru_cache(maxsize=1)
def _bag_bytes() -> bytes:
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import JointState

    from elm_footstep.bags import BagWriter

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "b"
        with BagWriter(path, compression="zstd", chunk_size=1024) as w:
            for i in range(30):
                w.write("/joint_states", JointState(name=["LF_KFE"], position=[float(i)]), 1000 + i)
                t = Twist()
                t.linear.x = float(i)
                w.write("/cmd_vel", t, 1000 + i)
        return next(path.glob("*.mcap")).read_bytes()


def _bag_strategy():
    from hypothesis import strategies as st

    flip = st.tuples(st.floats(0, 1), st.integers(0, 255))
    return st.tuples(st.floats(0, 1), st.lists(flip, max_size=4), _mutations(), st.booleans())


def _check_bag(case: tuple) -> str:
    from elm_footstep.bags import BagError, BagReader

    cut, flips, ops, raw = case
    data = bytearray(_bag_bytes()[: int(cut * len(_bag_bytes())) or None])
    for where, value in flips:
        if data:
            data[int(where * (len(data) - 1))] = value
    blob = _mutate(bytes(data), ops) if raw else bytes(data)
    path = _scratch() / "fuzz.mcap"
    path.write_bytes(blob)
    try:
        for m in BagReader(path).messages(decode="dynamic"):
            assert m.topic in ("/joint_states", "/cmd_vel")
    except BagError:
        return "refused"
    return "accepted"


# -------------------------------------------------------------------------------- feature map
def _features_strategy():
    from hypothesis import strategies as st

    hostile = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([1e300, -1e300, 5e-324, 1e154])
    num = st.floats(-5, 5) | hostile  # half plausible, half hostile
    good_q = st.just((1.0, 0.0, 0.0, 0.0)) | st.tuples(*[st.floats(-1, 1)] * 4)
    names = st.lists(st.sampled_from(["LF", "RF", "LH", "RH", "", "XX", "lf", "LF_HAA", "\u00e9"]), max_size=6)
    legs = st.just(["LF", "RF", "LH", "RH"]) | st.permutations(["LF", "RF", "LH", "RH"]) | names
    phases = st.lists(st.floats(0, 1), min_size=4, max_size=4) | st.lists(num, max_size=6)
    return st.fixed_dictionaries({
        "position": st.tuples(num, num, st.floats(0, 1) | num), "orientation": good_q | st.tuples(*[num] * 4),
        "linear": st.tuples(num, num, num), "angular": st.tuples(num, num, num),
        "names": legs, "swing": phases, "stance": phases,
        "command": st.lists(st.floats(-1, 1), min_size=3, max_size=3) | st.lists(num, max_size=4),
        "stamp": st.tuples(st.integers(0, 2**31 - 1), st.integers(0, 999_999_999)),
    })


def _check_features(case: dict) -> str:
    import numpy as np
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from elm_footstep.features import StateError, state_from_messages

    o = Odometry()
    o.header.stamp.sec, o.header.stamp.nanosec = case["stamp"]
    pp = o.pose.pose
    pp.position.x, pp.position.y, pp.position.z = case["position"]
    pp.orientation.w, pp.orientation.x, pp.orientation.y, pp.orientation.z = case["orientation"]
    tw = o.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = case["linear"]
    tw.angular.x, tw.angular.y, tw.angular.z = case["angular"]
    g = JointState()
    g.header.stamp = o.header.stamp
    g.name, g.position, g.velocity = list(case["names"]), list(case["swing"]), list(case["stance"])
    try:
        st = state_from_messages(o, g, case["command"])
    except StateError:
        return "refused"
    for leg in range(4):  # what is accepted gives finite features (a policy never sees NaN/inf)
        assert np.all(np.isfinite(st.features(leg))), (leg, st.features(leg))
    return "accepted"


# -------------------------------------------------------------------------------- parameter files
def node_specs() -> dict[str, Any]:
    from elm_footstep.nodes import policy, record, replay, sim, teleop, trainer

    return {m.SPEC.executable: m.SPEC for m in (sim, policy, record, replay, teleop, trainer)}


def params_documents(spec: Any):
    """Parameter-file documents for ``spec``'s node: well-formed, mistyped, misplaced and garbage."""
    from hypothesis import strategies as st

    yaml_values = st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
        max_leaves=12)
    names = [p.name for p in spec.params] + ["use_sim_time", "nope", "qos_overrides./x.depth"]
    return st.dictionaries(
        st.sampled_from(["/**", spec.name, "record", f"/ns/{spec.name}", "x"]) | st.text(max_size=5),
        st.fixed_dictionaries({"ros__parameters": st.dictionaries(st.sampled_from(names), yaml_values, max_size=4)})
        | yaml_values, max_size=3)


def _params_strategy():
    from hypothesis import strategies as st

    specs = node_specs()
    return st.sampled_from(sorted(specs)).flatmap(lambda name: st.tuples(
        st.just(name), params_documents(specs[name]), st.binary(max_size=40), st.booleans()))


def check_params_document(spec: Any, path: Path, doc: Any, raw: bytes, use_raw: bool) -> str:
    """Write ``doc`` (or ``raw``) to ``path`` and check it as ``spec``'s params file."""
    import yaml

    from elm_footstep.nodes.common import StartupError, check_params_files

    if use_raw:
        path.write_bytes(raw)
    else:
        path.write_text(yaml.safe_dump(doc))
    try:
        check_params_files(spec, ["--ros-args", "--params-file", str(path)])
    except StartupError as exc:
        assert str(path) in str(exc), exc  # names the file
        return "refused"
    return "accepted"


def _check_params(case: tuple) -> str:
    name, doc, raw, use_raw = case
    return check_params_document(node_specs()[name], _scratch() / "fuzz_params.yaml", doc, raw, use_raw)


# -------------------------------------------------------------------------------- path parameters
def _special_paths() -> list[str]:
    d = _scratch()
    fifo = d / "fifo"
    if not fifo.exists():
        os.mkfifo(fifo)
    return ["/dev/zero", "/dev/null", "/dev/urandom", str(fifo), str(d), "/", "", " ", "x\x00y", "~/nonexistent",
            "/proc/self/mem", "a" * 5000, "../" * 30 + "etc/passwd", "/etc/shadow", str(d / "missing" / "f.yaml")]


def _paths_strategy():
    from hypothesis import strategies as st

    return st.sampled_from(_special_paths()) | st.text(max_size=30)


def _check_path(value: str) -> str:
    from elm_footstep.bags import BagError, BagReader
    from elm_footstep.nodes.common import StartupError, input_file, output_file
    from elm_footstep.nodes.policy import resolve_policy

    refused = 0
    for check in (lambda: input_file("sim_config", value), lambda: output_file("stats_file", value),
                  lambda: resolve_policy(value) if value.strip().lower() not in ("", "ip") else None):
        try:
            check()
        except StartupError:
            refused += 1
    try:
        BagReader(value, strict=False)
    except BagError:
        refused += 1
    except ValueError as exc:  # pathlib refuses a NUL byte: the node turns that into a StartupError
        assert "null" in str(exc), exc
    return "refused" if refused else "accepted"


# -------------------------------------------------------------------------------- CDR schemas (generated)
_SCHEMA_PKG = "fz_msgs"
_NESTED = ("Nested0", "Nested1", "Nested2")
_PRIMITIVES = ("bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
               "float32", "float64", "string", "wstring", "string<=3", "string<=0")
#: Field names that have broken generated code or the .msg parser: Python keywords and builtins, the
#: generated code's own variable names, non-identifiers, non-ASCII, a very long one.
_ODD_NAMES = ("class", "def", "import", "lambda", "none", "true", "async", "await", "b", "p", "m", "n", "o", "x", "s",
              "st", "buf", "cls", "data", "end", "v0", "v1", "self", "_type", "_check_fields", "__init__", "a__b",
              "9a", "A", "CONST", "x y", "x-y", "\u00e9", "a" * 300, "")
#: Array sizes: small, empty and huge (a schema may declare float64[2000000000]).
_ODD_SIZES = (0, 1, 2, 3, 8, 2_000_000_000, 2**31, 2**32 + 1, 10**30)
_SMALL_SIZE = 8  # a schema whose arrays are all at most this long gets a default message encoded too


def _schema_strategy():
    """Generated ``ros2msg`` schemas: a root type and up to three nested types of random fields
    (primitives, strings, nested and missing types, fixed, bounded and unbounded arrays of any size,
    constants, odd names), their sections kept, dropped or mislabelled; plus payloads to decode."""
    from hypothesis import strategies as st

    nested_refs = st.sampled_from(list(_NESTED) + [f"{_SCHEMA_PKG}/{_NESTED[0]}", f"{_SCHEMA_PKG}/msg/{_NESTED[1]}",
                                                   "Root", "Missing", "other_msgs/Missing", "geometry_msgs/Point",
                                                   "Header", "std_msgs/Header"])
    ftype = st.sampled_from(_PRIMITIVES) | nested_refs
    array = (st.sampled_from(["", "", "[]"]) | st.sampled_from(_ODD_SIZES).map(lambda n: f"[{n}]")
             | st.sampled_from(_ODD_SIZES).map(lambda n: f"[<={n}]"))
    plain = st.sampled_from(["a", "b_2", "value", "position", "stamp", "names", "x1", "data_"])
    name = st.one_of(plain, plain, plain, st.sampled_from(_ODD_NAMES))  # mostly names the parser takes
    constant = st.sampled_from([""] * 9 + ["=1", "=-1", "=1e400", "='x'", "=\"a\"", " 5", " [1, 2]", " nan", " x"])
    line = st.tuples(ftype, array, name, constant).map(lambda t: f"{t[0]}{t[1]} {t[2]}{t[3]}")
    junk = st.sampled_from(HOSTILE_SNIPPETS + ("#", "# comment", "MSG:", "MSG: x", "===", "int32", "[]", " a b c d"))
    lines = st.lists(st.one_of(line, line, line, line, junk), max_size=6).map("\n".join)
    separator = st.sampled_from(["=" * 80, "===", "=" * 80 + " x", ""])
    label = st.sampled_from(["{pkg}/{name}", "{pkg}/msg/{name}", "{name}", "other_msgs/{name}", "{pkg}/{name} x", ""])
    section = st.tuples(st.booleans(), separator, label, lines)
    root = st.sampled_from([f"{_SCHEMA_PKG}/msg/Root", "geometry_msgs/msg/Point", "std_msgs/msg/Header"])
    payload = st.binary(max_size=64).map(lambda b: b"\x00\x01\x00\x00" + b) | st.binary(max_size=16)
    return st.tuples(root, lines, st.lists(section, min_size=len(_NESTED), max_size=len(_NESTED)),
                     st.lists(payload, max_size=3), st.booleans())


def _schema_text(root_text: str, sections: list) -> str:
    text = root_text
    for (kept, separator, label, body), name in zip(sections, _NESTED):
        if kept:  # a dropped section: a missing dependency (unless nothing refers to it)
            text += f"\n{separator}\nMSG: {label.format(pkg=_SCHEMA_PKG, name=name)}\n{body}"
    return text


def _check_schema(case: tuple) -> str:
    """The schema and the payloads go through the writer and then the reader's codec (built from the
    stored schema, as for any bag): BagError (the reader's BagDecodeError for every message when the
    schema gives no codec) or messages; a default message of a schema with small arrays round-trips."""
    from elm_footstep.bags import BagDecodeError, BagError, BagReader, BagWriter, cdr

    type_name, root_text, sections, payloads, ros = case
    text = _schema_text(root_text, sections)
    payloads = list(payloads)
    try:
        codec = cdr.codec_for(type_name, text)
    except cdr.CodecError:
        codec = None
    sizes = [int(n) for n in re.findall(r"\[(?:<=)?(\d+)\]", text)]
    if codec is not None and max(sizes, default=0) <= _SMALL_SIZE:
        default = codec.encode({})  # every field at its default
        decoded = codec.decode(default, ros=False)
        assert codec.encode(decoded) == default, (text, default)  # what it decodes encodes to the same bytes
        assert cdr.payload_size(type_name, text, default) == len(default)
        payloads.append(default)
    path = _scratch() / "fuzz_schema"
    shutil.rmtree(path, ignore_errors=True)
    try:
        with BagWriter(path) as writer:
            writer.add_topic("/fz", type_name, definition=text)
            for i, data in enumerate(payloads):
                writer.write_serialized("/fz", data, 1000 + i)
        reader = BagReader(path, strict=False)
        got = [m for m in reader.messages(decode="ros" if ros else "dynamic")]
    except BagError:
        return "refused"
    assert all(isinstance(e, BagDecodeError) for e in reader.skipped)
    assert len(got) + len(reader.skipped) == len(payloads), (len(got), reader.skipped)
    if codec is None:  # a schema that gives no codec decodes nothing
        assert not got, text
    return "accepted" if got else "refused"


# -------------------------------------------------------------------------------- bag metadata (generated)
_META_PATHS = ("", "version", "storage_identifier", "duration", "duration.nanoseconds", "starting_time",
               "starting_time.nanoseconds_since_epoch", "message_count", "topics_with_message_count",
               "topics_with_message_count.0", "topics_with_message_count.0.topic_metadata",
               "topics_with_message_count.0.topic_metadata.name", "topics_with_message_count.0.topic_metadata.type",
               "topics_with_message_count.0.topic_metadata.offered_qos_profiles",
               "topics_with_message_count.0.message_count", "relative_file_paths", "relative_file_paths.0",
               "files", "files.0.path", "compression_mode", "compression_format", "custom_data", "ros_distro", "x")
#: YAML text that PyYAML's safe constructors cannot build (or that expands): put in place of a value.
_YAML_RAW = (".inf", "-.inf", ".nan", "9" * 5000, "0x" + "f" * 40, "2001-13-45", "2001-02-30 25:61:61", "!!float abc",
             "!!int abc", "!!timestamp x", "!!binary '@@'", "!!python/object/apply:os.system ['true']", "!!set {a: 1}",
             "!!omap [a, b]", "&a [1, 2]", "*a", "[*a, *a]", "{? [a]: b}", "{a: 1, a: 2}", "'\\x00'", '"\\ud800"',
             "|\n  x", "[" * 80 + "]" * 80, "!<tag:yaml.org,2002:str> [1]", "~", "", "- a\n- b", "{{}: 1}")
#: Bytes that are not UTF-8 text, or not text a YAML reader takes.
_RAW_BYTES = (b"\xff", b"\xc3", b"\xed\xa0\x80", b"\xef\xbb\xbf", b"\xff\xfe", b"\x00", b"\x1b[2J", b"\t", b"\r")


@functools.lru_cache(maxsize=1)
def _metadata_document() -> dict:
    """metadata.yaml of a small bag (its storage file kept in the scratch directory)."""
    import yaml

    from elm_footstep.bags import BagWriter

    bag = _scratch() / "fuzz_meta_bag"
    shutil.rmtree(bag, ignore_errors=True)
    bag.mkdir()
    (bag / "fuzz_meta_bag_0.mcap").write_bytes(_bag_bytes())  # the bag reader target's bag, one file
    tmp = _scratch() / "fuzz_meta_src"
    shutil.rmtree(tmp, ignore_errors=True)
    from sensor_msgs.msg import JointState
    with BagWriter(tmp) as w:
        w.write("/joint_states", JointState(name=["LF_KFE"], position=[1.0]), 1000)
    document = yaml.safe_load((tmp / "metadata.yaml").read_text())
    info = document["rosbag2_bagfile_information"]
    info["relative_file_paths"] = ["fuzz_meta_bag_0.mcap"]
    info["files"][0]["path"] = "fuzz_meta_bag_0.mcap"
    return document


def _metadata_strategy():
    """Generated metadata.yaml documents: the fields of a real one set to random YAML values (wrong
    types, huge and non-finite numbers, deep and empty structures), to raw YAML that the constructors
    cannot build or that expands (aliases), files listed many times; then bytes inserted that are
    not UTF-8 or not YAML text."""
    from hypothesis import strategies as st

    values = st.recursive(
        st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=8)
        | st.sampled_from(["fuzz_meta_bag_0.mcap", "../fuzz_meta_bag_0.mcap", "/etc/passwd", "mcap", "9", "cdr"]),
        lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
        max_leaves=8)
    edit = st.tuples(st.sampled_from(_META_PATHS), values | st.sampled_from(_YAML_RAW).map(lambda r: ("raw", r)))
    insert = st.tuples(st.floats(0, 1), st.sampled_from(_RAW_BYTES) | st.binary(max_size=4))
    copies = st.sampled_from([1, 1, 1, 2, 50])  # the storage file listed once, or many times
    return st.tuples(st.lists(edit, max_size=3), copies, st.lists(insert, max_size=2))


def _metadata_bytes(case: tuple) -> bytes:
    import copy

    import yaml

    edits, copies, inserts = case
    document = copy.deepcopy(_metadata_document())
    info = document["rosbag2_bagfile_information"]
    info["relative_file_paths"] = info["relative_file_paths"] * copies  # listed once, or many times
    raws = {}
    for path, value in edits:
        if isinstance(value, tuple):  # raw YAML: a placeholder now, its text after dumping
            raws[f"RAW{len(raws)}"] = value[1]
            value = f"RAW{len(raws) - 1}"
        if not path:
            info = document["rosbag2_bagfile_information"] = value
            continue
        node, keys = info, path.split(".")
        try:
            for k in keys[:-1]:
                node = node[int(k)] if isinstance(node, list) else node[k]
            node[int(keys[-1]) if isinstance(node, list) else keys[-1]] = value
        except (KeyError, IndexError, TypeError, ValueError, AttributeError):
            pass
    text = yaml.safe_dump(document)
    for mark, raw in raws.items():
        text = text.replace(mark, raw.replace("\n", " "), 1)
    data = text.encode("utf-8")
    for where, payload in inserts:
        pos = int(where * len(data))
        data = data[:pos] + payload + data[pos:]
    return data


def _check_metadata(case: tuple) -> str:
    """A generated metadata.yaml in a bag directory with one good storage file: the reader gives
    BagError (BagFormatError naming metadata.yaml) or the bag's messages."""
    from elm_footstep.bags import BagError, BagFormatError, BagReader

    _metadata_document()
    bag = _scratch() / "fuzz_meta_bag"
    (bag / "metadata.yaml").write_bytes(_metadata_bytes(case))
    try:
        reader = BagReader(bag)
        topics = reader.topics
        got = [m.topic for m in reader.messages(decode="dynamic")]
    except BagFormatError as exc:
        assert "metadata.yaml" in str(exc) or str(bag) in str(exc), exc  # names the file
        return "refused"
    except BagError:
        return "refused"
    assert isinstance(topics, dict) and set(got) <= {"/joint_states", "/cmd_vel"}
    return "accepted"


# -------------------------------------------------------------------------------- stamps (generated)
_INT32, _UINT32 = (-2**31, 2**31 - 1), (0, 2**32 - 1)


def _stamp_strategy():
    """Stamps across and beyond what a builtin_interfaces/Time carries: sec over int32 (and beyond),
    nanosec over uint32 (valid below 10^9; beyond, negative), and times in seconds (non-finite, huge,
    at the int32 edges)."""
    from hypothesis import strategies as st

    edges = [-2**31, -2**31 + 1, -1, 0, 1, 1_700_000_000, 2**31 - 2, 2**31 - 1, 2**31, 2**32, -2**31 - 1]
    sec = st.integers(*_INT32) | st.sampled_from(edges) | st.integers(-2**70, 2**70)
    nsec = (st.integers(0, 999_999_999) | st.integers(*_UINT32)
            | st.sampled_from([0, 1, 999_999_998, 999_999_999, 10**9, 2**32 - 1, 2**32, -1]) | st.integers(-2**40, 2**40))
    t_s = (st.floats() | st.floats(-2.0**31 - 2, 2.0**31 + 2)
           | st.sampled_from([2147483647.9999999995, 2147483647.999999999, 2.0**31, -2.0**31, -2.0**31 - 1e-9]))
    return st.tuples(sec, nsec, t_s)


@functools.lru_cache(maxsize=1)
def _stamp_tools() -> tuple:
    """(StateFieldReader, StateAnswerer of the node's default policy): kept across inputs, as in the
    node (its reader's fast path learns a layout from the first payload it accepts)."""
    from elm_footstep import messages as M
    from elm_footstep.nodes.policy import StateAnswerer, resolve_policy

    return M.StateFieldReader(), StateAnswerer(resolve_policy("")[0])


def _check_stamp(case: tuple) -> str:
    """A time through ``stamp_parts`` / ``time_msg``, and a stamp through the state halves the policy
    node reads (``StateFieldReader``), pairs (``StateHalves``) and answers (``StateAnswerer``) and the
    footholds it publishes: a stamp the messages carry comes back exactly; any other is refused with
    ValueError where it enters (``stamp_parts``, ``payload_stamped``)."""
    import math

    import numpy as np
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from elm_footstep import messages as M
    from elm_footstep.features import StateError
    from elm_footstep.nodes.policy import StateHalves

    sec, nsec, t_s = case
    refused = 0
    # 1. a time in seconds: a valid stamp within rounding, or ValueError when none carries it
    lo, hi = M.STAMP_SEC_MIN, M.STAMP_SEC_MAX
    try:
        s, ns = M.stamp_parts(t_s)
        msg = M.time_msg(t_s)
    except ValueError:
        assert not (math.isfinite(t_s) and lo <= t_s < hi + 0.999), t_s  # only a time no stamp carries
        refused += 1
    else:
        assert lo <= s <= hi and 0 <= ns < 10**9 and (msg.sec, msg.nanosec) == (s, ns), (t_s, s, ns)
        assert abs((s - t_s) + ns * 1e-9) <= max(1e-9, 2 * math.ulp(t_s)), (t_s, s, ns)
    # 2. a stamp (sec, nanosec): carried by the messages iff int32 / uint32
    carried = _INT32[0] <= sec <= _INT32[1] and _UINT32[0] <= nsec <= _UINT32[1]
    reader, answerer = _stamp_tools()
    xy = np.full((4, 2), 0.125)
    try:
        data = M.FootholdsPayload().payload_stamped(xy, sec, nsec)
    except ValueError as exc:
        assert not carried and "does not fit" in str(exc), (sec, nsec, exc)
        return "refused"
    assert carried, (sec, nsec)
    back = deserialize_message(data, PoseArray).header.stamp
    assert (back.sec, back.nanosec) == (sec, nsec) and M.stamp_key(back) == sec * 10**9 + nsec
    if nsec < 10**9:  # a valid stamp through float seconds: within the float's rounding, or refused at 2^31 s
        try:
            s, ns = M.stamp_parts(M.stamp_s(back))
            assert abs((s - sec) * 10**9 + ns - nsec) <= max(1, 2e9 * math.ulp(float(sec))), (sec, nsec, s, ns)
        except ValueError:
            assert sec == hi, (sec, nsec)
    # 3. the policy node's state path, the halves in either order
    o = Odometry()
    o.header.stamp.sec, o.header.stamp.nanosec = sec, nsec
    o.header.frame_id, o.child_frame_id = "odom", "base"
    o.pose.pose.position.z, o.pose.pose.orientation.w, o.twist.twist.linear.x = 0.41, 1.0, 0.3
    g = JointState(name=["LF", "RF", "LH", "RH"], position=[0.5, 0.0, 0.0, 0.5], velocity=[0.0, 0.5, 0.5, 0.0],
                   effort=[0.0, 100.0, 100.0, 0.0])
    g.header.stamp = o.header.stamp
    odom, gait = reader.odom(serialize_message(o)), reader.gait(serialize_message(g))
    assert odom[:2] == gait[:2] == (sec, nsec), (odom[:2], gait[:2], sec, nsec)
    halves = StateHalves()
    first, second = (halves.add_odom_half, halves.add_gait_half) if nsec % 2 else (halves.add_gait_half, halves.add_odom_half)
    assert first((sec, nsec), odom if first == halves.add_odom_half else gait) is None
    pair = second((sec, nsec), gait if first == halves.add_odom_half else odom)
    assert pair is not None and pair[0] is odom and pair[1] is gait
    try:
        data, _ = answerer.answer(sec + 1e-9 * nsec, odom, gait, (0.3, 0.0, 0.0))
    except StateError:
        return "refused"
    msg = deserialize_message(data, PoseArray)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nsec)
    got = np.array([[p.position.x, p.position.y] for p in msg.poses])
    assert np.all(np.isfinite(got)) and np.all(np.abs(got) <= 0.5), got
    return "refused" if refused else "accepted"


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("model file (XML)", _xml_strategy, _check_xml),
    Target("model file (binary)", _binary_strategy, _check_binary),
    Target("bag reader", _bag_strategy, _check_bag),
    Target("message -> features", _features_strategy, _check_features),
    Target("parameter files", _params_strategy, _check_params),
    Target("path parameters", _paths_strategy, _check_path),
    Target("CDR schemas (generated)", _schema_strategy, _check_schema),
    Target("bag metadata (generated)", _metadata_strategy, _check_metadata),
    Target("message stamps (generated)", _stamp_strategy, _check_stamp),
)}


def fuzz(target: Target, examples: int) -> dict[str, Any]:
    """Run ``target`` on ``examples`` hypothesis inputs; count them and the crashes (untyped errors, hangs)."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis.errors import DeadlineExceeded

    counts = {"inputs": 0, "accepted": 0, "refused": 0, "crashes": 0}
    first: list[str] = []

    @settings(max_examples=examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(target.strategy())
    def run(case: Any) -> None:
        import time

        counts["inputs"] += 1
        t0 = time.monotonic()
        try:
            counts[target.check(case)] += 1
        except Exception as exc:  # noqa: BLE001 - a crash: counted and reported, the fuzzing goes on
            counts["crashes"] += 1
            if len(first) < 3:
                first.append(f"{type(exc).__name__}: {str(exc)[:160]} on {str(case)[:160]!r}")
        if time.monotonic() - t0 > DEADLINE.total_seconds():
            counts["crashes"] += 1
            first.append(f"{DeadlineExceeded.__name__}: {time.monotonic() - t0:.1f} s on {str(case)[:160]!r}")

    import contextlib
    import io
    import logging

    # the readers' warnings about each refused input, and rosidl's parser printing each line it
    # refuses, are not the bench's output
    logging.disable(logging.WARNING)
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            run()
    finally:
        logging.disable(logging.NOTSET)
    return {**counts, "first_crashes": first}
