"""record / replay / teleop as programs: --help before rclpy, the shipped config files load, and a
malformed params file fails at start-up with a message naming the file and the parameter."""
from __future__ import annotations

import subprocess
import sys
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from elm_footstep.bench.fuzz_targets import DEADLINE, check_params_document, node_specs, params_documents
from elm_footstep.nodes import record, replay, teleop
from elm_footstep.nodes.common import StartupError, check_params_files
from ros_testing import REPO

SPECS = {"record": record.SPEC, "replay": replay.SPEC, "teleop": teleop.SPEC}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_help_is_quick_and_lists_parameters(name):
    code = (
        "import sys\n"
        f"from elm_footstep.nodes import {name}\n"
        f"rc = {name}.main(['{name}', '--help'])\n"
        "assert 'rclpy' not in sys.modules, 'rclpy imported for --help'\n"
        "sys.exit(rc)\n"
    )
    t0 = time.monotonic()
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=REPO)
    elapsed = time.monotonic() - t0
    assert result.returncode == 0, result.stderr
    for param in SPECS[name].params:
        assert param.name in result.stdout and param.description in result.stdout
    assert "use_sim_time" in result.stdout and f"usage: {name}" in result.stdout
    assert elapsed < 10


def test_unexpected_arguments_are_refused(capsys):
    assert replay.main(["replay", "--rate", "2"]) == 2
    assert "--ros-args -p NAME:=VALUE" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(SPECS))
def test_shipped_config_files_load(name):
    path = REPO / "config" / f"{name}.yaml"
    check_params_files(SPECS[name], ["--ros-args", "--params-file", str(path)])


BAD = {
    "not_mapping": ("- a\n- b\n", "must map node names"),
    "no_ros_parameters": ("/**:\n  rate: 1.0\n", "no 'ros__parameters'"),
    "unknown_param": ("/**:\n  ros__parameters:\n    speed: 1.0\n", "has no parameter 'speed'"),
    "wrong_type": ("/**:\n  ros__parameters:\n    rate: 2\n", "'rate' must be a double"),
    "wrong_list": ("/**:\n  ros__parameters:\n    topics: /a\n", "'topics' must be a list of string"),
    "bad_yaml": ("/**:\n  ros__parameters:\n    rate: [1.0\n", "not valid YAML"),
    "extra_key": ("/**:\n  ros__parameters: {}\n  other: 1\n", "unexpected keys"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_params_file_is_named(tmp_path, case):
    text, message = BAD[case]
    path = tmp_path / f"{case}.yaml"
    path.write_text(text)
    with pytest.raises(StartupError, match=message) as info:
        check_params_files(replay.SPEC, ["--ros-args", "--params-file", str(path)])
    assert str(path) in str(info.value)


def test_sections_for_other_nodes_are_ignored(tmp_path):
    path = tmp_path / "mixed.yaml"
    path.write_text("policy:\n  ros__parameters:\n    model: m.xml\n"
                    "replay:\n  ros__parameters:\n    rate: 0.5\n    use_sim_time: true\n")
    check_params_files(replay.SPEC, ["--ros-args", "--params-file", str(path)])
    with pytest.raises(StartupError, match="has no parameter 'rate'"):  # a node renamed to replay reads that section
        check_params_files(record.SPEC, ["--ros-args", "-r", "__node:=replay", "--params-file", str(path)])
    with pytest.raises(StartupError, match="does not exist"):
        check_params_files(replay.SPEC, ["--ros-args", "--params-file", str(tmp_path / "nope.yaml")])


def test_malformed_params_file_fails_the_process(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("/**:\n  ros__parameters:\n    speed: fast\n")
    result = subprocess.run([sys.executable, "-m", "elm_footstep.nodes.teleop", "--ros-args", "--params-file", str(path)],
                            capture_output=True, text=True, timeout=60, cwd=REPO)
    assert result.returncode == 2
    assert f"params file {path}: parameter 'speed' must be a double" in result.stderr


@pytest.mark.parametrize("node", sorted(node_specs()))
def test_fuzzed_params_files_fail_only_with_startup_errors(tmp_path, node):
    """Every node's params-file check, fuzzed: only a StartupError naming the file (fuzz_targets)."""
    spec = node_specs()[node]

    @settings(max_examples=60, deadline=DEADLINE, database=None, suppress_health_check=[HealthCheck.too_slow])
    @given(doc=params_documents(spec), raw=st.binary(max_size=40), use_raw=st.booleans())
    def check(doc, raw, use_raw):
        check_params_document(spec, tmp_path / "fuzz.yaml", doc, raw, use_raw)

    check()
