"""StarlETH in MuJoCo: model loading, named indices, analytic leg kinematics and named state access.

Everything that depends on the MJCF's layout (which qpos/qvel slot is which joint, which site is which
foot) is resolved here once, by name, so that the controller can work with precomputed index arrays.
Leg order everywhere: LF, RF, LH, RH (index 0..3); joint order per leg: HAA, HFE, KFE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numba import njit

LEGS: tuple[str, ...] = ("LF", "RF", "LH", "RH")
#: Indices (in LEGS order) of the right legs, RF and RH: the mirror images of the left ones in y.
RIGHT_LEGS: tuple[int, ...] = tuple(i for i, name in enumerate(LEGS) if name[0] == "R")
#: Indices of the fore legs, LF and RF (the hind legs are LH and RH).
FRONT_LEGS: tuple[int, ...] = tuple(i for i, name in enumerate(LEGS) if name[1] == "F")
JOINTS_PER_LEG: tuple[str, ...] = ("HAA", "HFE", "KFE")
JOINT_NAMES: tuple[str, ...] = tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS_PER_LEG)
#: +1 for front legs (knee points backward: KFE <= 0), -1 for hind legs (knee forward: KFE >= 0).
KNEE_SIGN: tuple[float, ...] = (1.0, 1.0, -1.0, -1.0)
STAND_KEYFRAME = "stand"


ASSETS_DIR = Path(__file__).resolve().parent / "assets"


def model_path(with_ball: bool = False) -> Path:
    """Path of a packaged MJCF scene: ``assets/scene.xml`` (StarlETH on the floor) or, ``with_ball``,
    ``assets/scene_ball.xml`` (the same plus the thrown ball). Both include the robot,
    ``assets/starleth.xml``."""
    return ASSETS_DIR / ("scene_ball.xml" if with_ball else "scene.xml")


def load_model(path: str | Path | None = None, with_ball: bool = True) -> mujoco.MjModel:
    """Load a StarlETH scene: the packaged one (:func:`model_path`) unless ``path`` is given, which is
    loaded as it is (``with_ball`` then does not apply).

    ``with_ball=False`` loads the scene without the ball body: ~20 % faster steps for the runs that
    throw no ball.
    """
    return mujoco.MjModel.from_xml_path(str(path if path is not None else model_path(with_ball)))


@dataclass(frozen=True)
class LegGeometry:
    """Segment lengths read from the model (metres), identical for all four legs."""

    hip_length_m: float  # HAA -> HFE, straight down in the zero pose
    thigh_length_m: float  # HFE -> KFE
    shank_length_m: float  # KFE -> foot sphere centre
    foot_radius_m: float


class StarlETH:
    """Named, index-resolved access to a StarlETH ``MjModel``/``MjData`` pair.

    All index arrays are computed once. Accessors return *views* into ``MjData`` where MuJoCo's layout
    allows (no copies); callers that keep a value across steps must copy it.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData | None = None) -> None:
        self.model = model
        self.data = data if data is not None else mujoco.MjData(model)
        m = model
        self.base_body = m.body("base").id
        self.root_qpos = int(m.joint("root").qposadr[0])
        self.root_dof = int(m.joint("root").dofadr[0])
        self.joint_qpos = np.array([m.joint(n).qposadr[0] for n in JOINT_NAMES], dtype=np.intp)
        self.joint_dof = np.array([m.joint(n).dofadr[0] for n in JOINT_NAMES], dtype=np.intp)
        self.actuator = np.array([m.actuator(n).id for n in JOINT_NAMES], dtype=np.intp)
        self._actuator_rows = as_rows(self.actuator)
        self.hip_body = np.array([m.body(f"{leg}_HIP").id for leg in LEGS], dtype=np.intp)
        self.foot_site = np.array([m.site(f"{leg}_foot").id for leg in LEGS], dtype=np.intp)
        self.foot_geom = np.array([m.geom(f"{leg}_foot").id for leg in LEGS], dtype=np.intp)
        self.torso_geom = m.geom("torso").id
        self.floor_geom = m.geom("floor").id
        touch = [m.sensor(f"{leg}_touch") for leg in LEGS]
        self.foot_touch_adr = np.array([s.adr[0] for s in touch], dtype=np.intp)
        self.torso_touch_adr = int(m.sensor("torso_touch").adr[0])
        has_ball = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "ball") >= 0
        self.ball_body = m.body("ball").id if has_ball else -1
        self.ball_qpos = int(m.joint("ball").qposadr[0]) if has_ball else -1
        self.ball_dof = int(m.joint("ball").dofadr[0]) if has_ball else -1
        # HAA positions in the base frame (m), from the model
        self.hip_offset_base = np.array([m.body_pos[b] for b in self.hip_body])
        thigh = m.body("LF_THIGH").id
        shank = m.body("LF_SHANK").id
        self.geometry = LegGeometry(
            hip_length_m=float(-m.body_pos[thigh][2]),
            thigh_length_m=float(-m.body_pos[shank][2]),
            shank_length_m=float(-m.site_pos[self.foot_site[0]][2]),
            foot_radius_m=float(m.geom_size[self.foot_geom[0]][0]),
        )
        robot_bodies = [b for b in range(m.nbody) if b != 0 and b != self.ball_body]
        self.has_ball = has_ball
        self.mass_kg = float(sum(m.body_mass[b] for b in robot_bodies))
        self.torque_limit_nm = np.array([m.actuator_ctrlrange[a][1] for a in self.actuator])
        self.joint_range = np.array([m.jnt_range[m.joint(n).id] for n in JOINT_NAMES])
        self.knee_sign = np.array(KNEE_SIGN)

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
        """Reset to the standing keyframe (torso 0.41 m), optionally at another torso height."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(STAND_KEYFRAME).id)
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
                      g.hip_length_m, g.thigh_length_m, g.shank_length_m, KNEE_SIGN[leg])

    def leg_forward_kinematics(self, q_haa: float, q_hfe: float, q_kfe: float) -> np.ndarray:
        """Foot centre relative to its HAA joint, base frame (m), for the given joint angles."""
        g = self.geometry
        return np.array(leg_fk(q_haa, q_hfe, q_kfe, g.hip_length_m, g.thigh_length_m, g.shank_length_m))


def as_rows(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice where it is an arithmetic progression (indexing with it gives a view),
    else the index array itself (a copy)."""
    idx = np.asarray(index)
    step = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    if step > 0 and np.array_equal(idx, idx[0] + step * np.arange(len(idx))):
        return slice(int(idx[0]), int(idx[-1]) + 1, step)
    return idx


def leg_fk(q1: float, q2: float, q3: float, l0: float, l1: float, l2: float) -> tuple[float, float, float]:
    """Forward kinematics of one leg: HAA about x, then l0 down to HFE, HFE/KFE about y (m)."""
    # sagittal plane of the leg (before HAA rotation): x forward, z up
    xs = -l1 * math.sin(q2) - l2 * math.sin(q2 + q3)
    zs = -l0 - l1 * math.cos(q2) - l2 * math.cos(q2 + q3)
    c, s = math.cos(q1), math.sin(q1)
    return xs, -s * zs, c * zs


@njit(cache=True)
def leg_ik(x: float, y: float, z: float, l0: float, l1: float, l2: float, knee_sign: float
           ) -> tuple[float, float, float]:
    """Analytic inverse of :func:`leg_fk`; ``knee_sign`` +1 gives KFE <= 0 (knee backward).

    Targets out of reach are projected onto the reachable shell (the leg stretches towards them).
    Compiled (numba, no fast-math: the operations as written), it runs for every position-mode leg at
    400 Hz, called from the serial controller and from the rollout engine's kernels alike.
    """
    r_yz = math.sqrt(y * y + z * z)
    if r_yz < l0 + 1e-3:
        r_yz = l0 + 1e-3
    q1 = math.atan2(y, -z)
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
