"""package.xml names everything the package imports: every ROS package as an ``exec_depend``, every
Python library by its rosdep key where one exists, or in package.xml's comment of those without.

The imports are walked with ``ast`` over the installed sources (elm_footstep/, sim_bridge/, launch/);
a module missing from both tables below fails the test until it is classified (a new dependency then
gets its package.xml entry, or its line in the comment, in the same change).
"""
from __future__ import annotations

import ast
import re
import sys
from xml.etree import ElementTree

from repo_paths import REPO

SOURCES = ("elm_footstep", "sim_bridge", "launch")
FIRST_PARTY = {"elm_footstep", "sim_bridge"}

#: imported module -> its package.xml key (ROS packages by name; Python libraries by rosdep key, as in
#: ros/rosdistro rosdep/python.yaml)
KEYS = {
    "rclpy": "rclpy", "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "builtin_interfaces",
    "std_msgs": "std_msgs", "geometry_msgs": "geometry_msgs", "sensor_msgs": "sensor_msgs", "nav_msgs": "nav_msgs",
    "visualization_msgs": "visualization_msgs", "diagnostic_msgs": "diagnostic_msgs",
    "rosgraph_msgs": "rosgraph_msgs", "tf2_msgs": "tf2_msgs", "ament_index_python": "ament_index_python",
    "rosidl_adapter": "rosidl_adapter", "launch": "launch", "launch_ros": "launch_ros",
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "defusedxml": "python3-defusedxml",
    "matplotlib": "python3-matplotlib", "imageio": "python3-imageio", "numba": "python3-numba",
}

#: imported module -> its PyPI name, for the libraries rosdep has no key for (installed from PyPI
#: with constraints.txt: docs/ros_install.md); package.xml's comment names each
NO_KEY = {
    "mujoco": "mujoco", "mcap": "mcap", "mcap_ros2": "mcap-ros2-support", "cma": "cma", "dask": "dask",
    "distributed": "distributed", "quadprog": "quadprog", "threadpoolctl": "threadpoolctl",
    "zstandard": "zstandard", "lz4": "lz4", "foxglove": "foxglove-sdk",
}

#: imported only by benchmarks and fuzz targets (the bench and test extras), not by the nodes
BENCH_ONLY = {"hypothesis", "hpelm", "osqp", "clarabel"}


def imported_modules() -> dict[str, set[str]]:
    """Top-level module -> the source files importing it (absolute imports only)."""
    out: dict[str, set[str]] = {}
    for root in SOURCES:
        for path in sorted((REPO / root).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    out.setdefault(name.split(".")[0], set()).add(str(path.relative_to(REPO)))
    return {m: files for m, files in out.items() if m not in sys.stdlib_module_names and m not in FIRST_PARTY}


def package_xml() -> tuple[set[str], str]:
    text = (REPO / "package.xml").read_text(encoding="utf-8")
    root = ElementTree.fromstring(text)
    return {e.text.strip() for e in root.findall("exec_depend")}, text


def test_every_import_is_classified():
    known = set(KEYS) | set(NO_KEY) | BENCH_ONLY
    unknown = {m: sorted(f) for m, f in imported_modules().items() if m not in known}
    assert not unknown, f"imports with no package.xml key and no entry in NO_KEY: {unknown}"


def test_every_imported_ros_package_and_keyed_library_is_an_exec_depend():
    deps, _ = package_xml()
    imports = imported_modules()
    missing = {KEYS[m]: sorted(f)[:2] for m in imports if m in KEYS and KEYS[m] not in deps}
    assert not missing, f"package.xml lacks exec_depend(s) for these imports: {missing}"


def test_no_exec_depend_is_stale_and_the_keyless_ones_are_named():
    deps, text = package_xml()
    imports = imported_modules()
    used = {KEYS[m] for m in imports if m in KEYS}
    assert deps <= used, f"exec_depends nothing imports: {sorted(deps - used)}"
    comments = " ".join(re.findall(r"<!--(.*?)-->", text, flags=re.S))
    unnamed = sorted(NO_KEY[m] for m in imports if m in NO_KEY and not re.search(rf"\b{re.escape(NO_KEY[m])}\b", comments))
    assert not unnamed, f"package.xml's comment does not name these PyPI-only dependencies: {unnamed}"
