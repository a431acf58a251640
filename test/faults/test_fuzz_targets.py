"""Bad input, fuzzed with hypothesis: the model loaders (XML and binary), the bag reader, the message
→ feature map and path parameters, and generated CDR schemas (through the bag writer and reader), bag
metadata documents and message stamps (through the policy node's state path) fail only with their
typed errors, never hang (a deadline per input), and whatever they accept is usable. The targets are elm_footstep.bench.fuzz_targets (the
same ones `elm-footstep bench faults` counts); node parameter files are fuzzed per node in
elm_footstep/nodes/test_common.py and bag damage in detail in elm_footstep/bags/test_reader.py."""
from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings

from elm_footstep.bench.fuzz_targets import DEADLINE, TARGETS
from elm_footstep.opelm import ModelFileError, load_model
from repo_paths import REPO


@pytest.mark.parametrize("name", [n for n in TARGETS if n != "parameter files"])
def test_fuzzed_input_gives_only_typed_errors(name):
    target = TARGETS[name]

    @settings(max_examples=150, deadline=DEADLINE, database=None, suppress_health_check=[HealthCheck.too_slow])
    @given(target.strategy())
    def check(case):
        assert target.check(case) in ("accepted", "refused")

    check()


@pytest.mark.parametrize("doctype", [
    '<!DOCTYPE slfn SYSTEM "http://127.0.0.1:9/slfn.dtd">',  # external DTD: never fetched
    '<!DOCTYPE slfn [<!ENTITY % p SYSTEM "file:///etc/passwd"> %p;]>',  # parameter entity
    '<!DOCTYPE slfn [<!ENTITY a "x"><!ENTITY b "&a;&a;">]>',  # internal entities, even harmless ones
])
def test_xml_loader_refuses_dtds_and_entities(tmp_path, doctype):
    path = tmp_path / "m.xml"
    path.write_text(f'<?xml version="1.0"?>\n{doctype}\n<slfn format="elm_footstep.slfn" version="1"/>')
    with pytest.raises(ModelFileError, match=str(path)):
        load_model(path)


def test_model_files_are_data_never_code():
    """No pickle (or other code-executing deserialiser) anywhere in the packages. (The CDR codec and
    the QP's unrolled loops exec source generated from identifiers they check, never file content.)"""
    banned = re.compile(r"\bimport (c?pickle|marshal|shelve|dill)\b|\bpickle\.[a-z]|allow_pickle\s*=\s*True|"
                        r"yaml\.load\(|yaml\.unsafe_load|joblib\.load|torch\.load|\beval\(")
    hits = [f"{p.relative_to(REPO)}:{i}: {line.strip()}"
            for pkg in ("elm_footstep", "sim_bridge") for p in sorted((REPO / pkg).rglob("*.py"))
            for i, line in enumerate(p.read_text().splitlines(), 1) if banned.search(line)]
    assert hits == []


def test_hostile_schema_names_never_reach_generated_code():
    from elm_footstep.bags.cdr import Codec, CodecError

    with pytest.raises(CodecError):
        Codec("x_msgs/msg/T", "int32 a\nint32 __import__('os').system('true')\n")
