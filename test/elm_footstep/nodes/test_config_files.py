"""The shipped parameter files load into their nodes; the launch file names real executables and files."""
from __future__ import annotations

import ast
import os
import subprocess
import sys

import pytest

from ros_testing import ros_env, unique_domain_id
from repo_paths import REPO


@pytest.mark.parametrize("module, params", [("elm_footstep.nodes.sim", "sim_bridge.yaml"),
                                            ("elm_footstep.nodes.policy", "policy.yaml")])
def test_params_file_loads_and_node_starts(tmp_path, module, params):
    extra = ["-p", "duration_s:=0.5"] if module.endswith("sim") else []
    cmd = [sys.executable, "-m", module, "--ros-args", "--params-file", str(REPO / "config" / params), *extra]
    env = ros_env(unique_domain_id(), tmp_path)
    proc = subprocess.Popen(cmd, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=6 if module.endswith("policy") else 40)
    except subprocess.TimeoutExpired:
        proc.send_signal(2)
        out, _ = proc.communicate(timeout=20)
    assert "Traceback" not in out and "parameter" not in out.lower().split("foothold policy")[0], out
    assert ("StarlETH simulation running" in out) if module.endswith("sim") else ("foothold policy:" in out), out


def test_sim_bridge_takes_the_controller_parameter_files(tmp_path):
    cmd = [sys.executable, "-m", "elm_footstep.nodes.sim", "--ros-args", "-p", "duration_s:=0.25",
           "-p", f"sim_config:={REPO / 'config' / 'sim.yaml'}", "-p", f"cost_config:={REPO / 'config' / 'cost.yaml'}"]
    run = subprocess.run(cmd, env=ros_env(unique_domain_id(), tmp_path), cwd=tmp_path, capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    bad = tmp_path / "sim.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    controller:\n      no_such_gain: 3\n")
    run = subprocess.run(cmd[:-4] + ["-p", f"sim_config:={bad}"], env=ros_env(unique_domain_id(), tmp_path),
                         cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert run.returncode != 0 and "cannot load the simulation parameters" in run.stderr, run.stderr


LAUNCH_ARGUMENTS = {"robot", "use_sim_time", "cmd_vel_stamped", "model", "teleop", "record", "bag", "viewer", "sim_params",
                    "policy_params"}
LAUNCHED = {"sim_bridge": "elm_footstep.nodes.sim", "policy": "elm_footstep.nodes.policy",
            "teleop": "elm_footstep.nodes.teleop", "record": "elm_footstep.nodes.record",
            "viewer": "elm_footstep.nodes.viewer"}
OPTIONAL = {"teleop", "record", "viewer"}


def test_launch_file_refers_to_real_executables_and_config():
    text = (REPO / "launch" / "starleth.launch.py").read_text()
    tree = ast.parse(text)  # valid Python
    setup = (REPO / "setup.py").read_text()
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)]
    executables = {kw.value.value for node in calls for kw in node.keywords if kw.arg == "executable"}
    assert executables == set(LAUNCHED)
    for exe in executables:
        assert f'"{exe} = ' in setup
    declared = {node.args[0].value for node in calls if getattr(node.func, "id", "") == "DeclareLaunchArgument"}
    assert declared == LAUNCH_ARGUMENTS
    for name in ("sim_bridge.yaml", "policy.yaml"):
        assert name in text and (REPO / "config" / name).is_file()


def _launched(arguments: dict[str, str]) -> dict[str, tuple[bool, list[str]]]:
    """executable -> (started?, its --ros-args), as launch_ros expands them for ``arguments``."""
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch.launch_description_sources import get_launch_description_from_python_launch_file
    from launch.substitutions import LocalSubstitution
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node

    description = get_launch_description_from_python_launch_file(str(REPO / "launch" / "starleth.launch.py"))
    assert {a.name for a in description.get_launch_arguments()} == LAUNCH_ARGUMENTS
    context = LaunchContext()
    context.launch_configurations.update(arguments)
    for action in description.entities:
        if isinstance(action, DeclareLaunchArgument):
            action.visit(context)  # the defaults of the arguments not given
    out = {}
    for action in description.entities:
        if isinstance(action, Node):
            action._perform_substitutions(context)  # what execute() does first: parameters -> params files
            # the executable (a lib/elm_footstep path) and the node name's local substitution need a real run
            args = [perform_substitutions(context, part) for part in action.cmd[1:]
                    if not any(isinstance(s, LocalSubstitution) for s in part)]
            started = action.condition is None or action.condition.evaluate(context)
            out[action.node_executable] = (started, args)
    return out


def _parameters(ros_args: list[str]) -> dict:
    """The parameters the node gets from its --params-file arguments, later files overriding."""
    import yaml

    merged: dict = {}
    for i, arg in enumerate(ros_args):
        if arg == "--params-file":
            for section in yaml.safe_load(open(ros_args[i + 1])).values():
                merged.update(section["ros__parameters"])
    return merged


@pytest.mark.parametrize("arguments", [{}, {"use_sim_time": "false", "cmd_vel_stamped": "true", "model": "ip",
                                            "teleop": "true", "record": "true", "bag": "/tmp/b", "viewer": "true"}],
                         ids=["defaults", "all-set"])
def test_launch_file_loads_and_gives_every_node_the_same_arguments(monkeypatch, arguments):
    """Loaded with launch_ros (full ROS installs: not on PyPI): every node gets use_sim_time, the one
    cmd_vel_stamped reaches the sim bridge, the policy and the teleop, and each node's expanded
    parameter files pass that node's own params-file check."""
    pytest.importorskip("launch_ros.actions")
    import importlib

    from elm_footstep.nodes.common import check_params_files

    # the installed share/elm_footstep: a sourced ROS workspace's, or the venv's (pip install .)
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join([*prefixes, sys.prefix]))
    launched = _launched(arguments)
    assert set(launched) == set(LAUNCHED)
    for exe, (started, ros_args) in launched.items():
        assert started == (exe not in OPTIONAL or arguments.get(exe) == "true"), exe
        params = _parameters(ros_args)
        assert params["use_sim_time"] is (arguments.get("use_sim_time", "true") == "true"), (exe, params)
        check_params_files(importlib.import_module(LAUNCHED[exe]).SPEC, ros_args)
    stamped = arguments.get("cmd_vel_stamped", "false") == "true"
    assert _parameters(launched["sim_bridge"][1])["cmd_vel_stamped"] is stamped
    assert _parameters(launched["policy"][1])["cmd_vel_stamped"] is stamped
    assert _parameters(launched["teleop"][1])["stamped"] is stamped
    assert _parameters(launched["policy"][1])["model"] == arguments.get("model", "")
    assert _parameters(launched["record"][1])["output"] == arguments.get("bag", "")
