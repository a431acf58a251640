"""Hostile model files (issue 19): every failure is a ModelFileError naming the file; nothing
recurses without bound, and the XML parser's work is bounded, not only the file size."""
from __future__ import annotations

import json
import struct
import time
import zlib

import numpy as np
import pytest

from elm_footstep.opelm import SLFN, KernelSet, ModelFileError, load_model, save_model
from elm_footstep.opelm.modelfile import FORMAT_VERSION, MAGIC, MAX_XML_TOKEN_BYTES


def _model(dtype="float32", d=3, p=2) -> SLFN:
    rng = np.random.default_rng(0)
    ks = KernelSet(linear_index=np.array([0, 2]),
                   sigmoid_weight=rng.normal(size=(4, d)).astype(dtype), sigmoid_bias=rng.normal(size=4).astype(dtype),
                   gaussian_centre=rng.normal(size=(2, d)).astype(dtype), gaussian_width=np.ones(2, dtype))
    return SLFN(kernels=ks, output_weight=rng.normal(size=(8, p)).astype(dtype), output_bias=np.zeros(p, dtype),
                input_mean=np.zeros(d, dtype), input_scale=np.ones(d, dtype),
                output_mean=np.zeros(p, dtype), output_scale=np.ones(p, dtype))


def _binary(path, header: bytes) -> None:
    body = MAGIC + struct.pack("<II", FORMAT_VERSION, len(header)) + header
    path.write_bytes(body + struct.pack("<I", zlib.crc32(body)))


def test_deeply_nested_binary_header(tmp_path):
    path = tmp_path / "m.slfn"
    _binary(path, b"[" * 100_000 + b"]" * 100_000)
    with pytest.raises(ModelFileError, match="m.slfn.*malformed header"):
        load_model(path)
    # nested but within the JSON parser's reach: a card value that is no string is still refused cleanly
    header = json.loads(json.dumps({"format": "elm_footstep.slfn"}))
    _binary(path, json.dumps(header).encode()[:-1] + b', "card": ' + b"[" * 5000 + b"]" * 5000 + b"}")
    with pytest.raises(ModelFileError, match="m.slfn"):
        load_model(path)


def test_xml_declaring_an_unknown_encoding(tmp_path):
    path = tmp_path / "m.xml"
    save_model(_model(), path)
    text = path.read_text().replace('encoding="UTF-8"', 'encoding="x-no-such-codec"')
    path.write_text(text)
    with pytest.raises(ModelFileError, match="m.xml.*malformed XML"):
        load_model(path)


@pytest.mark.parametrize("value", ["1e-45", "1e-39", "1e38"])
def test_subnormal_or_huge_scale_is_refused(tmp_path, value):
    """A float32 scale of 1e-45 (subnormal) passed validation and made every prediction inf/NaN."""
    path = tmp_path / "m.xml"
    save_model(_model(), path)
    text = path.read_text()
    first = text.index('scale="1"')
    path.write_text(text[:first] + f'scale="{value}"' + text[first + len('scale="1"'):])
    with pytest.raises(ModelFileError, match="m.xml.*input_scale must be normal"):
        load_model(path)
    m = _model()
    with pytest.raises(ValueError, match="normal"):
        SLFN(kernels=m.kernels, output_weight=m.output_weight, output_bias=m.output_bias, input_mean=m.input_mean,
             input_scale=np.array([float(value), 1, 1], np.float32), output_mean=m.output_mean,
             output_scale=m.output_scale)


def test_subnormal_gaussian_width_is_refused(tmp_path):
    path = tmp_path / "m.xml"
    save_model(_model(), path)
    path.write_text(path.read_text().replace('<gaussian width="1"', '<gaussian width="1e-44"', 1))
    with pytest.raises(ModelFileError, match="m.xml.*Gaussian widths"):
        load_model(path)


@pytest.mark.parametrize("suffix", [".xml", ".slfn"])
def test_model_whose_outputs_overflow_is_refused(tmp_path, suffix):
    """Every number finite and in range, yet the outputs overflow float32 at the input means."""
    m = _model()
    m.output_weight[:] = 3e38
    m.output_scale[:] = 1e3
    path = tmp_path / f"m{suffix}"
    save_model(m, path)
    with pytest.raises(ModelFileError, match=f"m{suffix}.*not finite"):
        load_model(path)


def test_sound_model_still_loads(tmp_path):
    for suffix in (".xml", ".slfn"):
        back = load_model(save_model(_model(), tmp_path / f"m{suffix}"))
        assert np.isfinite(back.predict(np.zeros((1, 3)))).all()


@pytest.mark.parametrize("where", ["attribute", "text"])
def test_huge_xml_token_is_refused_before_parsing(tmp_path, where):
    """expat's work on one huge token is superlinear (50 MB: >= 34 s): refused fast, by a scan."""
    path = tmp_path / "m.xml"
    save_model(_model(), path)
    text = path.read_text()
    blob = "1 " * MAX_XML_TOKEN_BYTES  # 2 MiB without a delimiter
    if where == "attribute":
        text = text.replace('scale="1"', f'scale="{blob}"', 1)
    else:
        text = text.replace("<card>", f"<card><entry key='k'>{blob}</entry>", 1)
    path.write_text(text)
    start = time.monotonic()
    with pytest.raises(ModelFileError, match="m.xml.*more than"):
        load_model(path)
    assert time.monotonic() - start < 2.0


def test_long_number_list_is_refused_before_splitting(tmp_path):
    path = tmp_path / "m.xml"
    save_model(_model(), path)
    text = path.read_text().replace('scale="1"', f'scale="{"1 " * 100_000}"', 1)  # 200 kB: under the token cap
    path.write_text(text)
    with pytest.raises(ModelFileError, match="m.xml.*characters, too many for 1 numbers"):
        load_model(path)
