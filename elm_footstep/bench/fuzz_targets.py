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
    import re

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


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("model file (XML)", _xml_strategy, _check_xml),
    Target("model file (binary)", _binary_strategy, _check_binary),
    Target("bag reader", _bag_strategy, _check_bag),
    Target("message -> features", _features_strategy, _check_features),
    Target("parameter files", _params_strategy, _check_params),
    Target("path parameters", _paths_strategy, _check_path),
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

    run()
    return {**counts, "first_crashes": first}
