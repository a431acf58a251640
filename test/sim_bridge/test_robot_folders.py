"""Robot folders (sim_bridge.robots): a third robot made here -- StarlETH scaled to 80 % with other leg,
joint, body and sensor names -- trots without a code change; a folder that cannot describe a robot is
refused with a message naming the file, the key and what is wrong."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from sim_bridge import Case, Impulse, Simulation
from sim_bridge.config import sim_config_for
from sim_bridge.robot import Robot, load_model
from sim_bridge.robots import RobotSpecError, load_robot_spec

SCALE = 0.8
STARLETH_LEGS = ("LF", "RF", "LH", "RH")
LEGS = ("front_left", "front_right", "rear_left", "rear_right")
#: StarlETH's per-leg names (after its leg prefix) -> the third robot's (after its leg's name)
PARTS = {"HIP": "abad_link", "THIGH": "thigh_link", "SHANK": "shin_link", "HAA": "abad", "HFE": "hip",
         "KFE": "knee", "foot": "toe", "touch": "toe_contact"}
OTHERS = {"base": "trunk", "root": "float", "torso": "shell", "torso_touch": "shell_contact", "stand": "home"}


def _rename(name: str) -> str:
    for old, new in zip(STARLETH_LEGS, LEGS):
        if name.startswith(old + "_"):
            return f"{new}_{PARTS[name[len(old) + 1:]]}"
    return OTHERS.get(name, name)


def _scaled_scene(with_ball: bool) -> str:
    """StarlETH's scene with every length x SCALE (masses x SCALE^3, inertias x SCALE^5) and new names."""
    folder = load_robot_spec("starleth").folder
    spec = mujoco.MjSpec.from_file(str(folder / ("scene_ball.xml" if with_ball else "scene.xml")))
    for kind in ("bodies", "joints", "geoms", "sites", "sensors", "actuators", "keys"):
        for el in getattr(spec, kind):
            if el.name and el.name not in ("ball", "floor"):
                el.name = _rename(el.name)
    for sensor in spec.sensors:  # references are names: renamed with their targets
        sensor.objname = _rename(sensor.objname)
    for actuator in spec.actuators:
        actuator.target = _rename(actuator.target)
    for body in spec.bodies:
        if body.name in ("world", "ball"):
            continue
        if body.name != "trunk":
            body.pos = body.pos * SCALE
        body.ipos = body.ipos * SCALE
        body.mass = body.mass * SCALE ** 3
        body.inertia = body.inertia * SCALE ** 5
    for geom in spec.geoms:
        if geom.name in ("floor", "ball"):
            continue
        geom.pos = geom.pos * SCALE
        geom.size = geom.size * SCALE
        if not np.isnan(geom.fromto[0]):
            geom.fromto = geom.fromto * SCALE
    for site in spec.sites:
        site.pos = site.pos * SCALE
        site.size = site.size * SCALE
    key = spec.keys[0]
    qpos = np.array(key.qpos)
    qpos[2] *= SCALE  # the torso height; the joint angles stay
    key.qpos = qpos
    spec.compile()
    return spec.to_xml()


@pytest.fixture(scope="module")
def third_robot(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("robots") / "scaled"
    folder.mkdir()
    (folder / "scene.xml").write_text(_scaled_scene(False))
    (folder / "scene_ball.xml").write_text(_scaled_scene(True))
    height = 0.41 * SCALE
    (folder / "robot.yaml").write_text(yaml.safe_dump({
        "name": "scaled", "title": "StarlETH at 80 %", "scene": "scene.xml", "scene_with_ball": "scene_ball.xml",
        "legs": list(LEGS), "knees": ["backward", "backward", "forward", "forward"],
        "names": {"joints": ["{leg}_abad", "{leg}_hip", "{leg}_knee"], "hip_body": "{leg}_abad_link",
                  "thigh_body": "{leg}_thigh_link", "shank_body": "{leg}_shin_link", "foot": "{leg}_toe",
                  "foot_touch": "{leg}_toe_contact", "base_body": "trunk", "root_joint": "float",
                  "torso_geom": "shell", "torso_touch": "shell_contact", "stand_keyframe": "home"},
        "sim": {"controller": {"nominal_height_m": height}, "failure": {"min_height_m": 0.2 * SCALE}},
        "cost": {"nominal_height_m": height},
        "protocol": {"ix_range_kgmps": [-10.0, 10.0], "iy_range_kgmps": [0.0, 7.5]},
    }))
    return folder


def test_a_third_robot_folder_trots_without_code_changes(third_robot):
    spec = load_robot_spec(third_robot)
    robot = Robot(load_model(with_ball=False, robot=spec), spec=spec)
    assert robot.legs == LEGS and robot.joint_names[:3] == ("front_left_abad", "front_left_hip", "front_left_knee")
    assert (robot.right_legs, robot.fore_legs) == ((1, 3), (0, 1))
    assert robot.geometry.thigh_length_m == pytest.approx(0.2 * SCALE)
    assert robot.geometry.shank_length_m == pytest.approx(0.215 * SCALE)
    assert robot.mass_kg == pytest.approx(26.82 * SCALE ** 3)
    config = sim_config_for(str(third_robot))
    assert config.controller.nominal_height_m == pytest.approx(0.41 * SCALE)
    sim = Simulation(config)
    for command in ((0.0, 0.0, 0.0), (0.4, 0.0, 0.0), (0.3, 0.0, 0.5)):
        r = sim.run(Case(command=command, warmup_s=2.0, duration_s=4.0), log_every_ticks=4)
        assert not r.failed, (command, r.failure_reason)
        vb = r.log["base_linear_velocity_body"][r.log["time_s"] >= 3.0]
        assert abs(vb[:, 0].mean() - command[0]) < 0.15, command
    pushed = sim.run(Case(command=(0.3, 0.0, 0.0), impulse=Impulse(8.0, 6.0, time_s=2.3), duration_s=3.0))
    assert not pushed.failed and pushed.impulse_applied_kgmps[0] == pytest.approx(8.0, abs=0.05)
    assert sim.robot.spec.title == "StarlETH at 80 %"


def test_the_third_robot_runs_the_same_in_the_engine(third_robot):
    from sim_bridge import InvertedPendulumPolicy
    from sim_bridge.engine import RolloutEngine

    config = sim_config_for(str(third_robot))
    case = Case(command=(0.3, 0.0, 0.2), impulse=Impulse(5.0, 4.0, time_s=1.6), warmup_s=1.0, duration_s=1.5)
    got = RolloutEngine(config, batch_size=1).run([(case, InvertedPendulumPolicy())])[0]
    want = Simulation(config).run(case)
    assert (got.cost, got.events, got.failed) == (want.cost, want.events, want.failed)


def _folder_with(tmp_path: Path, **changes) -> Path:
    """A copy of Go1's folder whose robot.yaml has ``changes`` (None deletes a key)."""
    src = load_robot_spec("go1").folder
    dst = tmp_path / "robot"
    dst.mkdir(parents=True)
    for f in src.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    doc = yaml.safe_load((src / "robot.yaml").read_text())
    for k, v in changes.items():
        if v is None:
            doc.pop(k)
        else:
            doc[k] = v
    (dst / "robot.yaml").write_text(yaml.safe_dump(doc))
    return dst


@pytest.mark.parametrize("changes, message", [
    ({"legs": ["FR", "FL", "RR"]}, "legs must be a list of 4"),
    ({"legs": ["FR", "FR", "RR", "RL"]}, "four different names"),
    ({"knees": ["backward", "backward", "sideways", "backward"]}, "knees must each be one of"),
    ({"names": None}, "missing key(s) ['names']"),
    ({"scene": "nowhere.xml"}, "scene 'nowhere.xml' is not a file"),
    ({"colour": "red"}, "unknown key(s) ['colour']"),
    ({"sim": [1, 2]}, "sim must be a mapping"),
])
def test_a_robot_yaml_that_cannot_describe_a_robot_is_refused(tmp_path, changes, message):
    folder = _folder_with(tmp_path, **changes)
    with pytest.raises(RobotSpecError, match="robot.yaml") as err:
        load_robot_spec(folder)
    assert message in str(err.value)


def test_names_the_model_lacks_and_bad_overrides_are_refused(tmp_path):
    names = dict(load_robot_spec("go1").names, foot_touch="{leg}_toe_sensor")
    folder = _folder_with(tmp_path, names=names)
    with pytest.raises(RobotSpecError, match=r"no sensor 'FR_toe_sensor' \(names.foot_touch of robot.yaml\)"):
        Robot(load_model(with_ball=False, robot=folder), spec=folder)
    bad = _folder_with(tmp_path / "b", sim={"controller": {"nominal_hieght_m": 0.3}})
    with pytest.raises(ValueError, match="unknown parameter"):
        sim_config_for(bad)


def test_a_malformed_yaml_or_an_unknown_robot_is_named(tmp_path):
    folder = _folder_with(tmp_path)
    (folder / "robot.yaml").write_text("name: [unclosed\n")
    with pytest.raises(RobotSpecError, match="cannot read it as YAML"):
        load_robot_spec(folder)
    with pytest.raises(RobotSpecError, match="unknown robot 'anymal': the shipped robots are go1, starleth"):
        load_robot_spec("anymal")
    with pytest.raises(RobotSpecError, match="not a robot folder"):
        load_robot_spec(tmp_path)
