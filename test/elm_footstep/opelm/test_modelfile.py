"""SLFN model files: round trips, and every kind of bad file failing with a clear error."""
from __future__ import annotations

import struct
import zlib

import numpy as np
import pytest

from elm_footstep.opelm import OPELM, ModelFileError, load_model, save_model
from elm_footstep.opelm.modelfile import MAGIC


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (800, 4))
    Y = np.c_[np.sin(2 * X[:, 0]) + X[:, 1], X[:, 2] * X[:, 3]]
    est = OPELM(n_kernels=60, n_sigmoid=150, n_gaussian=60, random_state=0,
                input_names=["a", "b", "c", "d"], input_units=["m", "m/s", "rad", ""],
                output_names=["dx", "dy"], output_units=["m", "m"]).fit(X, Y)
    m = est.model_
    m.card["command"] = 'elm-footstep train --preset tiny & <quoted> "x"'
    assert m.kernels.n_linear and m.kernels.n_sigmoid and m.kernels.n_gaussian
    return m


@pytest.fixture(scope="module")
def queries():
    return np.random.default_rng(1).uniform(-1.2, 1.2, (500, 4))


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_round_trips(tmp_path, queries, dtype):
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (400, 4))
    Y = np.c_[np.sin(2 * X[:, 0]), X[:, 2] * X[:, 3]]
    m = OPELM(n_kernels=40, n_sigmoid=100, n_gaussian=20, dtype=dtype, random_state=3).fit(X, Y).model_
    ref = m.predict(queries)
    b = load_model(save_model(m, tmp_path / "m.slfn"))
    x = load_model(save_model(m, tmp_path / "m.xml"))
    np.testing.assert_array_equal(b.predict(queries), ref)  # binary: bit-identical
    np.testing.assert_allclose(x.predict(queries), ref, rtol=1e-6, atol=1e-12 * np.abs(ref).max())
    assert b.dtype == np.dtype(dtype) and x.dtype == np.dtype(dtype)


def test_metadata_survives(tmp_path, model):
    for name in ("m.xml", "m.slfn"):
        back = load_model(save_model(model, tmp_path / name))
        assert back.input_names == ["a", "b", "c", "d"]
        assert back.input_units == ["m", "m/s", "rad", ""]
        assert back.output_names == ["dx", "dy"]
        assert back.card == model.card
        assert back.n_kernels == model.n_kernels and back.n_numbers == model.n_numbers


def test_unknown_extension(tmp_path, model):
    with pytest.raises(ValueError, match="extension"):
        save_model(model, tmp_path / "m.pkl")


def _expect(path, match):
    with pytest.raises(ModelFileError, match=match) as info:
        load_model(path)
    assert str(path) in str(info.value)  # the error names the file


def test_missing_and_empty(tmp_path):
    _expect(tmp_path / "nope.xml", "no such model file")
    (tmp_path / "empty.xml").write_bytes(b"")
    _expect(tmp_path / "empty.xml", "empty")
    (tmp_path / "junk.bin").write_bytes(b"\x00\x01garbage")
    _expect(tmp_path / "junk.bin", "neither a binary SLFN")


@pytest.mark.parametrize("cut", [10, 17, 100, 1000, -5, -1])
def test_truncated_binary(tmp_path, model, cut):
    data = save_model(model, tmp_path / "m.slfn").read_bytes()
    (tmp_path / "t.slfn").write_bytes(data[:cut])
    _expect(tmp_path / "t.slfn", "truncated|checksum|bad magic")


def test_corrupted_binary(tmp_path, model):
    data = bytearray(save_model(model, tmp_path / "m.slfn").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tmp_path / "c.slfn").write_bytes(bytes(data))
    _expect(tmp_path / "c.slfn", "checksum")


def _binary_with_header(header: bytes, version: int = 1, payload: bytes = b"") -> bytes:
    body = MAGIC + struct.pack("<II", version, len(header)) + header + payload
    return body + struct.pack("<I", zlib.crc32(body))


def _split_binary(path) -> tuple[bytes, bytes]:
    """A binary model file's JSON header and array payload (without magic, sizes and CRC)."""
    data = path.read_bytes()
    hlen = struct.unpack_from("<I", data, 12)[0]
    return data[16:16 + hlen], data[16 + hlen:-4]


def test_binary_wrong_version_and_hostile_headers(tmp_path, model):
    header, payload = _split_binary(save_model(model, tmp_path / "m.slfn"))
    (tmp_path / "v.slfn").write_bytes(_binary_with_header(header, version=99, payload=payload))
    _expect(tmp_path / "v.slfn", "unsupported binary model version 99")
    (tmp_path / "j.slfn").write_bytes(_binary_with_header(b"{not json", payload=payload))
    _expect(tmp_path / "j.slfn", "malformed header")
    import json
    h = json.loads(header)
    h["inputs"] = 10 ** 9
    (tmp_path / "big.slfn").write_bytes(_binary_with_header(json.dumps(h).encode(), payload=payload))
    _expect(tmp_path / "big.slfn", "absurd sizes")
    h = json.loads(header)
    h["arrays"][1]["shape"] = [10 ** 8, 10 ** 4]  # claims 4 TB
    (tmp_path / "huge.slfn").write_bytes(_binary_with_header(json.dumps(h).encode(), payload=payload))
    _expect(tmp_path / "huge.slfn", "truncated: array sigmoid_weight")
    h = json.loads(header)
    h["arrays"][1]["dtype"] = "|O"
    (tmp_path / "obj.slfn").write_bytes(_binary_with_header(json.dumps(h).encode(), payload=payload))
    _expect(tmp_path / "obj.slfn", "malformed array table")


def test_binary_shape_mismatch_is_inconsistent(tmp_path, model):
    import json
    header, payload = _split_binary(save_model(model, tmp_path / "m.slfn"))
    h = json.loads(header)
    # swap the declared shape of output_weight (k, p) -> (p, k): same bytes, wrong shape
    for a in h["arrays"]:
        if a["name"] == "output_weight":
            a["shape"] = a["shape"][::-1]
    (tmp_path / "s.slfn").write_bytes(_binary_with_header(json.dumps(h).encode(), payload=payload))
    _expect(tmp_path / "s.slfn", "inconsistent model: SLFN array output_weight")


def test_binary_nan_parameters_rejected(tmp_path, model):
    import json
    header, payload = _split_binary(save_model(model, tmp_path / "m.slfn"))
    h = json.loads(header)
    payload = bytearray(payload)
    off = 0
    for a in h["arrays"]:
        nbytes = int(np.prod(a["shape"])) * np.dtype(a["dtype"]).itemsize
        if a["name"] == "output_weight":
            payload[off:off + 4] = np.float32(np.nan).tobytes()
        off += nbytes
    (tmp_path / "n.slfn").write_bytes(_binary_with_header(json.dumps(h).encode(), payload=bytes(payload)))
    _expect(tmp_path / "n.slfn", "NaN or inf")


def test_xml_malformed_truncated_wrong_version(tmp_path, model):
    text = save_model(model, tmp_path / "m.xml").read_text()
    (tmp_path / "t.xml").write_text(text[: len(text) // 2])
    _expect(tmp_path / "t.xml", "malformed XML")
    (tmp_path / "v.xml").write_text(text.replace('version="1"', 'version="7"', 1))
    _expect(tmp_path / "v.xml", "unsupported XML model version 7")
    (tmp_path / "r.xml").write_text("<?xml version='1.0'?><network/>")
    _expect(tmp_path / "r.xml", "not an SLFN model")
    (tmp_path / "k.xml").write_text(text.replace('kernels="', 'kernels="9', 1))
    _expect(tmp_path / "k.xml", "declared")
    bad_num = text.replace("<sigmoid bias=\"", "<sigmoid bias=\"abc", 1)
    (tmp_path / "n.xml").write_text(bad_num)
    _expect(tmp_path / "n.xml", "malformed model")
    short = text.replace('weights="', 'weights="1 ', 1)
    (tmp_path / "w.xml").write_text(short)
    _expect(tmp_path / "w.xml", "expected 4")
    (tmp_path / "i.xml").write_text(text.replace('inputs="4"', 'inputs="100000"', 1))
    _expect(tmp_path / "i.xml", "absurd sizes")


def test_xml_entity_expansion_and_external_entities(tmp_path):
    laughs = ('<?xml version="1.0"?>\n<!DOCTYPE slfn [<!ENTITY a "aaaaaaaaaa">'
              + "".join(f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(8))
              + ']>\n<slfn format="elm_footstep.slfn" version="1">&i;</slfn>')
    (tmp_path / "lol.xml").write_text(laughs)
    _expect(tmp_path / "lol.xml", "forbidden XML construct")
    xxe = ('<?xml version="1.0"?>\n<!DOCTYPE slfn [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
           '<slfn format="elm_footstep.slfn" version="1">&x;</slfn>')
    (tmp_path / "xxe.xml").write_text(xxe)
    _expect(tmp_path / "xxe.xml", "forbidden XML construct")


def test_absurd_file_size(tmp_path, monkeypatch):
    import elm_footstep.opelm.modelfile as mf
    monkeypatch.setattr(mf, "MAX_FILE_BYTES", 1000)
    (tmp_path / "big.xml").write_bytes(b"<" + b" " * 2000)
    _expect(tmp_path / "big.xml", "larger than the 1000-byte limit")
