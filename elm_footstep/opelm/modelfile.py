"""SLFN model files: a documented XML format (the paper's choice) and a compact binary. No pickle.

XML (``.xml``; schema in ``elm_footstep/schema/slfn.xsd``)::

    <slfn format="elm_footstep.slfn" version="1" dtype="float32" inputs="12" outputs="2" kernels="K">
      <card><entry key="command">elm-footstep train ...</entry> ...</card>
      <inputs>  <input  name="v_x" unit="m/s" mean="..." scale="..."/> ... </inputs>
      <outputs> <output name="dx"  unit="m"   mean="..." scale="..." bias="..."/> ... </outputs>
      <kernels>
        <linear   input="3"                         beta="b1 b2"/>
        <sigmoid  bias="b"  weights="w1 ... wd"     beta="b1 b2"/>
        <gaussian width="s" centre="c1 ... cd"      beta="b1 b2"/>
      </kernels>
    </slfn>

Numbers are written with the shortest text that round-trips the stored dtype, so an XML model
loads to the identical arrays. The parser forbids DTDs and entities (no entity expansion, no
external entities) and bounds the file size and counts before allocating.

Binary (``.slfn``): the 8-byte magic ``ELMSLFN\\0``, a little-endian u32 format version, a u32
length and a UTF-8 JSON header (dtype, sizes, names, units, card, array table), then the raw
little-endian arrays, then a CRC-32 of everything before it.
"""
from __future__ import annotations

import json
import os
import stat
import struct
import zlib
from pathlib import Path

import numpy as np

from .pool import KernelSet
from .slfn import SLFN

FORMAT_NAME = "elm_footstep.slfn"
FORMAT_VERSION = 1
MAGIC = b"ELMSLFN\0"
MAX_FILE_BYTES = 256 * 1024 * 1024  # no sane SLFN is larger
MAX_KERNELS = 2_000_000
MAX_DIM = 4096
# Longest run of XML text between markup delimiters (< > " '): expat's work on one token grows faster
# than its length (one 50 MB attribute took >= 34 s), so longer tokens are refused before parsing.
# A model's longest attribute is MAX_DIM numbers of <= 25 characters (about 100 kB); card entries
# are short texts.
MAX_XML_TOKEN_BYTES = 1024 * 1024
# Most characters one number of the XML format may take, separator and indentation included.
_MAX_NUMBER_CHARS = 64

_ARRAYS = (  # name, getter
    ("linear_index", lambda m: m.kernels.linear_index.astype("<i8")),
    ("sigmoid_weight", lambda m: m.kernels.sigmoid_weight),
    ("sigmoid_bias", lambda m: m.kernels.sigmoid_bias),
    ("gaussian_centre", lambda m: m.kernels.gaussian_centre),
    ("gaussian_width", lambda m: m.kernels.gaussian_width),
    ("output_weight", lambda m: m.output_weight),
    ("output_bias", lambda m: m.output_bias),
    ("input_mean", lambda m: m.input_mean),
    ("input_scale", lambda m: m.input_scale),
    ("output_mean", lambda m: m.output_mean),
    ("output_scale", lambda m: m.output_scale),
)


class ModelFileError(ValueError):
    """A model file that cannot be loaded; the message names the file and the fault."""

    def __init__(self, path: str | os.PathLike[str], fault: str) -> None:
        super().__init__(f"{os.fspath(path)}: {fault}")
        self.path = os.fspath(path)
        self.fault = fault


def _fmt(values: np.ndarray) -> str:
    """Shortest round-trip text of each value in its own dtype."""
    values = np.asarray(values).ravel()
    if values.dtype == np.float32:
        return " ".join(np.format_float_positional(v, unique=True, trim="-") if 1e-4 <= abs(v) < 1e7 or v == 0
                        else np.format_float_scientific(v, unique=True, trim="-") for v in values)
    return " ".join(repr(float(v)) for v in values)


def _build(path, dtype: np.dtype, arrays: dict[str, np.ndarray], meta: dict) -> SLFN:
    try:
        ks = KernelSet(
            linear_index=arrays["linear_index"].astype(np.int64),
            sigmoid_weight=arrays["sigmoid_weight"],
            sigmoid_bias=arrays["sigmoid_bias"],
            gaussian_centre=arrays["gaussian_centre"],
            gaussian_width=arrays["gaussian_width"],
        )
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported by _check_finite_output
            model = SLFN(
                kernels=ks,
                output_weight=arrays["output_weight"],
                output_bias=arrays["output_bias"],
                input_mean=arrays["input_mean"],
                input_scale=arrays["input_scale"],
                output_mean=arrays["output_mean"],
                output_scale=arrays["output_scale"],
                input_names=list(meta.get("input_names", [])),
                input_units=list(meta.get("input_units", [])),
                output_names=list(meta.get("output_names", [])),
                output_units=list(meta.get("output_units", [])),
                card={str(k): str(v) for k, v in dict(meta.get("card", {})).items()},
            )
    except (ValueError, TypeError, KeyError, RecursionError) as exc:
        raise ModelFileError(path, f"inconsistent model: {exc}") from exc
    _check_finite_output(path, model)
    return model


def _check_finite_output(path, model: SLFN) -> None:
    """A model must give finite outputs on its own input range: at the input means and at
    mean ± 3 scales (both evaluation paths), else its numbers are unusable, however valid each is."""
    mean, scale = model.input_mean.astype(np.float64), model.input_scale.astype(np.float64)
    with np.errstate(all="ignore"):
        probes = np.stack([mean, mean + 3.0 * scale, mean - 3.0 * scale])
        finite = np.isfinite(model.predict(probes)).all() and np.isfinite(model.predict_rows(probes)).all()
    if not finite:
        raise ModelFileError(path, "inconsistent model: its outputs are not finite at the input means "
                                   "± 3 scales (parameters out of range for its dtype)")


def _dtype(text: object) -> np.dtype:
    """The numpy dtype named by a file; ValueError for anything else (numpy raises TypeError,
    ValueError or even SyntaxError on odd strings, e.g. '1 2 3')."""
    if not isinstance(text, str) or len(text) > 16:
        raise ValueError(f"bad dtype {text!r}")
    try:
        return np.dtype(text)
    except (TypeError, ValueError, SyntaxError):
        raise ValueError(f"bad dtype {text!r}") from None


def _check_size(path: Path) -> int:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ModelFileError(path, "no such model file") from None
    except (OSError, ValueError) as exc:  # ValueError: a NUL byte in the path
        raise ModelFileError(path, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from exc
    if not stat.S_ISREG(st.st_mode):  # a directory, FIFO or device (/dev/zero) would fail or hang
        raise ModelFileError(path, "not a regular file")
    size = st.st_size
    if size > MAX_FILE_BYTES:
        raise ModelFileError(path, f"file is {size} bytes, larger than the {MAX_FILE_BYTES}-byte limit for a model")
    if size == 0:
        raise ModelFileError(path, "file is empty")
    return size


def _check_dims(path, d: int, p: int, counts: dict[str, int]) -> None:
    if not (1 <= d <= MAX_DIM and 1 <= p <= MAX_DIM):
        raise ModelFileError(path, f"absurd sizes: {d} inputs, {p} outputs (limit {MAX_DIM})")
    total = sum(counts.values())
    if any(c < 0 for c in counts.values()) or total > MAX_KERNELS:
        raise ModelFileError(path, f"absurd kernel counts {counts} (limit {MAX_KERNELS})")


# ------------------------------------------------------------------- binary
def save_binary(model: SLFN, path: str | os.PathLike[str]) -> None:
    dt = model.dtype
    arrays = []
    table = []
    for name, get in _ARRAYS:
        a = np.ascontiguousarray(get(model))
        if name != "linear_index":
            a = a.astype(dt.newbyteorder("<"), copy=False)
        arrays.append(a.tobytes())
        table.append({"name": name, "shape": list(a.shape), "dtype": a.dtype.str})
    header = {
        "format": FORMAT_NAME, "dtype": dt.name, "inputs": model.n_inputs, "outputs": model.n_outputs,
        "counts": {"linear": model.kernels.n_linear, "sigmoid": model.kernels.n_sigmoid,
                   "gaussian": model.kernels.n_gaussian},
        "input_names": model.input_names, "input_units": model.input_units,
        "output_names": model.output_names, "output_units": model.output_units,
        "card": model.card, "arrays": table,
    }
    hb = json.dumps(header, separators=(",", ":")).encode()
    body = MAGIC + struct.pack("<II", FORMAT_VERSION, len(hb)) + hb + b"".join(arrays)
    _atomic_write(Path(path), body + struct.pack("<I", zlib.crc32(body)))


def load_binary(path: str | os.PathLike[str]) -> SLFN:
    path = Path(path)
    size = _check_size(path)
    data = path.read_bytes()
    if len(data) < 20 or data[:8] != MAGIC:
        raise ModelFileError(path, "not a binary SLFN model (bad magic; expected 'ELMSLFN')")
    version, hlen = struct.unpack_from("<II", data, 8)
    if version != FORMAT_VERSION:
        raise ModelFileError(path, f"unsupported binary model version {version} (this build reads {FORMAT_VERSION})")
    if 16 + hlen + 4 > size:
        raise ModelFileError(path, f"truncated: header claims {hlen} bytes, file has {size}")
    (crc,) = struct.unpack_from("<I", data, size - 4)
    if zlib.crc32(data[:-4]) != crc:
        raise ModelFileError(path, "checksum mismatch (file truncated or corrupted)")
    try:
        header = json.loads(data[16:16 + hlen].decode())
        if header.get("format") != FORMAT_NAME:
            raise ValueError(f"format {header.get('format')!r}")
        dtype = _dtype(header["dtype"])
        if dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype {dtype}")
        d, p = int(header["inputs"]), int(header["outputs"])
        counts = {k: int(v) for k, v in header["counts"].items()}
        table = header["arrays"]
    except (ValueError, KeyError, TypeError, UnicodeDecodeError, AttributeError, ArithmeticError,
            RecursionError) as exc:  # RecursionError: a header nested thousands of levels deep
        raise ModelFileError(path, f"malformed header: {type(exc).__name__}: {exc}") from exc
    _check_dims(path, d, p, counts)
    offset = 16 + hlen
    arrays: dict[str, np.ndarray] = {}
    try:
        for entry in table:
            name = str(entry["name"])
            shape = tuple(int(s) for s in entry["shape"])
            adt = _dtype(entry["dtype"])
            if adt.kind not in "fi" or any(s < 0 for s in shape):
                raise ValueError(f"array {name}: dtype {adt} shape {shape}")
            nbytes = int(np.prod(shape, dtype=np.int64)) * adt.itemsize
            if offset + nbytes > size - 4:
                raise ModelFileError(path, f"truncated: array {name} needs {nbytes} bytes at offset {offset}")
            arrays[name] = np.frombuffer(data, dtype=adt, count=nbytes // adt.itemsize, offset=offset).reshape(shape).copy()
            offset += nbytes
    except (ValueError, KeyError, TypeError, ArithmeticError) as exc:
        if isinstance(exc, ModelFileError):
            raise
        raise ModelFileError(path, f"malformed array table: {exc}") from exc
    if offset != size - 4:
        raise ModelFileError(path, f"{size - 4 - offset} unexpected bytes after the arrays")
    missing = [n for n, _ in _ARRAYS if n not in arrays]
    if missing:
        raise ModelFileError(path, f"missing arrays: {', '.join(missing)}")
    for name in arrays:
        if name != "linear_index":
            arrays[name] = arrays[name].astype(dtype.newbyteorder("="), copy=False)
    return _build(path, dtype, arrays, header)


# ---------------------------------------------------------------------- XML
def save_xml(model: SLFN, path: str | os.PathLike[str]) -> None:
    from xml.sax.saxutils import quoteattr

    def esc(s: str) -> str:
        return quoteattr(str(s))

    dt = model.dtype
    ks = model.kernels
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<slfn format="{FORMAT_NAME}" version="{FORMAT_VERSION}" dtype="{dt.name}" '
             f'inputs="{model.n_inputs}" outputs="{model.n_outputs}" kernels="{model.n_kernels}">']
    lines.append("  <card>")
    for k, v in model.card.items():
        from xml.sax.saxutils import escape
        lines.append(f"    <entry key={esc(k)}>{escape(str(v))}</entry>")
    lines.append("  </card>")
    lines.append("  <inputs>")
    for i in range(model.n_inputs):
        name = model.input_names[i] if model.input_names else f"x{i}"
        unit = model.input_units[i] if model.input_units else ""
        lines.append(f"    <input name={esc(name)} unit={esc(unit)} mean=\"{_fmt(model.input_mean[i:i+1])}\" "
                     f"scale=\"{_fmt(model.input_scale[i:i+1])}\"/>")
    lines.append("  </inputs>")
    lines.append("  <outputs>")
    for j in range(model.n_outputs):
        name = model.output_names[j] if model.output_names else f"y{j}"
        unit = model.output_units[j] if model.output_units else ""
        lines.append(f"    <output name={esc(name)} unit={esc(unit)} mean=\"{_fmt(model.output_mean[j:j+1])}\" "
                     f"scale=\"{_fmt(model.output_scale[j:j+1])}\" bias=\"{_fmt(model.output_bias[j:j+1])}\"/>")
    lines.append("  </outputs>")
    lines.append("  <kernels>")
    beta = model.output_weight
    r = 0
    for i in range(ks.n_linear):
        lines.append(f'    <linear input="{int(ks.linear_index[i])}" beta="{_fmt(beta[r])}"/>')
        r += 1
    for i in range(ks.n_sigmoid):
        lines.append(f'    <sigmoid bias="{_fmt(ks.sigmoid_bias[i:i+1])}" weights="{_fmt(ks.sigmoid_weight[i])}" '
                     f'beta="{_fmt(beta[r])}"/>')
        r += 1
    for i in range(ks.n_gaussian):
        lines.append(f'    <gaussian width="{_fmt(ks.gaussian_width[i:i+1])}" centre="{_fmt(ks.gaussian_centre[i])}" '
                     f'beta="{_fmt(beta[r])}"/>')
        r += 1
    lines.append("  </kernels>")
    lines.append("</slfn>")
    _atomic_write(Path(path), ("\n".join(lines) + "\n").encode())


def load_xml(path: str | os.PathLike[str]) -> SLFN:
    import defusedxml.ElementTree as DET
    from defusedxml import DefusedXmlException
    from xml.etree.ElementTree import ParseError

    path = Path(path)
    _check_size(path)
    data = path.read_bytes()
    _check_xml_tokens(path, data)
    try:  # one feed of the whole document: expat rescans a token cut across feeds
        root = DET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except DefusedXmlException as exc:
        raise ModelFileError(path, f"forbidden XML construct ({type(exc).__name__}: DTDs and entities are not allowed in a model)") from exc
    except ParseError as exc:
        raise ModelFileError(path, f"malformed XML: {exc}") from exc
    except (LookupError, ValueError) as exc:  # LookupError: an XML declaration naming an unknown encoding
        raise ModelFileError(path, f"malformed XML: {type(exc).__name__}: {exc}") from exc
    if root.tag != "slfn" or root.get("format") != FORMAT_NAME:
        raise ModelFileError(path, f"not an SLFN model (root <{root.tag}> format={root.get('format')!r})")
    try:
        version = int(root.get("version", ""))
    except ValueError:
        raise ModelFileError(path, f"bad version attribute {root.get('version')!r}") from None
    if version != FORMAT_VERSION:
        raise ModelFileError(path, f"unsupported XML model version {version} (this build reads {FORMAT_VERSION})")
    try:
        dtype = _dtype(root.get("dtype", "float32"))
        if dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype {dtype}")
        d, p, k = int(root.get("inputs")), int(root.get("outputs")), int(root.get("kernels"))

        def nums(el, attr: str, count: int) -> np.ndarray:
            text = el.get(attr)
            if text is None:
                raise ValueError(f"<{el.tag}> lacks attribute {attr!r}")
            if len(text) > _MAX_NUMBER_CHARS * count:  # checked before splitting a long string
                raise ValueError(f"<{el.tag} {attr}> has {len(text)} characters, too many for {count} numbers")
            parts = text.split()
            if len(parts) != count:
                raise ValueError(f"<{el.tag} {attr}> has {len(parts)} numbers, expected {count}")
            return np.array([float(v) for v in parts], dtype=np.float64).astype(dtype)

        inputs = root.find("inputs")
        outputs = root.find("outputs")
        kernels = root.find("kernels")
        if inputs is None or outputs is None or kernels is None:
            raise ValueError("missing <inputs>, <outputs> or <kernels>")
        ins, outs = list(inputs), list(outputs)
        kels = list(kernels)
        counts = {t: sum(1 for e in kels if e.tag == t) for t in ("linear", "sigmoid", "gaussian")}
        _check_dims(path, d, p, counts)
        if len(ins) != d or len(outs) != p or len(kels) != k or sum(counts.values()) != k:
            raise ValueError(f"declared {d} inputs/{p} outputs/{k} kernels, found {len(ins)}/{len(outs)}/{len(kels)} "
                             f"(kernel tags: {counts})")
        order = {"linear": 0, "sigmoid": 1, "gaussian": 2}
        tags = [order.get(e.tag, -1) for e in kels]
        if -1 in tags:
            raise ValueError(f"unknown kernel element <{kels[tags.index(-1)].tag}>")
        if tags != sorted(tags):
            raise ValueError("kernels must be listed linear, then sigmoid, then gaussian")
        arrays = {
            "input_mean": np.concatenate([nums(e, "mean", 1) for e in ins]),
            "input_scale": np.concatenate([nums(e, "scale", 1) for e in ins]),
            "output_mean": np.concatenate([nums(e, "mean", 1) for e in outs]),
            "output_scale": np.concatenate([nums(e, "scale", 1) for e in outs]),
            "output_bias": np.concatenate([nums(e, "bias", 1) for e in outs]),
            "linear_index": np.array([int(e.get("input", "-1")) for e in kels if e.tag == "linear"], dtype=np.int64),
            "sigmoid_weight": np.array([nums(e, "weights", d) for e in kels if e.tag == "sigmoid"], dtype=dtype).reshape(-1, d),
            "sigmoid_bias": np.array([nums(e, "bias", 1)[0] for e in kels if e.tag == "sigmoid"], dtype=dtype),
            "gaussian_centre": np.array([nums(e, "centre", d) for e in kels if e.tag == "gaussian"], dtype=dtype).reshape(-1, d),
            "gaussian_width": np.array([nums(e, "width", 1)[0] for e in kels if e.tag == "gaussian"], dtype=dtype),
            "output_weight": np.array([nums(e, "beta", p) for e in kels], dtype=dtype).reshape(-1, p),
        }
        meta = {
            "input_names": [e.get("name", "") for e in ins],
            "input_units": [e.get("unit", "") for e in ins],
            "output_names": [e.get("name", "") for e in outs],
            "output_units": [e.get("unit", "") for e in outs],
            "card": {e.get("key", ""): (e.text or "") for e in (root.find("card") or [])},
        }
    except (ValueError, TypeError, ArithmeticError) as exc:
        raise ModelFileError(path, f"malformed model: {exc}") from exc
    return _build(path, dtype, arrays, meta)


def _check_xml_tokens(path, data: bytes) -> None:
    """Refuse a text run (attribute value, element text) longer than MAX_XML_TOKEN_BYTES between
    markup delimiters, before expat sees it. Checked per aligned block: a block of that size
    without any delimiter lies inside a run at least that long, so runs up to the limit always
    pass and runs of twice it never do; the cost is one C-level search per block."""
    import re

    delimiter = re.compile(rb"[<>\"']")
    block = MAX_XML_TOKEN_BYTES
    for start in range(0, max(len(data) - block + 1, 0), block):
        if delimiter.search(data, start, start + block) is None:
            raise ModelFileError(path, f"an XML attribute or text of more than {block} bytes at byte {start}: "
                                       "no model holds one")


# -------------------------------------------------------------------- front
def save_model(model: SLFN, path: str | os.PathLike[str]) -> Path:
    """Write ``model`` to ``path``: XML for ``.xml``, binary for ``.slfn`` (or ``.bin``)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".xml":
        save_xml(model, path)
    elif suffix in (".slfn", ".bin"):
        save_binary(model, path)
    else:
        raise ValueError(f"{path}: unknown model file extension {suffix!r} (use .xml or .slfn)")
    return path


def load_model(path: str | os.PathLike[str]) -> SLFN:
    """Load an SLFN from an XML or binary model file (format detected from the content)."""
    path = Path(path)
    _check_size(path)
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head == MAGIC:
        return load_binary(path)
    if head.lstrip().startswith(b"<"):
        return load_xml(path)
    raise ModelFileError(path, "neither a binary SLFN (magic 'ELMSLFN') nor an XML model")


def _atomic_write(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
