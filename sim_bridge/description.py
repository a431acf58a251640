"""A robot as ROS tools see it: a URDF generated from the compiled MJCF, and the frame tree's poses.

One source of truth: :func:`urdf_from_model` writes the URDF from the ``MjModel`` compiled from the
robot folder's scene (``config/robots/starleth/`` by default; its robot's bodies only: link offsets, joint axes and limits, masses, CoMs and inertias, the
collision and visual primitives), so the two cannot drift apart. MuJoCo bodies become links of the
same name (StarlETH: ``base``, ``LF_HIP``, ``LF_THIGH``, ``LF_SHANK``, ...), hinges become revolute
joints (``LF_HAA`` ...), and each foot site becomes a fixed link ``<leg>_FOOT`` (the foot sphere's centre,
the point the controller works with). The free joint is not in the URDF: ``odom -> base`` comes from
the odometry, as REP 105 has it.

:class:`FrameTree` gives every link's pose for a published state (base pose + joint angles) with
MuJoCo's own forward kinematics (``mj_kinematics`` on the robot-only model): the transforms the
nodes publish on ``/tf`` (or write into bags, or serve to the viewer) are MuJoCo's poses, not a
second kinematics. No ROS here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from .robots import RobotSpec, load_robot_spec


def foot_links(robot: RobotSpec | str | None = None) -> tuple[str, ...]:
    """The URDF's name for the fixed link at each foot site (``<leg>_FOOT``, the robot's leg order)."""
    return tuple(f"{leg}_FOOT" for leg in load_robot_spec(robot).legs)


#: URDF joints need a velocity limit; the MJCF has none. This is the swing controller's joint
#: velocity clamp (``SwingParameters.max_joint_velocity_radps``), the fastest the controller asks for.
JOINT_VELOCITY_LIMIT_RADPS = 10.0


def load_robot_model(path: str | Path | None = None, robot: RobotSpec | str | None = None) -> mujoco.MjModel:
    """The robot's scene without the ball (``path``: another MJCF): the model the URDF and the frame tree
    are made from (of it, the robot's bodies only)."""
    return mujoco.MjModel.from_xml_path(str(path if path is not None else load_robot_spec(robot).scene_path()))


def _robot_bodies(model: mujoco.MjModel, base_body: str) -> list[int]:
    """Bodies of the robot's tree: the body ``base_body`` and its descendants, in model order."""
    base = model.body(base_body).id
    inside = {base}
    for b in range(base + 1, model.nbody):
        if int(model.body_parentid[b]) in inside:
            inside.add(b)
    return sorted(inside)


def quat_to_rpy(q_wxyz: np.ndarray) -> tuple[float, float, float]:
    """URDF ``rpy`` (fixed-axis roll, pitch, yaw, rad) of a (w, x, y, z) quaternion."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(q_wxyz, dtype=float))
    r = mat.reshape(3, 3)
    roll = math.atan2(r[2, 1], r[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def _num(values: object) -> str:
    return " ".join(f"{float(v) + 0.0:.10g}" for v in np.ravel(values))  # + 0.0: no "-0"


def _origin(pos: np.ndarray, quat: np.ndarray) -> str:
    return f'<origin xyz="{_num(pos)}" rpy="{_num(quat_to_rpy(quat))}"/>'


@dataclass(frozen=True)
class Primitive:
    """One geometric primitive of a link, in the link's frame: ``shape`` box | sphere | cylinder
    (along its z), ``size`` its full extents (m: x, y, z; a sphere's and a cylinder's x and y are the
    diameter), pose ``position``/``quaternion_wxyz``, colour ``rgba``, and whether it collides."""

    link: str
    shape: str
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    quaternion_wxyz: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]
    collides: bool

    def urdf_geometry(self) -> str:
        if self.shape == "box":
            return f'<box size="{_num(self.size)}"/>'
        if self.shape == "sphere":
            return f'<sphere radius="{_num(self.size[0] / 2)}"/>'
        return f'<cylinder radius="{_num(self.size[0] / 2)}" length="{_num(self.size[2])}"/>'


def link_primitives(model: mujoco.MjModel | None = None, robot: RobotSpec | str | None = None) -> list[Primitive]:
    """The robot's geoms as primitives of their links (URDF visuals and collisions, scene
    primitives for viewers); a capsule (no URDF primitive) becomes its cylinder and two end spheres."""
    spec = load_robot_spec(robot)
    m = model if model is not None else load_robot_model(robot=spec)
    out: list[Primitive] = []
    for b in _robot_bodies(m, spec.names["base_body"]):
        for g in range(m.ngeom):
            if int(m.geom_bodyid[g]) == b:
                out += _geom_primitives(m, g, m.body(b).name)
    return out


def _geom_primitives(model: mujoco.MjModel, g: int, link: str) -> list[Primitive]:
    kind, size = int(model.geom_type[g]), model.geom_size[g]
    pos, quat = model.geom_pos[g].copy(), model.geom_quat[g].copy()
    rgba = tuple(round(float(c), 4) for c in model.geom_rgba[g])
    collides = bool(model.geom_contype[g] or model.geom_conaffinity[g])

    def prim(shape: str, extents: np.ndarray, at: np.ndarray) -> Primitive:
        return Primitive(link, shape, tuple(float(v) for v in extents), tuple(float(v) for v in at),
                         tuple(float(v) for v in quat), rgba, collides)
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return [prim("box", 2 * size, pos)]
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return [prim("sphere", np.full(3, 2 * size[0]), pos)]
    if kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        d = 2 * size[0]
        out = [prim("cylinder", np.array([d, d, 2 * size[1]]), pos)]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            mat = np.empty(9)
            mujoco.mju_quat2Mat(mat, quat)
            axis = mat.reshape(3, 3)[:, 2] * size[1]
            out += [prim("sphere", np.full(3, d), pos + s * axis) for s in (1.0, -1.0)]
        return out
    raise ValueError(f"geom {model.geom(g).name or g} of type {kind} has no URDF primitive")


def urdf_from_model(model: mujoco.MjModel | None = None, name: str | None = None,
                    robot: RobotSpec | str | None = None) -> str:
    """The URDF text of ``robot`` (default StarlETH) in ``model`` (default: :func:`load_robot_model`),
    named ``name`` (default: the robot's)."""
    spec = load_robot_spec(robot)
    m = model if model is not None else load_robot_model(robot=spec)
    name = spec.name if name is None else name
    bodies = _robot_bodies(m, spec.names["base_body"])
    lines = ['<?xml version="1.0"?>',
             f"<!-- Generated by sim_bridge.description from {spec.scene} of robot {spec.name} (the MJCF is the source of",
             "     truth; do not edit). Capsules are written as a cylinder and two spheres. -->",
             f"<robot name={quoteattr(name)}>"]
    primitives = link_primitives(m, spec)
    materials: dict[tuple[float, ...], str] = {}
    for prim in primitives:
        materials.setdefault(prim.rgba, f"color_{len(materials)}")
    for rgba, mat in materials.items():
        lines.append(f'  <material name="{mat}"><color rgba="{_num(rgba)}"/></material>')
    for b in bodies:
        body = m.body(b)
        lines.append(f"  <link name={quoteattr(body.name)}>")
        lines.append("    <inertial>")
        lines.append(f"      {_origin(m.body_ipos[b], m.body_iquat[b])}")
        lines.append(f'      <mass value="{_num(m.body_mass[b])}"/>')
        ixx, iyy, izz = m.body_inertia[b]
        lines.append(f'      <inertia ixx="{_num(ixx)}" ixy="0" ixz="0" iyy="{_num(iyy)}" iyz="0" izz="{_num(izz)}"/>')
        lines.append("    </inertial>")
        for prim in primitives:
            if prim.link != body.name:
                continue
            origin = _origin(np.array(prim.position), np.array(prim.quaternion_wxyz))
            lines.append(f"    <visual>{origin}<geometry>{prim.urdf_geometry()}</geometry>"
                         f'<material name="{materials[prim.rgba]}"/></visual>')
            if prim.collides:
                lines.append(f"    <collision>{origin}<geometry>{prim.urdf_geometry()}</geometry></collision>")
        lines.append("  </link>")
        if b == bodies[0]:
            continue
        parent = m.body(int(m.body_parentid[b])).name
        if int(m.body_jntnum[b]) != 1:
            raise ValueError(f"body {body.name} has {int(m.body_jntnum[b])} joints; the URDF needs exactly one")
        j = int(m.body_jntadr[b])
        if int(m.jnt_type[j]) != mujoco.mjtJoint.mjJNT_HINGE or np.any(m.jnt_pos[j] != 0):
            raise ValueError(f"joint {m.joint(j).name} is not a hinge at its body's origin")
        dof = int(m.jnt_dofadr[j])
        lo, hi = m.jnt_range[j]
        effort = _actuator_limit(m, j)
        lines += [
            f"  <joint name={quoteattr(m.joint(j).name)} type=\"revolute\">",
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(body.name)}/>",
            f"    {_origin(m.body_pos[b], m.body_quat[b])}",
            f'    <axis xyz="{_num(m.jnt_axis[j])}"/>',
            f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" effort="{_num(effort)}" '
            f'velocity="{_num(JOINT_VELOCITY_LIMIT_RADPS)}"/>',
            f'    <dynamics damping="{_num(m.dof_damping[dof])}" friction="{_num(m.dof_frictionloss[dof])}"/>',
            "  </joint>",
        ]
    for leg, link in enumerate(foot_links(spec)):
        site = m.site(spec.leg_name("foot", leg))
        lines += [f"  <link name={quoteattr(link)}/>",
                  f"  <joint name={quoteattr(link + '_fixed')} type=\"fixed\">",
                  f"    <parent link={quoteattr(m.body(int(site.bodyid[0])).name)}/>",
                  f"    <child link={quoteattr(link)}/>",
                  f"    {_origin(site.pos, site.quat)}",
                  "  </joint>"]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _actuator_limit(m: mujoco.MjModel, joint: int) -> float:
    """The torque limit (N m) of the motor acting on ``joint``: its force range, else its control range."""
    for a in range(m.nu):
        if int(m.actuator_trnid[a, 0]) == joint:
            if m.actuator_forcelimited[a]:
                return float(max(abs(v) for v in m.actuator_forcerange[a]))
            return float(max(abs(v) for v in m.actuator_ctrlrange[a]) * abs(m.actuator_gear[a, 0]))
    raise ValueError(f"no actuator drives joint {m.joint(joint).name}")


class FrameTree:
    """MuJoCo's poses of every URDF link for a state, as parent -> child transforms.

    :meth:`compute` sets the robot-only model's qpos from a published state (base position and
    orientation in ``odom``, the joint angles in the robot's joint order), runs ``mj_kinematics`` and
    returns one translation (m) and one rotation (w, x, y, z) per edge of :attr:`parents` ->
    :attr:`children`: ``odom -> base``, ``odom -> heading`` (origin under the torso on the ground,
    z = 0, x along the torso's heading, z up: the footholds' frame), each joint's
    ``parent link -> link`` and each foot's ``<leg>_SHANK -> <leg>_FOOT``.
    """

    def __init__(self, model: mujoco.MjModel | None = None, odom_frame: str = "odom", base_frame: str = "base",
                 heading_frame: str = "heading", robot: RobotSpec | str | None = None) -> None:
        spec = self.spec = load_robot_spec(robot)
        m = self.model = model if model is not None else load_robot_model(robot=spec)
        self.data = mujoco.MjData(m)
        self.joint_names = spec.joint_names
        root = m.joint(spec.names["root_joint"])
        self._root_qpos = int(root.qposadr[0])
        self._joint_qpos = np.array([m.joint(n).qposadr[0] for n in self.joint_names], dtype=np.intp)
        base = self._base = m.body(spec.names["base_body"]).id
        bodies = [b for b in _robot_bodies(m, spec.names["base_body"]) if b != base]
        feet = [m.site(spec.leg_name("foot", leg)) for leg in range(4)]
        self._parent_body = np.array([int(m.body_parentid[b]) for b in bodies]
                                     + [int(s.bodyid[0]) for s in feet], dtype=np.intp)
        self._child_body = np.array(bodies, dtype=np.intp)
        self._foot_site = np.array([s.id for s in feet], dtype=np.intp)
        self._site_quat = np.array([m.site_quat[s.id] for s in feet])

        def frame(b: int) -> str:
            return base_frame if b == base else m.body(b).name
        #: parent frame of each edge (``odom`` for the first two)
        self.parents: tuple[str, ...] = (odom_frame, odom_frame, *(frame(b) for b in self._parent_body))
        #: child frame of each edge
        self.children: tuple[str, ...] = (base_frame, heading_frame, *(m.body(b).name for b in bodies),
                                             *foot_links(spec))
        n = len(self.children)
        self.translations = np.zeros((n, 3))
        self.rotations_wxyz = np.zeros((n, 4))

    def compute(self, base_position: np.ndarray, base_quaternion_wxyz: np.ndarray,
                joint_positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(translations (n, 3), rotations (n, 4) w, x, y, z) of the edges, refilled in place: copy
        them to keep them past the next call."""
        m, d = self.model, self.data
        d.qpos[self._root_qpos:self._root_qpos + 3] = base_position
        d.qpos[self._root_qpos + 3:self._root_qpos + 7] = base_quaternion_wxyz
        d.qpos[self._joint_qpos] = joint_positions
        mujoco.mj_kinematics(m, d)
        t, r = self.translations, self.rotations_wxyz
        base = self._base
        t[0], r[0] = d.xpos[base], d.xquat[base]
        rot = d.xmat[base]
        half_yaw = 0.5 * math.atan2(rot[3], rot[0])
        t[1] = (d.xpos[base][0], d.xpos[base][1], 0.0)
        r[1] = (math.cos(half_yaw), 0.0, 0.0, math.sin(half_yaw))
        nb = len(self._child_body)
        pos = np.concatenate((d.xpos[self._child_body], d.site_xpos[self._foot_site]))
        quat = np.concatenate((d.xquat[self._child_body],
                               _quat_mul(d.xquat[self._parent_body[nb:]], self._site_quat)))
        p = self._parent_body
        rel = pos - d.xpos[p]
        t[2:] = np.einsum("nji,nj->ni", d.xmat[p].reshape(-1, 3, 3), rel)
        r[2:] = _quat_mul(d.xquat[p] * (1.0, -1.0, -1.0, -1.0), quat)
        return t, r

    def world_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """After :meth:`compute`: each link's (position, quaternion w, x, y, z) in ``odom``, as MuJoCo
        has them (``xpos``/``xquat``; the foot sites' ``site_xpos``)."""
        d = self.data
        poses = {self.children[0]: (d.xpos[self._base].copy(), d.xquat[self._base].copy())}
        for b in self._child_body:
            poses[self.model.body(int(b)).name] = (d.xpos[b].copy(), d.xquat[b].copy())
        for link, site, body, q in zip(self.children[-4:], self._foot_site, self._parent_body[len(self._child_body):],
                                       self._site_quat):
            poses[link] = (d.site_xpos[site].copy(), _quat_mul(d.xquat[body][None], q[None])[0])
        return poses


def _hamilton_matrix() -> np.ndarray:
    """(16, 4) M with a * b = (a outer b).ravel() @ M for quaternions (w, x, y, z)."""
    m = np.zeros((4, 4, 4))
    for i, j, k, sign in ((0, 0, 0, 1), (1, 1, 0, -1), (2, 2, 0, -1), (3, 3, 0, -1),
                          (0, 1, 1, 1), (1, 0, 1, 1), (2, 3, 1, 1), (3, 2, 1, -1),
                          (0, 2, 2, 1), (1, 3, 2, -1), (2, 0, 2, 1), (3, 1, 2, 1),
                          (0, 3, 3, 1), (1, 2, 3, 1), (2, 1, 3, -1), (3, 0, 3, 1)):
        m[i, j, k] = sign
    return m.reshape(16, 4)


_HAMILTON = _hamilton_matrix()


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a_i * b_i of (n, 4) quaternions (w, x, y, z), in three numpy operations."""
    return (a[:, :, None] * b[:, None, :]).reshape(len(a), 16) @ _HAMILTON


__all__ = ["FrameTree", "JOINT_VELOCITY_LIMIT_RADPS", "Primitive", "foot_links", "link_primitives",
           "load_robot_model", "quat_to_rpy", "urdf_from_model"]
