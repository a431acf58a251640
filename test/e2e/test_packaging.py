"""Both install routes: `colcon build` (the `ros2 run` lookup) and `pip install .` (PATH + ament index)."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path
from xml.etree import ElementTree

import pytest

from repo_paths import REPO

PKG = "elm_footstep"
IGNORE = shutil.ignore_patterns(".git", ".venv", "build", "install", "log", "out", "runs", "*.egg-info",
                                "__pycache__", ".pytest_cache", ".hypothesis")


def console_scripts() -> list[str]:
    """Executable names from setup.py's CONSOLE_SCRIPTS (parsed, not executed)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "CONSOLE_SCRIPTS" for t in node.targets):
            return [ast.literal_eval(e).split("=")[0].strip() for e in node.value.elts]
    raise AssertionError("setup.py has no CONSOLE_SCRIPTS list")


def bin_dir() -> Path:
    return Path(sys.executable).parent


def clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env.update(extra)
    return env


def test_package_xml_is_format3_ament_python_with_the_exec_depends():
    root = ElementTree.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.find("export/build_type").text == "ament_python"
    deps = {e.text for e in root.findall("exec_depend")}
    for dep in ("rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "visualization_msgs", "rosgraph_msgs"):
        assert dep in deps
    assert (REPO / "resource" / PKG).is_file()


def test_console_scripts_exist():
    names = console_scripts()
    assert "elm-footstep" in names
    assert len(names) == len(set(names))


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    colcon = bin_dir() / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in this environment (pip install colcon-common-extensions)")
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / PKG
    shutil.copytree(REPO, src, ignore=IGNORE)
    listed = subprocess.run([str(colcon), "list", "--base-paths", str(ws / "src")], cwd=ws,
                            capture_output=True, text=True, timeout=120)
    assert listed.returncode == 0, listed.stderr
    assert f"{PKG}\t" in listed.stdout and "(ros.ament_python)" in listed.stdout, listed.stdout
    build = subprocess.run([str(colcon), "build", "--base-paths", str(ws / "src")], cwd=ws,
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws / "install" / PKG


def test_colcon_build_gives_the_ros2_run_layout(colcon_install, tmp_path):
    prefix = colcon_install
    site = prefix / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG).is_file()
    assert (prefix / "share" / PKG / "package.xml").is_file()
    assert any((prefix / "share" / PKG / "config").glob("*.yaml")), "config files are installed"
    env = clean_env(AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    # exactly what `ros2 run elm_footstep <exe>` does: get_package_prefix + lib/<pkg>/<exe>, executable bit
    lookup = (
        "import os, sys\n"
        "from ament_index_python.packages import get_package_prefix\n"
        f"prefix = get_package_prefix('{PKG}')\n"
        "for exe in sys.argv[1:]:\n"
        f"    path = os.path.join(prefix, 'lib', '{PKG}', exe)\n"
        "    assert os.path.isfile(path) and os.access(path, os.X_OK), path\n"
        "    print(path)\n"
    )
    names = console_scripts()
    found = subprocess.run([sys.executable, "-c", lookup, *names], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    paths = found.stdout.split()
    assert len(paths) == len(names)
    for path in paths:
        run = subprocess.run([path, "--help"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, f"{path} --help failed:\n{run.stderr}"
        assert "usage" in run.stdout.lower(), run.stdout
    # and the installed copy is what runs (not the source tree)
    where = subprocess.run([sys.executable, "-c", f"import {PKG}; print({PKG}.__file__)"], cwd=tmp_path, env=env,
                           capture_output=True, text=True, timeout=60)
    assert str(prefix) in where.stdout


def test_pip_install_puts_executables_on_path_and_in_the_ament_index(tmp_path):
    prefix = tmp_path / "prefix"
    build_src = tmp_path / "src"
    shutil.copytree(REPO, build_src, ignore=IGNORE)
    # --ignore-installed: without it pip uninstalls the copy of the environment running the tests first
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--ignore-installed", "--no-deps",
                          "--no-build-isolation", "-q", "--prefix", str(prefix), str(build_src)],
                         capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stderr
    site = Path(sysconfig.get_path("purelib", vars={"base": str(prefix), "platbase": str(prefix)}))
    env = clean_env(PATH=f"{prefix / 'bin'}{os.pathsep}{os.environ['PATH']}", PYTHONPATH=str(site),
                    AMENT_PREFIX_PATH=str(prefix))
    for exe in console_scripts():
        path = shutil.which(exe, path=env["PATH"])
        assert path and Path(path).parent == prefix / "bin", f"{exe} not on PATH after pip install"
        run = subprocess.run([exe, "--help"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, f"{exe} --help failed:\n{run.stderr}"
    seen = subprocess.run([sys.executable, "-c",
                           "from ament_index_python.packages import get_package_prefix, get_package_share_directory;"
                           f"print(get_package_prefix('{PKG}')); print(get_package_share_directory('{PKG}'))"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert seen.returncode == 0, seen.stderr
    assert seen.stdout.split()[0] == str(prefix)
    assert (Path(seen.stdout.split()[1]) / "package.xml").is_file()
    # the installed code finds its own share files whatever AMENT_PREFIX_PATH holds (a venv's activation
    # does not set it; a sourced ROS may name another prefix)
    for ament in (None, str(tmp_path / "other_prefix")):
        found_env = {k: v for k, v in env.items() if k != "AMENT_PREFIX_PATH"}
        if ament:
            found_env["AMENT_PREFIX_PATH"] = ament
        found = subprocess.run([sys.executable, "-c", "from sim_bridge.share import share_file;"
                                "print(share_file('config/trainer.yaml'))"],
                               cwd=tmp_path, env=found_env, capture_output=True, text=True, timeout=60)
        assert found.stdout.strip() == str(prefix / "share" / PKG / "config" / "trainer.yaml"), found.stdout + found.stderr


def test_cli_help_lists_the_subcommands():
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "--help"], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    assert "bench" in run.stdout and "fit-demo" in run.stdout and "demo" in run.stdout
    assert "UNAVAILABLE" not in run.stdout, run.stdout
    bench = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "bench", "--help"], cwd=REPO,
                           capture_output=True, text=True, timeout=60)
    assert "opelm" in bench.stdout and "eval" in bench.stdout
    assert "UNAVAILABLE" not in bench.stdout, bench.stdout
