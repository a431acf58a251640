"""The ``--robot`` option every command takes: a shipped robot's name (``config/robots/<name>/``) or a
robot folder's path (:mod:`sim_bridge.robots`); the default is StarlETH, the paper's robot."""
from __future__ import annotations

import argparse

from sim_bridge import SimConfig
from sim_bridge.robots import DEFAULT_ROBOT, RobotSpecError, load_robot_spec, shipped_robots


def add_robot_argument(parser: argparse.ArgumentParser) -> None:
    """``--robot NAME|FOLDER`` (default StarlETH)."""
    parser.add_argument("--robot", default=DEFAULT_ROBOT,
                        help=f"the robot: a shipped one ({', '.join(shipped_robots())}) or the path of a robot "
                             f"folder (an MJCF scene and robot.yaml; default {DEFAULT_ROBOT})")


def robot_sim_config(robot: str | None) -> SimConfig:
    """The SimConfig of ``robot`` (:func:`sim_bridge.config.sim_config_for`); RobotSpecError (a
    ValueError naming the file and the key) for a robot folder that cannot be used."""
    from sim_bridge.config import sim_config_for

    return sim_config_for(load_robot_spec(robot))


__all__ = ["RobotSpecError", "add_robot_argument", "robot_sim_config"]
