"""The URDF generated from the MJCF (sim_bridge.description) against the MJCF, its forward kinematics
in a URDF parser from PyPI (yourdfpy) against MuJoCo's, and the /tf payloads (elm_footstep.frames)."""
from __future__ import annotations

import io
from xml.etree import ElementTree

import mujoco
import numpy as np
import pytest

from sim_bridge.description import FrameTree, foot_links, load_robot_model, urdf_from_model
from sim_bridge.robots import load_robot_spec

JOINT_NAMES, LEGS, FOOT_LINKS = load_robot_spec().joint_names, load_robot_spec().legs, foot_links()

FK_TOLERANCE_M = 1e-3  # the bound; the generated URDF agrees to ~1e-15 m


@pytest.fixture(scope="module")
def model():
    return load_robot_model()


@pytest.fixture(scope="module")
def urdf(model):
    return ElementTree.fromstring(urdf_from_model(model))


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split()])


def test_urdf_joints_match_the_mjcf_offsets_axes_and_limits(model, urdf):
    joints = {j.get("name"): j for j in urdf.findall("joint")}
    assert set(JOINT_NAMES) <= set(joints)
    for name in JOINT_NAMES:
        j, mj = joints[name], model.joint(name)
        body = model.body(int(mj.bodyid[0]))
        assert j.get("type") == "revolute"
        assert j.find("child").get("link") == body.name
        assert j.find("parent").get("link") == model.body(int(body.parentid[0])).name
        # link lengths: the joint origin is the child body's offset in its parent
        np.testing.assert_allclose(_floats(j.find("origin").get("xyz")), body.pos, atol=1e-12)
        np.testing.assert_allclose(_floats(j.find("origin").get("rpy")), 0.0, atol=1e-12)
        np.testing.assert_allclose(_floats(j.find("axis").get("xyz")), mj.axis, atol=1e-12)
        limit = j.find("limit")
        assert (float(limit.get("lower")), float(limit.get("upper"))) == pytest.approx(tuple(mj.range))
        assert float(limit.get("effort")) == pytest.approx(30.0)  # the MJCF's motor force range
    # the numbers the MJCF's legend names: HAA offsets, 0.0685 m hip, 0.2 m thigh, 0.215 m to the foot centre
    np.testing.assert_allclose(_floats(joints["LF_HAA"].find("origin").get("xyz")), [0.2525, 0.185, 0.0])
    np.testing.assert_allclose(_floats(joints["RH_HAA"].find("origin").get("xyz")), [-0.2525, -0.185, 0.0])
    np.testing.assert_allclose(_floats(joints["LF_HFE"].find("origin").get("xyz")), [0.0, 0.0, -0.0685])
    np.testing.assert_allclose(_floats(joints["LF_KFE"].find("origin").get("xyz")), [0.0, 0.0, -0.2])
    for leg, link in zip(LEGS, FOOT_LINKS):
        fixed = joints[f"{link}_fixed"]
        assert fixed.get("type") == "fixed" and fixed.find("parent").get("link") == f"{leg}_SHANK"
        np.testing.assert_allclose(_floats(fixed.find("origin").get("xyz")), [0.0, 0.0, -0.215])


def test_urdf_links_match_the_mjcf_masses_and_inertias(model, urdf):
    links = {link.get("name"): link for link in urdf.findall("link")}
    total = 0.0
    for b in range(1, model.nbody):
        body = model.body(b)
        inertial = links[body.name].find("inertial")
        mass = float(inertial.find("mass").get("value"))
        total += mass
        assert mass == pytest.approx(float(body.mass[0]), rel=1e-9)
        np.testing.assert_allclose(_floats(inertial.find("origin").get("xyz")), body.ipos, atol=1e-12)
        inertia = inertial.find("inertia")
        np.testing.assert_allclose([float(inertia.get(k)) for k in ("ixx", "iyy", "izz")], body.inertia, rtol=1e-9)
        assert all(float(inertia.get(k)) == 0.0 for k in ("ixy", "ixz", "iyz"))
    assert total == pytest.approx(26.82)  # the MJCF's legend: 17.1 + 4 x (1.8 + 0.31 + 0.32) kg
    # collision primitives: the torso box, capsules as cylinder + 2 spheres, the foot spheres
    base = links["base"].find("collision/geometry/box")
    np.testing.assert_allclose(_floats(base.get("size")), [0.6, 0.28, 0.14])
    shank = links["LF_SHANK"]
    radii = sorted(float(s.get("radius")) for s in shank.findall("collision/geometry/sphere"))
    assert radii == pytest.approx([0.015, 0.015, 0.02])  # the shank capsule's ends and the foot
    assert links["LF_HIP"].find("collision") is None  # the hip cylinder collides with nothing in the MJCF


def test_urdf_forward_kinematics_in_yourdfpy_match_mujoco_within_1_mm(model):
    yourdfpy = pytest.importorskip("yourdfpy")
    robot = yourdfpy.URDF.load(io.StringIO(urdf_from_model(model)), load_meshes=False,
                               build_collision_scene_graph=False)
    assert set(robot.actuated_joint_names) == set(JOINT_NAMES)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(18)
    ranges = np.array([model.joint(n).range for n in JOINT_NAMES])
    qadr = [int(model.joint(n).qposadr[0]) for n in JOINT_NAMES]
    worst_m, worst_rad = 0.0, 0.0
    for _ in range(20):
        q = rng.uniform(ranges[:, 0], ranges[:, 1])
        data.qpos[:] = model.qpos0
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        robot.update_cfg(dict(zip(JOINT_NAMES, q)))
        base_pos, base_rot = data.xpos[model.body("base").id], data.xmat[model.body("base").id].reshape(3, 3)
        targets = [(model.body(b).name, data.xpos[b], data.xmat[b].reshape(3, 3)) for b in range(2, model.nbody)]
        targets += [(link, data.site_xpos[model.site(f"{leg}_foot").id],
                     data.site_xmat[model.site(f"{leg}_foot").id].reshape(3, 3)) for leg, link in zip(LEGS, FOOT_LINKS)]
        for link, pos, rot in targets:
            T = robot.get_transform(link, "base")
            worst_m = max(worst_m, float(np.abs(T[:3, 3] - base_rot.T @ (pos - base_pos)).max()))
            worst_rad = max(worst_rad, float(np.abs(T[:3, :3] - base_rot.T @ rot).max()))
    assert worst_m < FK_TOLERANCE_M and worst_rad < 1e-6, (worst_m, worst_rad)
    print(f"yourdfpy vs MuJoCo: worst link position error {worst_m:.2e} m, rotation {worst_rad:.2e}")


def test_frame_tree_gives_the_simulations_own_poses():
    """The transforms of a published state (TickState) put every link where the simulation's MuJoCo
    had it in that tick."""
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation()
    live.set_command(0.3, 0.0, 0.2)
    for _ in range(500):
        live.step()
    snap = live.snapshot()
    tree = FrameTree()
    tree.compute(snap.base_position_world, snap.base_quaternion_wxyz, snap.joint_positions)
    poses = tree.world_poses()
    sim_model, sim_data = live.sim.model, live.sim.robot.data
    for name, (pos, quat) in poses.items():
        if name in FOOT_LINKS:
            continue
        b = sim_model.body(name).id
        np.testing.assert_allclose(pos, sim_data.xpos[b], atol=1e-9, err_msg=name)
        assert abs(abs(float(np.dot(quat, sim_data.xquat[b]))) - 1.0) < 1e-9, name
    # and the edges compose back to those poses: odom -> base -> LF_HIP -> LF_THIGH -> LF_SHANK -> LF_FOOT
    parents, children = tree.parents, tree.children
    t, r = tree.translations, tree.rotations_wxyz
    pos, rot = np.zeros(3), np.eye(3)
    frame = "LF_FOOT"
    chain = []
    while frame != "odom":
        i = children.index(frame)
        chain.append(i)
        frame = parents[i]
    for i in reversed(chain):
        m = np.empty(9)
        mujoco.mju_quat2Mat(m, r[i])
        pos, rot = pos + rot @ t[i], rot @ m.reshape(3, 3)
    np.testing.assert_allclose(pos, sim_data.site_xpos[sim_model.site("LF_foot").id], atol=1e-9)


def test_tf_payload_decodes_with_rosbags_to_the_frame_tree():
    from rosbags.typesys import Stores, get_typestore

    from elm_footstep.frames import TF_TYPE, RobotFrames

    frames = RobotFrames()
    rng = np.random.default_rng(3)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    data = frames.payload(12.3456789, np.array([1.0, -2.0, 0.4]), quat, rng.uniform(-0.5, 0.5, 12))
    msg = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, TF_TYPE)
    tree = frames.tree
    assert [t.child_frame_id for t in msg.transforms] == list(tree.children)
    assert [t.header.frame_id for t in msg.transforms] == list(tree.parents)
    assert {"base", "heading", "LF_HIP", "RH_SHANK", "LH_FOOT"} <= set(tree.children)
    for i, t in enumerate(msg.transforms):
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (12, 345678900)
        tr, q = t.transform.translation, t.transform.rotation
        assert [tr.x, tr.y, tr.z] == list(tree.translations[i])
        assert [q.w, q.x, q.y, q.z] == list(tree.rotations_wxyz[i])
    heading = msg.transforms[tree.children.index("heading")].transform
    assert heading.translation.z == 0.0 and heading.rotation.x == 0.0 and heading.rotation.y == 0.0


def test_state_frames_derive_tf_from_odom_and_joint_states_at_the_rate():
    """What the recorder (tf_from_state) and the viewer do on pip-only installs: the odom of a state
    whose joint_states came first yields that state's TFMessage, at most tf_rate_hz."""
    from rclpy.serialization import serialize_message

    from elm_footstep import messages as M
    from elm_footstep.frames import RobotFrames, StateFrames
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation()
    live.set_command(0.3, 0.0, 0.0)
    frames = StateFrames(rate_hz=100.0)  # every 4th state at 400 Hz
    reference = RobotFrames()
    out = []
    for _ in range(40):
        live.step()
        snap = live.snapshot()
        frames.joint_states(serialize_message(M.joint_state(snap)))
        got = frames.odom(serialize_message(M.odometry(snap)))
        if got is not None:
            out.append(got)
            stamp = M.time_msg(snap.time_s)
            assert got[0] == stamp.sec * 1_000_000_000 + stamp.nanosec
            assert got[1] == reference.payload(got[0] * 1e-9, snap.base_position_world, snap.base_quaternion_wxyz,
                                               snap.joint_positions)
    assert len(out) == 10
    # an odom without its joint_states (those of another state came last) yields nothing
    live.step()
    assert frames.odom(serialize_message(M.odometry(live.snapshot()))) is None


def test_planned_swing_paths_end_on_the_ground_at_the_footholds():
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation()
    live.set_command(0.4, 0.0, 0.2)
    for _ in range(600):
        live.step()
    c = live.sim.controller
    paths = c.planned_swing_paths(points=8)
    swinging = [leg for leg, p in enumerate(paths) if p is not None]
    assert len(swinging) == 2  # a trot swings a diagonal pair
    yaw = c.state.yaw_rad
    rot = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    for leg in swinging:
        path = paths[leg]
        assert path.shape == (8, 3)
        np.testing.assert_allclose(path[0], c._target[leg], atol=0.02)  # starts about where the foot is commanded now
        end_xy = live.sim.robot.hip_positions[leg][:2] + rot @ np.array(c._swing_foothold[leg])
        np.testing.assert_allclose(path[-1][:2], end_xy, atol=1e-12)
        ground = c.state.terrain_height_m + live.sim.robot.geometry.foot_radius_m
        assert path[-1][2] == pytest.approx(ground)
        assert np.all(path[:, 2] >= ground - 1e-12) and np.all(path[:, 2] <= ground + c.params.swing.apex_height_m + 1e-12)


def test_go1_urdf_has_its_own_names_and_limits():
    """Another robot folder gives its URDF: Go1's links, joints and torque limits, its leg names' feet."""
    root = ElementTree.fromstring(urdf_from_model(robot="go1"))
    assert root.get("name") == "go1"
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert float(joints["FR_calf_joint"].find("limit").get("effort")) == pytest.approx(35.55)
    assert float(joints["RL_hip_joint"].find("limit").get("effort")) == pytest.approx(23.7)
    np.testing.assert_allclose(_floats(joints["FL_thigh_joint"].find("origin").get("xyz")), [0.0, 0.08, 0.0])
    assert {f"{leg}_FOOT_fixed" for leg in ("FR", "FL", "RR", "RL")} <= set(joints)
    tree = FrameTree(robot="go1")
    assert tree.children[-4:] == ("FR_FOOT", "FL_FOOT", "RR_FOOT", "RL_FOOT")
