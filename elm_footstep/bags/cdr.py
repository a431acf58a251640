"""CDR (XCDR1, little endian) payloads of ROS 2 messages, without rclpy: encode, decode, measure.

A :class:`Codec` is generated per schema from its ``ros2msg`` text (each definition parsed with
rosidl_adapter's public ``parse_message_string``, the .msg parser of rosidl itself): Python source
with one encoder and one decoder function per message type, compiled once. It takes rclpy message objects as they are (numpy fixed-size arrays,
``array.array`` sequences, ``bytes`` octets), dicts or attribute namespaces, and decodes either to
the rclpy message classes or to plain namespaces. About 10x faster than the schema-interpreting
codec of mcap-ros2-support, which matters for a trainer writing thousands of bags. It stays (rather
than rosbags' typestore) by the 20 % rule of issue 18: timeit, µs per message, encode/decode, this
codec vs rosbags 0.11.9: Odometry 10.6/18.9 vs 9.7/15.7, JointState 9.0/13.2 vs 12.1/15.7 (+34 %
encode), PoseArray 7.7/10.8 vs 6.7/12.1; and rosbags decodes to its own classes, not rclpy messages.

:func:`payload_size` walks a payload to find where the message really ends: rclpy/Fast DDS payloads
can carry trailing bytes (e.g. after empty float64 sequences) that strict readers such as
``rosbags`` reject, so the recorder trims them (:func:`trim_payload`).
"""
from __future__ import annotations

import array
import functools
import keyword
import re
import struct
from types import SimpleNamespace
from typing import Any

import numpy as np
from rosidl_adapter.parser import parse_message_string

from .msgtypes import message_class

CDR_LE_HEADER = b"\x00\x01\x00\x00"

# rosidl primitive -> (struct code, size, array.array typecode, numpy dtype)
_PRIM: dict[str, tuple[str, int, str | None, str | None]] = {
    "bool": ("?", 1, None, None),
    "byte": ("B", 1, None, None),
    "char": ("B", 1, "B", "u1"),
    "int8": ("b", 1, "b", "i1"),
    "uint8": ("B", 1, "B", "u1"),
    "int16": ("h", 2, "h", "<i2"),
    "uint16": ("H", 2, "H", "<u2"),
    "int32": ("i", 4, "i", "<i4"),
    "uint32": ("I", 4, "I", "<u4"),
    "int64": ("q", 8, "q", "<i8"),
    "uint64": ("Q", 8, "Q", "<u8"),
    "float32": ("f", 4, "f", "<f4"),
    "float64": ("d", 8, "d", "<f8"),
}
_U32 = struct.Struct("<I")
_ZEROS = tuple(b"\0" * n for n in range(8))
# Deepest nesting of message types a codec accepts: the generated code and :func:`payload_size`
# recurse once per level (ROS's deepest standard types nest about 6 levels).
MAX_NESTING = 64


class CodecError(ValueError):
    """A message does not fit its schema (wrong length, missing field, out-of-range value)."""


# A ``ros2msg`` schema: the root type's .msg text, then each dependency after a line of '=' (rosbag2
# writes 80) and a ``MSG: pkg/Type`` line.
_SEPARATOR = re.compile(r"^={3,}$", re.MULTILINE)
_MSG_LINE = re.compile(r"^MSG:\s+(\S+)$", re.MULTILINE)


def split_definition(type_name: str, definition: str) -> list[tuple[str, str]]:
    """``(type name, .msg text)`` of the root type and of every dependency in a ``ros2msg`` schema."""
    text = "\n".join(line for line in definition.splitlines() if line.strip())
    out = []
    name = type_name
    for section in _SEPARATOR.split(text):
        section = section.strip()
        match = _MSG_LINE.match(section)
        if match:
            name = match.group(1)
            section = _MSG_LINE.sub("", section)
        out.append((name, section))
    return out


@functools.lru_cache(maxsize=256)
def _specs(type_name: str, definition: str) -> dict[str, Any]:
    """Parsed MessageSpecification of every type in the schema, by ``pkg/msg/Type`` and ``pkg/Type``."""
    specs: dict[str, Any] = {}
    try:
        for name, text in split_definition(type_name, definition):
            pkg, msg = name.split("/")[0], name.split("/")[-1]
            spec = parse_message_string(pkg, msg, text)
            specs[name] = spec
            specs[f"{pkg}/{msg}"] = spec
    except Exception as exc:  # noqa: BLE001 - the parser raises NameError, ValueError, InvalidResourceName...
        raise CodecError(f"the definition of {type_name} does not parse: {exc}") from None
    if type_name not in specs:
        raise CodecError(f"the definition of {type_name} does not parse")
    # The codec is generated Python source: every name from the (outside) schema that goes into it
    # must be a plain identifier, so a hostile definition can never inject code.
    # Field names become attribute names in that source, so Python keywords are refused too.
    for spec in specs.values():
        names = [spec.base_type.pkg_name, spec.base_type.type, *(f.name for f in spec.fields)]
        bad = [n for n in names if not (isinstance(n, str) and n.isidentifier() and n.isascii())]
        bad += [f.name for f in spec.fields if keyword.iskeyword(f.name)]
        if bad:
            raise CodecError(f"the definition of {type_name} has names that are not identifiers or are Python keywords: {bad}")
    _check_nesting(type_name, specs)
    return specs


def _check_nesting(type_name: str, specs: dict[str, Any]) -> None:
    """Every nested type is defined, none contains itself, and nesting stays within MAX_NESTING."""
    depth: dict[str, int] = {}

    def visit(spec: Any, path: tuple[str, ...]) -> int:
        key = f"{spec.base_type.pkg_name}/{spec.base_type.type}"
        if key in depth:
            return depth[key]
        if key in path:
            raise CodecError(f"the definition of {type_name} is recursive: {' -> '.join(path + (key,))}")
        if len(path) >= MAX_NESTING:
            raise CodecError(f"the definition of {type_name} nests more than {MAX_NESTING} types deep")
        deepest = 0
        for field in spec.fields:
            ftype = field.type
            if ftype.is_primitive_type():
                continue
            nested = specs.get(f"{ftype.pkg_name}/{ftype.type}")
            if nested is None:
                raise CodecError(f"the definition of {type_name} lacks {ftype.pkg_name}/{ftype.type}")
            deepest = max(deepest, visit(nested, path + (key,)))
        depth[key] = deepest + 1
        return depth[key]

    visit(specs[type_name], ())


def _min_wire_size(spec: Any, specs: dict[str, Any], memo: dict[str, int] | None = None) -> int:
    """Fewest payload bytes a message of ``spec`` can occupy (alignment ignored): a lower bound
    that lets a decoder refuse an array the remaining bytes cannot hold before looping over it."""
    if not spec.fields:
        return 1
    memo = {} if memo is None else memo
    key = f"{spec.base_type.pkg_name}/{spec.base_type.type}"
    if key in memo:
        return memo[key]
    total = 0
    for field in spec.fields:
        ftype = field.type
        if ftype.is_primitive_type():
            one = 4 if ftype.type in ("string", "wstring") else _PRIM[ftype.type][1]
        else:
            one = _min_wire_size(specs[f"{ftype.pkg_name}/{ftype.type}"], specs, memo)
        if not ftype.is_array:
            total += one
        elif ftype.is_fixed_size_array() and ftype.array_size is not None:
            total += one * ftype.array_size
        else:
            total += 4  # the sequence length
    memo[key] = total
    return total


def _raise(message: str) -> str:
    """Generated statement raising CodecError(message): quoted by repr, whatever the text holds."""
    return f"raise CodecError({message!r})"


class _Fields:
    """Attribute view of a dict message; missing fields read as the schema's defaults."""

    __slots__ = ("_d", "_defaults")

    def __init__(self, d: dict, defaults: dict) -> None:
        self._d, self._defaults = d, defaults

    def __getattr__(self, name: str) -> Any:
        try:
            return self._d[name]
        except KeyError:
            try:
                value = self._defaults[name]
            except KeyError:
                raise AttributeError(name) from None
            # fixed-size arrays: a fresh list per use, built only when needed (a schema may
            # declare millions of elements; the codec must not allocate them up front)
            return value() if isinstance(value, _ListDefault) else value


class _ListDefault:
    """Default of a fixed-size array field: ``size`` copies of ``item``, built when asked for."""

    __slots__ = ("item", "size")

    def __init__(self, item: Any, size: int) -> None:
        self.item, self.size = item, size

    def __call__(self) -> list:
        return [self.item] * self.size


# --- runtime helpers the generated code calls ---------------------------------------------------
def _num_array(v: Any, code: str, tc: str | None, dtype: str | None, n: int | None, name: str) -> bytes:
    """Bytes of a numeric array (``n``: required length for fixed arrays)."""
    if isinstance(v, np.ndarray):
        if n is not None and v.size != n:
            raise CodecError(f"field {name!r} needs {n} values, got {v.size}")
        return np.ascontiguousarray(v, dtype=dtype).tobytes()
    if isinstance(v, array.array) and v.typecode == tc:
        if n is not None and len(v) != n:
            raise CodecError(f"field {name!r} needs {n} values, got {len(v)}")
        return v.tobytes()
    if isinstance(v, (bytes, bytearray)) and code in "Bb":
        if n is not None and len(v) != n:
            raise CodecError(f"field {name!r} needs {n} values, got {len(v)}")
        return bytes(v)
    seq = list(v)
    if n is not None and len(seq) != n:
        raise CodecError(f"field {name!r} needs {n} values, got {len(seq)}")
    if code == "B" and seq and isinstance(seq[0], (bytes, bytearray)):  # rclpy octets: [b'a', b'b']
        return b"".join(seq)
    try:
        return struct.pack(f"<{len(seq)}{code}", *seq)
    except struct.error as exc:
        raise CodecError(f"field {name!r}: {exc}") from None


def _octet(v: Any) -> int:
    return v[0] if isinstance(v, (bytes, bytearray)) else int(v)


def _enc_string(b: bytearray, v: Any, name: str) -> None:
    if not isinstance(v, str):
        raise CodecError(f"field {name!r} must be a str, got {type(v).__name__}")
    s = v.encode("utf-8")
    b += _ZEROS[(4 - len(b)) & 3]
    b += _U32.pack(len(s) + 1)
    b += s
    b += b"\0"


def _dec_string(buf: Any, p: int) -> tuple[str, int]:
    p += (-p) & 3
    (n,) = _U32.unpack_from(buf, p)
    p += 4
    end = p + n
    if end > len(buf):
        raise CodecError(f"string of {n} bytes runs past the payload end")
    if not n:
        return "", end
    if buf[end - 1]:
        raise CodecError(f"string of {n} bytes does not end in NUL (0x{buf[end - 1]:02x})")
    return str(buf[p:end - 1], "utf-8"), end


class Codec:
    """Encoder/decoder of one message type, generated from its full ``ros2msg`` definition."""

    def __init__(self, type_name: str, definition: str) -> None:
        self.type_name = type_name
        self.definition = definition
        self._specs = _specs(type_name, definition)
        self._ns: dict[str, Any] = {
            "struct": struct, "np": np, "array": array, "_U32": _U32, "_Z": _ZEROS, "CodecError": CodecError,
            "_num_array": _num_array, "_octet": _octet, "_enc_string": _enc_string, "_dec_string": _dec_string,
            "_Fields": _Fields, "SimpleNamespace": SimpleNamespace,
        }
        self._done: set[str] = set()
        self._min_sizes: dict[str, int] = {}
        self._lines: list[str] = []
        root = self._key(self._specs[type_name])
        self._generate(self._specs[type_name])
        source = "\n".join(self._lines)
        try:
            exec(compile(source, f"<cdr codec {type_name}>", "exec"), self._ns)  # noqa: S102 - generated from a parsed schema
        except (SyntaxError, RecursionError) as exc:  # a schema checked by _specs never gets here
            raise CodecError(f"the definition of {type_name} gives no codec: {type(exc).__name__}: {exc}") from None
        self._encode = self._ns[f"enc_{root}"]
        self._decode_ros = self._ns[f"decros_{root}"]
        self._decode_ns = self._ns[f"decns_{root}"]
        self._root = root

    # -- public --
    def encode(self, message: Any) -> bytes:
        """CDR bytes (4-byte header included) of an rclpy message, dict or namespace."""
        b = bytearray(CDR_LE_HEADER)
        if isinstance(message, dict):
            message = self._ns[f"wrap_{self._root}"](message)
        try:
            self._encode(message, b)
        except CodecError:
            raise
        except (AttributeError, TypeError, ValueError, struct.error, OverflowError) as exc:
            raise CodecError(f"{type(exc).__name__}: {exc}") from exc
        return bytes(b)

    def decode(self, data: bytes | memoryview, *, ros: bool = True) -> Any:
        """Decode a payload: an rclpy message object (``ros``) or an attribute namespace."""
        if len(data) < 4 or data[0] != 0 or data[1] != 1:
            raise CodecError(f"not a little-endian CDR payload (encapsulation header {bytes(data[:4]).hex()})")
        buf = memoryview(data)[4:]
        try:
            msg, _ = (self._decode_ros if ros else self._decode_ns)(buf, 0)
        except CodecError:
            raise
        except (struct.error, ValueError, UnicodeDecodeError, IndexError, RecursionError) as exc:
            raise CodecError(f"{type(exc).__name__}: {exc}") from exc
        return msg

    # -- generation --
    @staticmethod
    def _scalar_runs(fields: Any) -> dict[int, int]:
        """start index -> end index of each run of >= 2 consecutive numeric scalar fields."""
        runs: dict[int, int] = {}
        i = 0
        while i < len(fields):
            j = i
            while j < len(fields) and _scalar_kind(fields[j]) is not None:
                j += 1
            if j - i >= 2:
                runs[i] = j
            i = max(j, i + 1)
        return runs

    def _emit_run(self, key: str, start: int, fields: Any, enc: list, dec_ros: list, dec_ns: list,
                  defaults: dict) -> None:
        """Code for consecutive scalars: their padding depends only on the start offset mod 8
        (XCDR1 aligns each primitive to its size, at most 8), so one struct per residue."""
        kinds = [_scalar_kind(f) for f in fields]
        first = _PRIM[kinds[0]][1]
        layouts: list[struct.Struct | None] = []
        for residue in range(8):
            if residue % first:
                layouts.append(None)
                continue
            pos, fmt = residue, "<"
            for t in kinds:
                code, size = _PRIM[t][0], _PRIM[t][1]
                pad = (-pos) % size
                fmt += "x" * pad + code
                pos += pad + size
            layouts.append(struct.Struct(fmt))
        run = f"R_{key}_{start}"
        self._ns[run] = layouts
        values = [f"v{start + k}" for k in range(len(fields))]
        for f, t in zip(fields, kinds):
            defaults[f.name] = False if t == "bool" else (b"\0" if t == "byte" else (0.0 if t.startswith("float") else 0))
        packed = ", ".join(f"_octet({v})" if t == "byte" else v for v, t in zip(values, kinds))
        if first > 1:
            enc.append(f"    b += _Z[(4 - len(b)) & {first - 1}]")
        enc.append(f"    b += {run}[(len(b) - 4) & 7].pack({packed})")
        for d, is_ros in ((dec_ros, True), (dec_ns, False)):
            if first > 1:
                d.append(f"    p += (-p) & {first - 1}")
            d.append(f"    st = {run}[p & 7]")
            d.append(f"    ({', '.join(values)},) = st.unpack_from(buf, p); p += st.size")
            if is_ros:
                d += [f"    {v} = bytes(({v},))" for v, t in zip(values, kinds) if t == "byte"]

    @staticmethod
    def _key(spec: Any) -> str:
        return f"{spec.base_type.pkg_name}__{spec.base_type.type}"

    def _nested(self, ftype: Any) -> Any:
        spec = self._specs.get(f"{ftype.pkg_name}/{ftype.type}")
        if spec is None:
            raise CodecError(f"the definition of {self.type_name} lacks {ftype.pkg_name}/{ftype.type}")
        return spec

    def _generate(self, spec: Any) -> None:
        key = self._key(spec)
        if key in self._done:
            return
        self._done.add(key)
        pkg, name = spec.base_type.pkg_name, spec.base_type.type
        try:
            self._ns[f"cls_{key}"] = message_class(f"{pkg}/msg/{name}")
        except Exception:  # noqa: BLE001 - type not installed: decode to namespaces only
            self._ns[f"cls_{key}"] = None
        self._ns[f"ns_{key}"] = type(name, (SimpleNamespace,), {"_type": f"{pkg}/msg/{name}"})
        defaults: dict[str, Any] = {}
        self._ns[f"defaults_{key}"] = defaults
        enc = [f"def enc_{key}(m, b):"]
        dec_ros = [f"def decros_{key}(buf, p):"]
        dec_ns = [f"def decns_{key}(buf, p):"]
        wrap = [f"def wrap_{key}(d):", f"    return _Fields(d, defaults_{key})"]
        nested_todo = []
        if not spec.fields:  # an empty message is one uint8 on the wire
            enc.append("    b += b'\\0'")
            for d in (dec_ros, dec_ns):
                d.append("    p += 1")
        names = []
        runs = self._scalar_runs(spec.fields)
        skip_until = -1
        for i, field in enumerate(spec.fields):
            f, ftype = field.name, field.type
            names.append(f)
            v = f"v{i}"
            if i < skip_until:  # read by the run that started before
                continue
            if i in runs:  # consecutive numeric scalars: one struct call for them all
                end = runs[i]
                enc += [f"    v{k} = m.{spec.fields[k].name}" for k in range(i, end)]
                self._emit_run(key, i, spec.fields[i:end], enc, dec_ros, dec_ns, defaults)
                skip_until = end
                continue
            enc.append(f"    {v} = m.{f}")
            fixed = ftype.is_array and ftype.is_fixed_size_array() and ftype.array_size is not None
            bound = ftype.array_size if (ftype.is_array and ftype.is_upper_bound) else None
            if ftype.is_primitive_type():
                t = ftype.type
                if t == "wstring":
                    raise CodecError(f"{pkg}/{name}.{f}: wstring fields are not supported")
                if t == "string":
                    if not ftype.is_array:
                        defaults[f] = ""
                        enc.append(f"    _enc_string(b, {v}, {f!r})")
                        for d in (dec_ros, dec_ns):
                            d.append(f"    {v}, p = _dec_string(buf, p)")
                    else:
                        defaults[f] = _ListDefault("", ftype.array_size) if fixed else []
                        if fixed:
                            enc.append(f"    if len({v}) != {ftype.array_size}: "
                                       + _raise(f"field {f!r} needs {ftype.array_size} strings"))
                        else:
                            if bound is not None:
                                enc.append(f"    if len({v}) > {bound}: " + _raise(f"field {f!r} holds at most {bound} strings"))
                            enc.append(f"    b += _Z[(4 - len(b)) & 3]; b += _U32.pack(len({v}))")
                        enc.append(f"    for s in {v}: _enc_string(b, s, {f!r})")
                        for d in (dec_ros, dec_ns):
                            if fixed:
                                d.append(f"    n = {ftype.array_size}")
                            else:
                                d.append("    p += (-p) & 3; (n,) = _U32.unpack_from(buf, p); p += 4")
                                if bound is not None:
                                    d.append(f"    if n > {bound}: " + _raise(f"field {f!r} holds at most {bound} strings"))
                            # (no byte check before the loop: each string takes at least its 4-byte
                            # length, so a huge n fails within len(buf) / 4 iterations)
                            d.append(f"    {v} = []")
                            d.append(f"    for _ in range(n):\n        s, p = _dec_string(buf, p); {v}.append(s)")
                    continue
                code, size, tc, dtype = _PRIM[t]
                align = f"(-p) & {size - 1}" if size > 1 else None
                if not ftype.is_array:
                    defaults[f] = False if t == "bool" else (b"\0" if t == "byte" else (0.0 if t.startswith("float") else 0))
                    self._ns[f"S_{t}"] = struct.Struct("<" + code)
                    if size > 1:
                        enc.append(f"    b += _Z[(4 - len(b)) & {size - 1}]")
                    val = f"_octet({v})" if t == "byte" else v
                    enc.append(f"    b += S_{t}.pack({val})")
                    for d, is_ros in ((dec_ros, True), (dec_ns, False)):
                        if align:
                            d.append(f"    p += {align}")
                        d.append(f"    ({v},) = S_{t}.unpack_from(buf, p); p += {size}")
                        if t == "byte" and is_ros:
                            d.append(f"    {v} = bytes(({v},))")
                    continue
                # numeric / bool / byte arrays
                n_expr = str(ftype.array_size) if fixed else "n"
                defaults[f] = _ListDefault(0, ftype.array_size) if fixed else []
                tcn = repr(tc)
                dtn = repr(dtype)
                if not fixed:
                    enc.append(f"    data = _num_array({v}, {code!r}, {tcn}, {dtn}, None, {f!r})")
                    enc.append(f"    n = len(data) // {size}")
                    if bound is not None:
                        enc.append(f"    if n > {bound}: " + _raise(f"field {f!r} holds at most {bound} values"))
                    enc.append("    b += _Z[(4 - len(b)) & 3]; b += _U32.pack(n)")
                else:
                    enc.append(f"    data = _num_array({v}, {code!r}, {tcn}, {dtn}, {ftype.array_size}, {f!r})")
                if size > 1:
                    enc.append(f"    if data: b += _Z[(4 - len(b)) & {size - 1}]")
                enc.append("    b += data")
                for d, is_ros in ((dec_ros, True), (dec_ns, False)):
                    if not fixed:
                        d.append("    p += (-p) & 3; (n,) = _U32.unpack_from(buf, p); p += 4")
                        if bound is not None:
                            d.append(f"    if n > {bound}: " + _raise(f"field {f!r} holds at most {bound} values"))
                    if size > 1:
                        d.append(f"    if {n_expr}: p += {align}")
                    d.append(f"    end = p + {n_expr} * {size}")
                    d.append("    if end > len(buf): " + _raise("array runs past the payload end"))
                    raw = "bytes(buf[p:end])"
                    if t == "bool":
                        d.append(f"    {v} = [x != 0 for x in buf[p:end]]")
                    elif t == "byte":
                        d.append(f"    {v} = [bytes((x,)) for x in buf[p:end]]" if is_ros else f"    {v} = {raw}")
                    elif is_ros and fixed:
                        d.append(f"    {v} = np.frombuffer({raw}, dtype={dtn}).copy()")
                    elif is_ros:
                        d.append(f"    {v} = array.array({tcn}, {raw})")
                    elif t in ("uint8", "char"):
                        d.append(f"    {v} = {raw}")
                    else:
                        d.append(f"    {v} = list(struct.unpack_from('<%d{code}' % {n_expr}, buf, p))")
                    d.append("    p = end")
                continue
            # nested message types
            nested = self._nested(ftype)
            nkey = self._key(nested)
            nested_todo.append(nested)
            if not ftype.is_array:
                defaults[f] = _LazyDefault(self._ns, nkey)
                enc.append(f"    if isinstance({v}, dict): {v} = wrap_{nkey}({v})")
                enc.append(f"    enc_{nkey}({v}, b)")
                dec_ros.append(f"    {v}, p = decros_{nkey}(buf, p)")
                dec_ns.append(f"    {v}, p = decns_{nkey}(buf, p)")
            else:
                defaults[f] = []
                if fixed:
                    enc.append(f"    if len({v}) != {ftype.array_size}: "
                               + _raise(f"field {f!r} needs {ftype.array_size} messages"))
                else:
                    if bound is not None:
                        enc.append(f"    if len({v}) > {bound}: " + _raise(f"field {f!r} holds at most {bound} messages"))
                    enc.append(f"    b += _Z[(4 - len(b)) & 3]; b += _U32.pack(len({v}))")
                enc.append(f"    for x in {v}:\n        enc_{nkey}(wrap_{nkey}(x) if isinstance(x, dict) else x, b)")
                # every element takes at least `least` bytes: an array the payload cannot hold is
                # refused before the loop (a schema may declare Foo[2000000000])
                least = _min_wire_size(nested, self._specs, self._min_sizes)
                for d, prefix in ((dec_ros, "decros"), (dec_ns, "decns")):
                    if fixed:
                        d.append(f"    n = {ftype.array_size}")
                        d.append(f"    if p + {least * ftype.array_size} > len(buf): "
                                 + _raise(f"field {f!r}: {ftype.array_size} messages run past the payload end"))
                    else:
                        d.append("    p += (-p) & 3; (n,) = _U32.unpack_from(buf, p); p += 4")
                        if bound is not None:
                            d.append(f"    if n > {bound}: " + _raise(f"field {f!r} holds at most {bound} messages"))
                        d.append(f"    if n * {least} > len(buf) - p: " + _raise("sequence length runs past the payload end"))
                    d.append(f"    {v} = []")
                    d.append(f"    for _ in range(n):\n        x, p = {prefix}_{nkey}(buf, p); {v}.append(x)")
        kwargs = ", ".join(f"{f}=v{i}" for i, f in enumerate(names))
        dec_ros.append(f"    cls = cls_{key}")
        dec_ros.append("    if cls is None: " + _raise(f"message type {pkg}/msg/{name} is not installed; decode to namespaces"))
        # __new__ + setters: __init__ would first build (and throw away) a default of every field
        dec_ros.append("    o = cls.__new__(cls)")
        dec_ros.append("    o._check_fields = False")
        dec_ros += [f"    o.{f} = v{i}" for i, f in enumerate(names)]
        dec_ros.append("    return o, p")
        dec_ns.append(f"    return ns_{key}({kwargs}), p")
        if len(enc) == 1:
            enc.append("    pass")
        self._lines += enc + dec_ros + dec_ns + wrap
        for nested in nested_todo:
            self._generate(nested)


def _scalar_kind(field: Any) -> str | None:
    """The primitive type of a numeric/bool scalar field (one a struct format can carry)."""
    ftype = field.type
    if ftype.is_primitive_type() and not ftype.is_array and ftype.type in _PRIM:
        return ftype.type
    return None


class _LazyDefault:
    """Default of a nested field in a dict message: an empty dict view of the nested type."""

    def __init__(self, ns: dict, key: str) -> None:
        self._ns, self._key = ns, key

    def __getattr__(self, name: str) -> Any:
        return getattr(self._ns[f"wrap_{self._key}"]({}), name)


@functools.lru_cache(maxsize=256)
def codec_for(type_name: str, definition: str) -> Codec:
    """The (cached) codec of ``type_name`` with its full ``ros2msg`` definition."""
    return Codec(type_name, definition)


def payload_size(type_name: str, definition: str, data: bytes | memoryview) -> int:
    """Bytes of ``data`` (header included) that the message actually occupies.

    Raises ValueError when ``data`` is shorter than the message its schema describes.
    """
    specs = _specs(type_name, definition)
    body = memoryview(data)[4:]
    end = len(body)

    def need(pos: int, n: int) -> None:
        if pos + n > end:
            raise ValueError(f"CDR payload of {type_name} ends at {end + 4}, needs {pos + n + 4} bytes")

    def u32(pos: int) -> tuple[int, int]:
        pos += (-pos) % 4
        need(pos, 4)
        return _U32.unpack_from(body, pos)[0], pos + 4

    def walk(spec: Any, pos: int) -> int:
        if not spec.fields:
            need(pos, 1)
            return pos + 1
        for field in spec.fields:
            ftype = field.type
            if ftype.is_array:
                if ftype.is_fixed_size_array() and ftype.array_size is not None:
                    count = ftype.array_size
                else:
                    count, pos = u32(pos)
            else:
                count = None
            n = 1 if count is None else count
            if ftype.is_primitive_type():
                if ftype.type in ("string", "wstring"):
                    width = 1 if ftype.type == "string" else 4
                    for _ in range(n):
                        length, pos = u32(pos)
                        need(pos, length * width)
                        pos += length * width
                else:
                    size = _PRIM[ftype.type][1]
                    if n:
                        pos += (-pos) % size
                        need(pos, n * size)
                        pos += n * size
            else:
                nested = specs.get(f"{ftype.pkg_name}/{ftype.type}")
                if nested is None:
                    raise ValueError(f"schema of {type_name} lacks {ftype.pkg_name}/{ftype.type}")
                for _ in range(n):
                    pos = walk(nested, pos)
        return pos

    return 4 + walk(specs[type_name], 0)


def trim_payload(type_name: str, definition: str, data: bytes) -> bytes:
    """``data`` without bytes past the end of its message (kept 4-byte aligned, zero padded)."""
    size = payload_size(type_name, definition, data)
    padded = size + (-size) % 4
    if padded >= len(data):
        return data
    return bytes(data[:size]) + b"\0" * (padded - size)
