"""The robots' MJCFs and their kinematics: mass, keyframe, IK/FK, the controller's analytic Jacobian
(StarlETH's, and Go1's, whose hip flexion joint sits beside the abduction axis)."""
import math

import mujoco
import numpy as np
import pytest

from sim_bridge.robot import Robot, leg_fk, leg_ik, load_model
from sim_bridge.robots import load_robot_spec


@pytest.fixture(scope="module")
def robot():
    return Robot(load_model())


@pytest.fixture(scope="module", params=["starleth", "go1"])
def any_robot(request):
    return Robot(load_model(with_ball=False, robot=request.param), spec=request.param)


def test_model_weighs_26_82_kg(robot):
    assert robot.mass_kg == pytest.approx(26.82, abs=1e-6)
    assert robot.model.body("base").mass[0] == pytest.approx(17.1)


def test_names_and_ranges(robot):
    m = robot.model
    assert robot.legs == ("LF", "RF", "LH", "RH")
    assert robot.joint_names[:3] == ("LF_HAA", "LF_HFE", "LF_KFE")
    assert [m.joint(n).name for n in robot.joint_names] == list(robot.joint_names)
    assert np.allclose(robot.torque_limit_nm, 30.0)
    assert m.opt.timestep <= 0.0025
    assert (robot.right_legs, robot.fore_legs) == ((1, 3), (0, 1))
    for leg, name in enumerate(robot.legs):
        lo, hi = m.joint(f"{name}_KFE").range
        assert (hi == 0.0) if robot.knee_sign[leg] > 0 else (lo == 0.0)  # X configuration, one-sided knees


def test_go1_from_its_folder():
    """Go1's own leg names and order (FR, FL, RR, RL), its published mass, torque limits and pose."""
    r = Robot(load_model(with_ball=True, robot="go1"), spec="go1")
    assert r.legs == ("FR", "FL", "RR", "RL") and r.joint_names[:3] == ("FR_hip_joint", "FR_thigh_joint",
                                                                         "FR_calf_joint")
    assert (r.right_legs, r.fore_legs) == ((0, 2), (0, 1))
    assert r.mass_kg == pytest.approx(13.10, abs=0.01)
    assert r.torque_limit_nm.tolist() == [23.7, 23.7, 35.55] * 4
    assert r.hip_lateral_m == (-0.08, 0.08, -0.08, 0.08) and r.geometry.hip_length_m == 0.0
    r.reset_standing()
    assert np.allclose(r.foot_positions[:, 2], r.geometry.foot_radius_m, atol=1e-4)
    assert np.allclose(r.joint_positions, [0.0, 0.9, -1.8] * 4)
    assert r.ball_position.tolist() == [0.0, 0.0, 30.0]


def test_standing_keyframe_at_0_41_m_with_feet_on_the_ground(robot):
    robot.reset_standing()
    assert robot.base_position[2] == pytest.approx(0.41)
    feet = robot.foot_positions
    assert np.allclose(feet[:, 2], robot.geometry.foot_radius_m, atol=1e-3)
    assert np.allclose(feet[:, :2], robot.hip_positions[:, :2], atol=2e-3)  # feet under the hips


def test_without_ball_the_model_is_the_same_robot():
    r = Robot(load_model(with_ball=False))
    assert not r.has_ball and r.mass_kg == pytest.approx(26.82)
    r.reset_standing()
    assert r.base_position[2] == pytest.approx(0.41)


def test_scenes_include_the_robot_file_and_the_stand_key_parks_the_ball():
    """starleth.xml is the robot alone; the ball scene's 'stand' key (written for the robot's 19 qpos)
    is completed with the ball's qpos0, its parked pose."""
    alone = mujoco.MjModel.from_xml_path(str(load_robot_spec("starleth").folder / "starleth.xml"))
    assert alone.nq == 19 and alone.ngeom == 17 and alone.nlight == 0  # no floor, no ball, no light
    plain, ball = load_model(with_ball=False), load_model(with_ball=True)
    assert (plain.nq, ball.nq) == (19, 26)
    assert np.array_equal(ball.key("stand").qpos[:19], plain.key("stand").qpos)
    assert np.array_equal(ball.key("stand").qpos[19:], ball.qpos0[19:])
    assert ball.qpos0[19:].tolist() == [0.0, 0.0, 30.0, 1.0, 0.0, 0.0, 0.0]
    r = Robot(ball)
    r.reset_standing()
    assert r.ball_position.tolist() == [0.0, 0.0, 30.0]


@pytest.mark.parametrize("knee", [1.0, -1.0])
@pytest.mark.parametrize("geo", [(0.0685, 0.2, 0.215, 0.0), (0.0, 0.213, 0.213, 0.08), (0.0, 0.213, 0.213, -0.08),
                                 (0.03, 0.25, 0.2, 0.05)])
def test_ik_inverts_fk(knee, geo):
    rng = np.random.default_rng(0)
    l0, l1, l2, d = geo
    for _ in range(300):
        q = (rng.uniform(-0.6, 0.6), knee * rng.uniform(-0.3, 1.0), -knee * rng.uniform(0.4, 2.2))
        p = leg_fk(*q, l0, l1, l2, d)
        assert np.allclose(leg_ik(*p, l0, l1, l2, knee, d), q, atol=1e-7)


def test_fk_matches_mujoco(any_robot):
    robot = any_robot
    rng = np.random.default_rng(1)
    d = robot.data
    robot.reset_standing()
    d.qpos[robot.joint_qpos] += rng.uniform(-0.3, 0.3, 12)
    mujoco.mj_kinematics(robot.model, d)
    rot = robot.base_rotation
    for leg in range(4):
        q = d.qpos[robot.joint_qpos[3 * leg:3 * leg + 3]]
        rel = rot.T @ (robot.foot_positions[leg] - robot.hip_positions[leg])
        assert np.allclose(robot.leg_forward_kinematics(*q, leg=leg), rel, atol=1e-9)
        assert np.allclose(robot.leg_inverse_kinematics(leg, rel), q, atol=1e-7)


def test_controller_stance_torques_equal_mujoco_jacobian_transpose(any_robot):
    """The controller's analytic tau = bias - J^T f equals MuJoCo's Jacobian on a tilted torso."""
    from sim_bridge.config import sim_config_for
    from sim_bridge.controller import TrotController

    robot = Robot(any_robot.model, spec=any_robot.spec)
    ctrl = TrotController(robot, sim_config_for(robot.spec).controller)
    d = robot.data
    robot.reset_standing()
    d.qpos[3:7] = (math.cos(0.1), math.sin(0.1) * 0.6, math.sin(0.1) * 0.8, 0.0)  # tilted, yawed torso
    mujoco.mj_forward(robot.model, d)
    ctrl.reset()
    mujoco.mj_step1(robot.model, d)
    ctrl.update(d.time)
    jac = np.zeros((3, robot.model.nv))
    for leg in range(4):
        mujoco.mj_jacSite(robot.model, d, jac, None, int(robot.foot_site[leg]))
        dofs = robot.joint_dof[3 * leg:3 * leg + 3]
        expected = d.qfrc_bias[dofs] - ctrl.foot_force_des[leg] @ jac[:, dofs]
        assert np.allclose(ctrl.torque_command[3 * leg:3 * leg + 3], expected, atol=1e-8)
    assert np.abs(ctrl.foot_force_des[:, 2]).sum() > 0.8 * robot.mass_kg * 9.81  # the QP carried the weight
