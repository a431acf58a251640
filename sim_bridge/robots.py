"""A robot is a folder: an MJCF scene (menagerie-style: the robot's file, a scene around it, the scene
with the thrown ball) and one ``robot.yaml`` naming what the controller needs in it and tuning the
controller, the cost, the failure test and the push protocol for that robot.

Shipped robots live in ``config/robots/<name>/`` (``starleth``, the paper's robot and the default, and
``go1``); any other folder laid out the same way is a robot too (``--robot PATH`` / ``robot:=PATH``).
:func:`load_robot_spec` reads and checks a folder; :class:`sim_bridge.robot.Robot` resolves its names in
the loaded model. ``robot.yaml``'s keys (every one checked, unknown keys are an error):

``name``, ``title``
    the robot's name (the URDF's, the model cards') and how logs and figures write it (default: ``name``).
``scene``, ``scene_with_ball``
    the MJCF files, relative to the folder: the robot on a flat floor at z = 0, and that scene plus a
    free body ``ball`` (parked high up; the thrown-ball disturbance).
``legs``
    the four legs' names in the order every array, message and log uses (the robot's own names and
    order: LF, RF, LH, RH on StarlETH; FR, FL, RR, RL on Go1). Which legs are left/right and fore/hind
    is read from the model (the sign of each hip's y and x in the base frame), not from the names.
``knees``
    per leg, ``backward`` (the knee joint angle stays <= 0, the knee behind the foot) or ``forward``.
``names``
    the MJCF's names, ``{leg}`` standing for each leg's name: ``joints`` (three: abduction about x, hip
    flexion and knee about y, at their bodies' origins), ``hip_body`` / ``thigh_body`` / ``shank_body``
    (the bodies of those joints), ``foot`` (a sphere geom and a site at its centre), ``foot_touch``
    (a touch sensor on that site), ``base_body``, ``root_joint`` (free), ``torso_geom``,
    ``torso_touch`` (a touch sensor on the torso's shell: ground contact there is a fall),
    ``stand_keyframe``.
``sim``, ``cost``, ``actuators``
    overrides of the simulation's parameter files for this robot: ``sim`` has ``config/sim.yaml``'s
    ``controller`` / ``failure`` maps (partial: what is not named keeps its default), ``cost`` the cost
    weights of ``config/cost.yaml``, ``actuators`` the actuator model's parameters.
``protocol``
    overrides of the push protocol (``elm_footstep.protocol.ProtocolParameters``: the impulse ranges
    scaled to the robot's mass, the command ranges); ``sim_bridge`` keeps them for the protocol's code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

DEFAULT_ROBOT = "starleth"
ROBOT_FILE = "robot.yaml"
KNEE_DIRECTIONS = {"backward": 1.0, "forward": -1.0}  # the IK's knee sign (+1: knee angle <= 0)
_NAME_KEYS = ("joints", "hip_body", "thigh_body", "shank_body", "foot", "foot_touch", "base_body", "root_joint",
              "torso_geom", "torso_touch", "stand_keyframe")
_KEYS = ("name", "title", "scene", "scene_with_ball", "legs", "knees", "names", "sim", "cost", "actuators", "protocol")


class RobotSpecError(ValueError):
    """A robot folder or its ``robot.yaml`` that cannot describe a robot (the message says what and where)."""


@dataclass(frozen=True)
class RobotSpec:
    """One robot folder, read and checked (module docstring). Frozen and picklable: it travels with
    :class:`sim_bridge.simulation.SimConfig` to the trainer's worker processes."""

    name: str
    title: str
    folder: Path
    scene: str
    scene_with_ball: str
    legs: tuple[str, str, str, str]
    knees: tuple[str, str, str, str]
    names: Mapping[str, Any]
    sim: Mapping[str, Any] = field(default_factory=dict)
    cost: Mapping[str, Any] = field(default_factory=dict)
    actuators: Mapping[str, Any] = field(default_factory=dict)
    protocol: Mapping[str, Any] = field(default_factory=dict)

    def scene_path(self, with_ball: bool = False) -> Path:
        """The MJCF scene to load: the robot on the floor, or (``with_ball``) that plus the ball."""
        return self.folder / (self.scene_with_ball if with_ball else self.scene)

    def leg_name(self, key: str, leg: int) -> str:
        """The MJCF name ``names[key]`` for leg index ``leg``."""
        return str(self.names[key]).format(leg=self.legs[leg])

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The 12 joints' MJCF names, leg by leg (abduction, hip flexion, knee)."""
        return tuple(str(t).format(leg=leg) for leg in self.legs for t in self.names["joints"])

    @property
    def knee_signs(self) -> tuple[float, float, float, float]:
        """Per leg, the inverse kinematics' knee sign (+1: knee backward, knee angle <= 0)."""
        return tuple(KNEE_DIRECTIONS[k] for k in self.knees)  # type: ignore[return-value]


def robots_dir() -> Path:
    """The folder of the shipped robots (``config/robots`` of the source tree or the install's share)."""
    from .share import share_folder

    found = share_folder("config/robots")
    if found is None:
        from .share import ShareFileNotFound, share_candidates

        raise ShareFileNotFound("config/robots of package elm_footstep is not installed (looked in "
                                f"{', '.join(map(str, share_candidates('config/robots')))})")
    return found


def shipped_robots() -> tuple[str, ...]:
    """Names of the shipped robots (folders of :func:`robots_dir` holding a ``robot.yaml``)."""
    return tuple(sorted(p.parent.name for p in robots_dir().glob(f"*/{ROBOT_FILE}")))


def robot_folder(robot: str | Path) -> Path:
    """``robot`` as a folder: a shipped robot's name, or the path of a folder holding ``robot.yaml``."""
    text = str(robot)
    if "/" not in text and "\\" not in text and not text.startswith("."):
        candidate = robots_dir() / text
        if (candidate / ROBOT_FILE).is_file():
            return candidate
        if not Path(text).is_dir():
            raise RobotSpecError(f"unknown robot {text!r}: the shipped robots are {', '.join(shipped_robots())}; "
                                 f"or give the path of a folder holding {ROBOT_FILE}")
    folder = Path(text).expanduser()
    if not (folder / ROBOT_FILE).is_file():
        raise RobotSpecError(f"{folder}: not a robot folder (no {ROBOT_FILE} in it)")
    return folder.resolve()


_CACHE: dict[str, RobotSpec] = {}


def load_robot_spec(robot: str | Path | RobotSpec | None = None) -> RobotSpec:
    """The checked :class:`RobotSpec` of ``robot`` (a shipped robot's name, a folder, a spec: returned as
    it is; None: :data:`DEFAULT_ROBOT`). Raises :class:`RobotSpecError` naming the file and the key."""
    if isinstance(robot, RobotSpec):
        return robot
    folder = robot_folder(DEFAULT_ROBOT if robot is None else robot)
    key = str(folder)
    if key not in _CACHE:
        _CACHE[key] = _read(folder)
    return _CACHE[key]


def _read(folder: Path) -> RobotSpec:
    path = folder / ROBOT_FILE
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise RobotSpecError(f"{path}: cannot read it as YAML ({exc})") from exc
    if not isinstance(doc, dict):
        raise RobotSpecError(f"{path}: expected a mapping of {', '.join(_KEYS)}")
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise RobotSpecError(f"{path}: unknown key(s) {unknown}; known: {list(_KEYS)}")
    missing = [k for k in ("name", "scene", "scene_with_ball", "legs", "knees", "names") if k not in doc]
    if missing:
        raise RobotSpecError(f"{path}: missing key(s) {missing}")

    def strings(key: str, n: int) -> tuple[str, ...]:
        value = doc[key]
        if not (isinstance(value, list) and len(value) == n and all(isinstance(v, str) and v for v in value)):
            raise RobotSpecError(f"{path}: {key} must be a list of {n} non-empty names, got {value!r}")
        return tuple(value)

    legs = strings("legs", 4)
    if len(set(legs)) != 4:
        raise RobotSpecError(f"{path}: legs must be four different names, got {list(legs)}")
    knees = strings("knees", 4)
    bad = [k for k in knees if k not in KNEE_DIRECTIONS]
    if bad:
        raise RobotSpecError(f"{path}: knees must each be one of {sorted(KNEE_DIRECTIONS)}, got {bad}")
    names = doc["names"]
    if not isinstance(names, dict):
        raise RobotSpecError(f"{path}: names must be a mapping of {', '.join(_NAME_KEYS)}")
    extra, absent = sorted(set(names) - set(_NAME_KEYS)), [k for k in _NAME_KEYS if k not in names]
    if extra or absent:
        raise RobotSpecError(f"{path}: names: unknown {extra}, missing {absent}")
    joints = names["joints"]
    if not (isinstance(joints, list) and len(joints) == 3 and all(isinstance(j, str) for j in joints)):
        raise RobotSpecError(f"{path}: names.joints must be three name templates, got {joints!r}")
    for k in _NAME_KEYS[1:]:
        if not isinstance(names[k], str) or not names[k]:
            raise RobotSpecError(f"{path}: names.{k} must be a name (template), got {names[k]!r}")
    per_leg = ("hip_body", "thigh_body", "shank_body", "foot", "foot_touch")
    for k in per_leg + ("joints",):
        for t in (names[k] if k == "joints" else [names[k]]):
            if "{leg}" not in t:
                raise RobotSpecError(f"{path}: names.{k} {t!r} must contain {{leg}} (one name per leg)")
    for key in ("scene", "scene_with_ball"):
        if not isinstance(doc[key], str) or not (folder / doc[key]).is_file():
            raise RobotSpecError(f"{path}: {key} {doc[key]!r} is not a file of {folder}")
    sections = {}
    for key in ("sim", "cost", "actuators", "protocol"):
        value = doc.get(key) or {}
        if not isinstance(value, dict):
            raise RobotSpecError(f"{path}: {key} must be a mapping of parameter overrides, got {value!r}")
        sections[key] = value
    if not isinstance(doc["name"], str) or not doc["name"]:
        raise RobotSpecError(f"{path}: name must be a non-empty string")
    title = doc.get("title", doc["name"])
    if not isinstance(title, str) or not title:
        raise RobotSpecError(f"{path}: title must be a non-empty string")
    return RobotSpec(name=doc["name"], title=title, folder=folder, scene=doc["scene"], scene_with_ball=doc["scene_with_ball"],
                     legs=legs, knees=knees, names=dict(names), **sections)  # type: ignore[arg-type]


__all__ = ["DEFAULT_ROBOT", "RobotSpec", "RobotSpecError", "load_robot_spec", "robot_folder", "robots_dir",
           "shipped_robots"]
