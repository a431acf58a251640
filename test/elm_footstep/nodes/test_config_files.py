"""The shipped parameter files load into their nodes; the launch file names real executables and files."""
from __future__ import annotations

import ast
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


def test_launch_file_refers_to_real_executables_and_config():
    text = (REPO / "launch" / "starleth.launch.py").read_text()
    tree = ast.parse(text)  # valid Python
    setup = (REPO / "setup.py").read_text()
    executables = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == "executable"}
    assert executables == {"sim_bridge", "policy"}
    for exe in executables:
        assert f'"{exe} = ' in setup
    for name in ("sim_bridge.yaml", "policy.yaml"):
        assert name in text and (REPO / "config" / name).is_file()
