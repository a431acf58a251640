"""A quadruped in MuJoCo: model loading, named indices, analytic leg kinematics and named state access.

Everything that depends on the MJCF's layout (which qpos/qvel slot is which joint, which site is which
foot) is resolved here once, by name, from the robot's folder (:mod:`sim_bridge.robots`), so that the
controller can work with precomputed index arrays. Leg order everywhere: the robot's own (``legs`` of its
``robot.yaml``: LF, RF, LH, RH on StarlETH); joint order per leg: abduction (about x), hip flexion and knee
(about y). Which legs are right / fore legs is read from the hips' positions in the model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

from .robots import RobotSpec, RobotSpecError, load_robot_spec


def model_path(with_ball: bool = False, robot: str | Path | RobotSpec | None = None) -> Path:
    """Path of a robot's MJCF scene (default robot: StarlETH): ``scene.xml`` (the robot on the floor) or,
    ``with_ball``, ``scene_ball.xml`` (the same plus the thrown ball); see :mod:`sim_bridge.robots`."""
    return load_robot_spec(robot).scene_path(with_ball)


def load_model(path: str | Path | None = None, with_ball: bool = True,
               robot: str | Path | RobotSpec | None = None) -> mujoco.MjModel:
    """Load a robot's scene: ``robot``'s (:func:`model_path`) unless ``path`` is given, which is loaded as
    it is (``with_ball`` then does not apply).

    ``with_ball=False`` loads the scene without the ball body: ~20 % faster steps for the runs that
    throw no ball.
    """
    return mujoco.MjModel.from_xml_path(str(path if path is not None else model_path(with_ball, robot)))


@dataclass(frozen=True)
class LegGeometry:
    """Segment lengths read from the model (metres), identical for all four legs."""

    hip_length_m: float  # abduction -> hip flexion joint, straight down in the zero pose
    thigh_length_m: float  # hip flexion -> knee
    shank_length_m: float  # knee -> foot sphere centre
    foot_radius_m: float
    #: abduction -> hip flexion joint sideways (outwards: +y on the left legs, -y on the right ones)
    hip_lateral_m: float = 0.0


class Robot:
    """Named, index-resolved access to a quadruped's ``MjModel``/``MjData`` pair; ``spec`` (a
    :class:`sim_bridge.robots.RobotSpec`, a shipped robot's name or a folder; default StarlETH) names
    the model's parts.

    All index arrays are computed once. Accessors return *views* into ``MjData`` where MuJoCo's layout
    allows (no copies); callers that keep a value across steps must copy it.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None,
                 spec: RobotSpec | str | Path | None = None) -> None:
        self.spec = spec = load_robot_spec(spec)
        self.model = model
        self.data = data if data is not None else mujoco.MjData(model)
        m = model
        self.legs: tuple[str, ...] = spec.legs
        self.joint_names: tuple[str, ...] = spec.joint_names
        name = spec.names

        def lookup(kind: str, what: str, key: str):
            try:
                return getattr(m, kind)(what)
            except KeyError:
                raise RobotSpecError(f"robot {spec.name!r} ({spec.folder}): the model has no {kind} {what!r} "
                                     f"(names.{key} of robot.yaml)") from None

        def legwise(kind: str, key: str) -> list:
            return [lookup(kind, spec.leg_name(key, leg), key) for leg in range(4)]

        self.base_body = lookup("body", name["base_body"], "base_body").id
        root = lookup("joint", name["root_joint"], "root_joint")
        self.root_qpos = int(root.qposadr[0])
        self.root_dof = int(root.dofadr[0])
        joints = [lookup("joint", n, "joints") for n in self.joint_names]
        self.joint_qpos = np.array([j.qposadr[0] for j in joints], dtype=np.intp)
        self.joint_dof = np.array([j.dofadr[0] for j in joints], dtype=np.intp)
        self.actuator = np.array([lookup("actuator", n, "joints").id for n in self.joint_names], dtype=np.intp)
        self._actuator_rows = as_rows(self.actuator)
        self.hip_body = np.array([b.id for b in legwise("body", "hip_body")], dtype=np.intp)
        self.foot_site = np.array([s.id for s in legwise("site", "foot")], dtype=np.intp)
        self.foot_geom = np.array([g.id for g in legwise("geom", "foot")], dtype=np.intp)
        self.torso_geom = lookup("geom", name["torso_geom"], "torso_geom").id
        self.floor_geom = lookup("geom", "floor", "scene: the floor geom").id
        self.foot_touch_adr = np.array([s.adr[0] for s in legwise("sensor", "foot_touch")], dtype=np.intp)
        self.torso_touch_adr = int(lookup("sensor", name["torso_touch"], "torso_touch").adr[0])
        self.stand_key = lookup("key", name["stand_keyframe"], "stand_keyframe").id
        has_ball = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ball") >= 0
        self.ball_body = m.body("ball").id if has_ball else -1
        self.ball_qpos = int(m.joint("ball").qposadr[0]) if has_ball else -1
        self.ball_dof = int(m.joint("ball").dofadr[0]) if has_ball else -1
        # abduction joints' positions in the base frame (m), from the model; the sides and ends from them
        self.hip_offset_base = np.array([m.body_pos[b] for b in self.hip_body])
        #: indices (in leg order) of the right legs (hip at y < 0) and of the fore legs (hip at x > 0)
        self.right_legs: tuple[int, ...] = tuple(i for i in range(4) if self.hip_offset_base[i, 1] < 0.0)
        self.fore_legs: tuple[int, ...] = tuple(i for i in range(4) if self.hip_offset_base[i, 0] > 0.0)
        if len(self.right_legs) != 2 or len(self.fore_legs) != 2:
            raise RobotSpecError(f"robot {spec.name!r}: expected two hips on each side and at each end of the "
                                 f"base, got hip positions {self.hip_offset_base.round(4).tolist()}")
        self.geometry = self._leg_geometry(legwise("body", "thigh_body"), legwise("body", "shank_body"))
        #: per leg, the signed sideways offset of the hip flexion joint (+ left, - right), m
        self.hip_lateral_m = tuple(-self.geometry.hip_lateral_m if i in self.right_legs else
                                   self.geometry.hip_lateral_m for i in range(4))
        robot_bodies = [b for b in range(m.nbody) if b != 0 and b != self.ball_body]
        self.has_ball = has_ball
        self.mass_kg = float(sum(m.body_mass[b] for b in robot_bodies))
        self.torque_limit_nm = np.array([m.actuator_ctrlrange[a][1] for a in self.actuator])
        self.joint_range = np.array([m.jnt_range[j.id] for j in joints])
        self.knee_sign = np.array(spec.knee_signs)
        scratch = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, scratch, self.stand_key)
        mujoco.mj_forward(m, scratch)
        rot = scratch.xmat[self.base_body].reshape(3, 3)
        #: the robot's CoM relative to the torso origin in the standing keyframe, base frame (m), of the
        #: model as loaded (before a physics variant changes it: the controller's model stays nominal)
        self.stand_com_offset_base = tuple(float(v) for v in rot.T @ (scratch.subtree_com[self.base_body]
                                                                      - scratch.xpos[self.base_body]))

    def _leg_geometry(self, thighs: list, shanks: list) -> LegGeometry:
        """The segment lengths, checked to be the same on every leg and laid out as the analytic
        kinematics assume (module docstring of :mod:`sim_bridge.robots`)."""
        m, tol = self.model, 1e-6
        rows = []
        for leg in range(4):
            t, s = m.body_pos[thighs[leg].id], m.body_pos[shanks[leg].id]
            f = m.site_pos[self.foot_site[leg]]
            r = m.geom_size[self.foot_geom[leg]][0]
            if abs(t[0]) > tol or abs(s[0]) > tol or abs(s[1]) > tol or abs(f[0]) > tol or abs(f[1]) > tol:
                raise RobotSpecError(f"robot {self.spec.name!r}, leg {self.legs[leg]}: the hip flexion joint must "
                                     "sit beside and/or below the abduction joint, the knee straight below it and "
                                     "the foot straight below the knee in the zero pose (got thigh at "
                                     f"{t.tolist()}, shank at {s.tolist()}, foot at {f.tolist()})")
            lateral = float(t[1]) if leg not in self.right_legs else -float(t[1])
            rows.append((float(-t[2]), float(-s[2]), float(-f[2]), float(r), lateral))
        if any(max(abs(a - b) for a, b in zip(row, rows[0])) > tol for row in rows):
            raise RobotSpecError(f"robot {self.spec.name!r}: the legs' segment lengths differ ({rows}); the "
                                 "controller assumes four equal legs")
        l0, l1, l2, r, d = rows[0]
        return LegGeometry(hip_length_m=l0, thigh_length_m=l1, shank_length_m=l2, foot_radius_m=r,
                           hip_lateral_m=d)

    # ----------------------------------------------------------------- state access (views)
    @property
    def base_position(self) -> np.ndarray:
        """Torso origin (= CoM) in the world frame, m (view)."""
        return self.data.qpos[self.root_qpos:self.root_qpos + 3]

    @property
    def base_quaternion(self) -> np.ndarray:
        """Torso orientation, world <- base, (w, x, y, z) (view)."""
        return self.data.qpos[self.root_qpos + 3:self.root_qpos + 7]

    @property
    def base_rotation(self) -> np.ndarray:
        """Torso rotation matrix world <- base (3x3 view of ``xmat``; valid after kinematics)."""
        return self.data.xmat[self.base_body].reshape(3, 3)

    @property
    def base_linear_velocity_world(self) -> np.ndarray:
        """Torso linear velocity in the world frame, m/s (MuJoCo free joint convention; view)."""
        return self.data.qvel[self.root_dof:self.root_dof + 3]

    @property
    def base_angular_velocity_body(self) -> np.ndarray:
        """Torso angular velocity in the body frame, rad/s (MuJoCo free joint convention; view)."""
        return self.data.qvel[self.root_dof + 3:self.root_dof + 6]

    @property
    def base_velocity(self) -> np.ndarray:
        """The torso's free-joint velocity (6,): linear in the world frame (m/s), then angular in the
        body frame (rad/s), MuJoCo's convention (view)."""
        return self.data.qvel[self.root_dof:self.root_dof + 6]

    @property
    def base_applied_force(self) -> np.ndarray:
        """External force on the torso (world frame, N, at its CoM): the force half of its
        ``xfrc_applied`` row (view)."""
        return self.data.xfrc_applied[self.base_body, 0:3]

    def base_linear_velocity_body(self) -> np.ndarray:
        """Torso linear velocity in the body frame, m/s (a new array)."""
        return self.base_rotation.T @ self.base_linear_velocity_world

    def base_angular_velocity_world(self) -> np.ndarray:
        """Torso angular velocity in the world frame, rad/s (a new array)."""
        return self.base_rotation @ self.base_angular_velocity_body

    def roll_pitch_yaw(self) -> tuple[float, float, float]:
        """ZYX Euler angles (roll, pitch, yaw) of the torso, rad."""
        return rpy_from_rotation(self.base_rotation)

    @property
    def joint_positions(self) -> np.ndarray:
        """Joint angles (12,), rad, in JOINT_NAMES order (a copy: fancy indexing)."""
        return self.data.qpos[self.joint_qpos]

    @property
    def joint_velocities(self) -> np.ndarray:
        """Joint velocities (12,), rad/s (a copy)."""
        return self.data.qvel[self.joint_dof]

    @property
    def joint_torques(self) -> np.ndarray:
        """Applied actuator torques (12,), N m (a copy)."""
        return self.data.actuator_force[self.actuator]

    @property
    def foot_positions(self) -> np.ndarray:
        """Foot sphere centres (4, 3) in the world frame, m (a copy)."""
        return self.data.site_xpos[self.foot_site]

    @property
    def hip_positions(self) -> np.ndarray:
        """HAA joint positions (4, 3) in the world frame, m (a copy)."""
        return self.data.xpos[self.hip_body]

    @property
    def torque_commands(self) -> np.ndarray:
        """Actuator inputs ``data.ctrl`` (12,), N m, JOINT_NAMES order (a view when the actuators are
        numbered in that order without gaps, as in the packaged MJCF; else a copy)."""
        return self.data.ctrl[self._actuator_rows]

    # the ball (scene_ball.xml); these raise on a model without it
    def _ball(self) -> None:
        if not self.has_ball:
            raise ValueError("this model has no ball (load it with with_ball=True)")

    @property
    def ball_position(self) -> np.ndarray:
        """Ball centre in the world frame, m (view)."""
        self._ball()
        return self.data.qpos[self.ball_qpos:self.ball_qpos + 3]

    @property
    def ball_quaternion(self) -> np.ndarray:
        """Ball orientation, world <- ball, (w, x, y, z) (view)."""
        self._ball()
        return self.data.qpos[self.ball_qpos + 3:self.ball_qpos + 7]

    @property
    def ball_linear_velocity_world(self) -> np.ndarray:
        """Ball linear velocity in the world frame, m/s (view)."""
        self._ball()
        return self.data.qvel[self.ball_dof:self.ball_dof + 3]

    @property
    def ball_angular_velocity_body(self) -> np.ndarray:
        """Ball angular velocity in its body frame, rad/s (view)."""
        self._ball()
        return self.data.qvel[self.ball_dof + 3:self.ball_dof + 6]

    @property
    def ball_applied_wrench(self) -> np.ndarray:
        """External wrench on the ball (6,): force then torque, world frame, at its CoM (its
        ``xfrc_applied`` row; view)."""
        self._ball()
        return self.data.xfrc_applied[self.ball_body]

    def foot_normal_forces(self) -> np.ndarray:
        """Normal contact force on each foot (4,), N (touch sensors)."""
        return self.data.sensordata[self.foot_touch_adr]

    def foot_contact_forces(self) -> np.ndarray:
        """Contact force of the ground (and anything else) on each foot (4, 3), world frame, N.

        Loops over the active contacts (for logging and plots; the controller uses the touch sensors).
        """
        m, d = self.model, self.data
        out = np.zeros((4, 3))
        local = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            for leg in range(4):
                g = self.foot_geom[leg]
                if c.geom1 == g or c.geom2 == g:
                    mujoco.mj_contactForce(m, d, i, local)
                    frame = c.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2 (world)
                    f = frame.T @ local[:3]  # force on geom2 from geom1
                    out[leg] += f if c.geom2 == g else -f
        return out

    def reset_standing(self, height_m: float | None = None) -> None:
        """Reset to the standing keyframe (StarlETH: torso 0.41 m), optionally at another torso height."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.stand_key)
        if height_m is not None:
            self.data.qpos[self.root_qpos + 2] = height_m
        mujoco.mj_forward(self.model, self.data)

    # ----------------------------------------------------------------- kinematics
    def leg_inverse_kinematics(self, leg: int, foot_rel_hip_base: np.ndarray | tuple[float, float, float]
                               ) -> tuple[float, float, float]:
        """Joint angles (HAA, HFE, KFE) that put ``leg``'s foot centre at ``foot_rel_hip_base``.

        ``foot_rel_hip_base`` is the foot centre relative to that leg's HAA joint, in the base frame (m).
        Out-of-reach targets are projected onto the workspace (the leg stretches towards them).
        """
        g = self.geometry
        return leg_ik(float(foot_rel_hip_base[0]), float(foot_rel_hip_base[1]), float(foot_rel_hip_base[2]),
                      g.hip_length_m, g.thigh_length_m, g.shank_length_m, float(self.knee_sign[leg]),
                      self.hip_lateral_m[leg])

    def leg_forward_kinematics(self, q_haa: float, q_hfe: float, q_kfe: float, leg: int = 0) -> np.ndarray:
        """Foot centre relative to ``leg``'s abduction joint, base frame (m), for the given joint angles."""
        g = self.geometry
        return np.array(leg_fk(q_haa, q_hfe, q_kfe, g.hip_length_m, g.thigh_length_m, g.shank_length_m,
                               self.hip_lateral_m[leg]))


_LAYOUTS: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {}


def leg_layout(spec: RobotSpec | str | Path | None = None) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """``(right_legs, fore_legs)`` of a robot (default StarlETH: legs 1, 3 and 0, 1), read from its model
    once per process (:attr:`Robot.right_legs`, :attr:`Robot.fore_legs`)."""
    spec = load_robot_spec(spec)
    key = str(spec.folder)
    if key not in _LAYOUTS:
        robot = Robot(load_model(with_ball=False, robot=spec), spec=spec)
        _LAYOUTS[key] = (robot.right_legs, robot.fore_legs)
    return _LAYOUTS[key]


def as_rows(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice where it is an arithmetic progression (indexing with it gives a view),
    else the index array itself (a copy)."""
    idx = np.asarray(index)
    step = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    if step > 0 and np.array_equal(idx, idx[0] + step * np.arange(len(idx))):
        return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return idx


def leg_fk(q1: float, q2: float, q3: float, l0: float, l1: float, l2: float, d: float = 0.0
           ) -> tuple[float, float, float]:
    """Forward kinematics of one leg: abduction about x, then ``d`` sideways and ``l0`` down to the hip
    flexion joint, hip flexion and knee about y (m)."""
    # sagittal plane of the leg (before the abduction): x forward, z up
    xs = -l1 * math.sin(q2) - l2 * math.sin(q2 + q3)
    zs = -l0 - l1 * math.cos(q2) - l2 * math.cos(q2 + q3)
    c, s = math.cos(q1), math.sin(q1)
    return xs, c * d - s * zs, s * d + c * zs


@njit(cache=True)
def leg_ik(x: float, y: float, z: float, l0: float, l1: float, l2: float, knee_sign: float, d: float
           ) -> tuple[float, float, float]:
    """Analytic inverse of :func:`leg_fk`; ``knee_sign`` +1 gives a knee angle <= 0 (knee backward);
    ``d`` the hip flexion joint's signed sideways offset (0 on StarlETH: the code of ``d = 0`` is the
    original one, operation for operation).

    Targets out of reach are projected onto the reachable shell (the leg stretches towards them).
    Compiled (numba, no fast-math: the operations as written), it runs for every position-mode leg at
    400 Hz, called from the serial controller and from the rollout engine's kernels alike.
    """
    r_yz = math.sqrt(y * y + z * z)
    if d == 0.0:
        if r_yz < l0 + 1e-3:
            r_yz = l0 + 1e-3
        q1 = math.atan2(y, -z)
    else:  # the leg's plane is d beside the abduction axis: the foot lies r_yz = sqrt(r^2 - d^2) down in it
        r2 = y * y + z * z - d * d
        r_yz = math.sqrt(r2) if r2 > 0.0 else 0.0
        if r_yz < l0 + 1e-3:
            r_yz = l0 + 1e-3
        q1 = math.atan2(z, y) - math.atan2(-r_yz, d)
    dx, dz = x, l0 - r_yz  # HFE -> foot in the leg plane (the foot lies at height -r_yz)
    d2 = dx * dx + dz * dz
    d_max = (l1 + l2) * 0.999
    d_min = abs(l1 - l2) + 1e-3
    if d2 > d_max * d_max or d2 < d_min * d_min:
        d = math.sqrt(d2) if d2 > 0.0 else 1e-9
        scale = (d_max if d2 > d_max * d_max else d_min) / d
        dx, dz = dx * scale, dz * scale
        d2 = dx * dx + dz * dz
    ck = (d2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    ck = 1.0 if ck > 1.0 else (-1.0 if ck < -1.0 else ck)
    q3 = -knee_sign * math.acos(ck)
    q2 = math.atan2(-dx, -dz) - math.atan2(l2 * math.sin(q3), l1 + l2 * math.cos(q3))
    return q1, q2, q3


def rpy_from_rotation(r: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw), rad, of a rotation matrix world <- body."""
    roll = math.atan2(r[2, 1], r[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw
