"""Hostile bags and schemas (issue 19): every failure is a BagError naming the file (and, for damage,
the byte offset); nothing hangs, allocates without bound or loops without bound."""
from __future__ import annotations

import struct

import pytest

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
