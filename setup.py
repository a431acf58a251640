"""ament_python package `elm_footstep`: holds the Python packages `elm_footstep` and `sim_bridge`.

Works both under `colcon build` (executables in lib/elm_footstep, as `ros2 run` expects) and under
`pip install .` (the same executables on PATH, the ament index marker under the environment prefix).
Versions are pinned in constraints.txt, not here.
"""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "elm_footstep"

# Every executable the package offers: `ros2 run elm_footstep <name>` or `<name>` on PATH.
CONSOLE_SCRIPTS = [
    "elm-footstep = elm_footstep.cli:main",
    "record = elm_footstep.nodes.entry:record",
    "replay = elm_footstep.nodes.entry:replay",
    "teleop = elm_footstep.nodes.teleop:main",
    "sim_bridge = elm_footstep.nodes.entry:sim_bridge",
    "policy = elm_footstep.nodes.policy:main",
    "trainer = elm_footstep.nodes.trainer:main",
    "viewer = elm_footstep.nodes.entry:viewer",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["elm_footstep", "elm_footstep.*", "sim_bridge", "sim_bridge.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/models", glob("config/models/*")),
        *((f"share/{PACKAGE}/{folder}", glob(f"{folder}/*")) for folder in sorted(glob("config/robots/*"))),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy",
        "scipy",
        # 3.16: a keyframe shorter than nq is completed with qpos0 (changelog 3.16.0, item 25); the
        # robot's "stand" key (19 qpos) in config/robots/*/scene_ball.xml (26) relies on it
        "mujoco>=3.16",
        "mcap",
        "mcap-ros2-support",
        "PyYAML",
        "defusedxml",
        "threadpoolctl",
        "quadprog",
        "cma",
        "numba",  # the rollout engine's compiled controller (sim_bridge.engine_kernels)
        "dask",
        "distributed",
        "matplotlib",
        "imageio",
        "imageio-ffmpeg",
        # ROS 2 Jazzy from PyPI wheels (a full ROS 2 install provides these itself)
        "ros-jazzy-rclpy",
        "ros-jazzy-common-interfaces",
        "ros-jazzy-rmw-fastrtps-cpp",
        "ros-ament-index-python",
        "ros-rosidl-adapter",  # the .msg parser of elm_footstep.bags.cdr (rclpy's wheels bring it too)
    ],
    extras_require={
        # the viewer node's Foxglove WebSocket server
        "viewer": ["foxglove-sdk"],
        # foxglove-sdk for the viewer's test, websockets as its client, yourdfpy to load the URDF
        "test": ["pytest", "hypothesis", "scikit-learn", "rosbags", "colcon-common-extensions", "setuptools",
                 "foxglove-sdk", "websockets", "yourdfpy"],
        "bench": ["hpelm", "osqp"],
    },
    zip_safe=True,
    maintainer="elm_footstep maintainers",
    maintainer_email="maintainers@elm-footstep.dev",
    description="Learned (OP-ELM) foothold control for the StarlETH quadruped, as ROS 2 nodes.",
    license="BSD-3-Clause",
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
