"""The StarlETH MJCF and its kinematics: mass, keyframe, IK/FK, the controller's analytic Jacobian."""
import math

import mujoco
import numpy as np
import pytest

from sim_bridge.robot import JOINT_NAMES, KNEE_SIGN, LEGS, StarlETH, leg_fk, leg_ik, load_model


@pytest.fixture(scope="module")
def robot():
    return StarlETH(load_model())


def test_model_weighs_26_82_kg(robot):
    assert robot.mass_kg == pytest.approx(26.82, abs=1e-6)
    assert robot.model.body("base").mass[0] == pytest.approx(17.1)


def test_names_and_ranges(robot):
    m = robot.model
    assert [m.joint(n).name for n in JOINT_NAMES] == list(JOINT_NAMES)
    assert np.allclose(robot.torque_limit_nm, 30.0)
    assert m.opt.timestep <= 0.0025
    for leg, name in enumerate(LEGS):
        lo, hi = m.joint(f"{name}_KFE").range
        assert (hi == 0.0) if KNEE_SIGN[leg] > 0 else (lo == 0.0)  # X configuration, one-sided knees


def test_standing_keyframe_at_0_41_m_with_feet_on_the_ground(robot):
    robot.reset_standing()
    assert robot.base_position[2] == pytest.approx(0.41)
    feet = robot.foot_positions
    assert np.allclose(feet[:, 2], robot.geometry.foot_radius_m, atol=1e-3)
    assert np.allclose(feet[:, :2], robot.hip_positions[:, :2], atol=2e-3)  # feet under the hips


def test_without_ball_the_model_is_the_same_robot():
    r = StarlETH(load_model(with_ball=False))
    assert not r.has_ball and r.mass_kg == pytest.approx(26.82)
    r.reset_standing()
    assert r.base_position[2] == pytest.approx(0.41)


def test_scenes_include_the_robot_file_and_the_stand_key_parks_the_ball():
    """starleth.xml is the robot alone; the ball scene's 'stand' key (written for the robot's 19 qpos)
    is completed with the ball's qpos0, its parked pose."""
    from sim_bridge.robot import ASSETS_DIR

    alone = mujoco.MjModel.from_xml_path(str(ASSETS_DIR / "starleth.xml"))
    assert alone.nq == 19 and alone.ngeom == 17 and alone.nlight == 0  # no floor, no ball, no light
    plain, ball = load_model(with_ball=False), load_model(with_ball=True)
    assert (plain.nq, ball.nq) == (19, 26)
    assert np.array_equal(ball.key("stand").qpos[:19], plain.key("stand").qpos)
    assert np.array_equal(ball.key("stand").qpos[19:], ball.qpos0[19:])
    assert ball.qpos0[19:].tolist() == [0.0, 0.0, 30.0, 1.0, 0.0, 0.0, 0.0]
    r = StarlETH(ball)
    r.reset_standing()
    assert r.ball_position.tolist() == [0.0, 0.0, 30.0]


@pytest.mark.parametrize("knee", [1.0, -1.0])
def test_ik_inverts_fk(knee):
    rng = np.random.default_rng(0)
    geo = (0.0685, 0.2, 0.215)
    for _ in range(300):
        q = (rng.uniform(-0.6, 0.6), knee * rng.uniform(-0.3, 1.0), -knee * rng.uniform(0.4, 2.2))
        p = leg_fk(*q, *geo)
        assert np.allclose(leg_ik(*p, *geo, knee), q, atol=1e-7)


def test_fk_matches_mujoco(robot):
    rng = np.random.default_rng(1)
    d = robot.data
    robot.reset_standing()
    d.qpos[robot.joint_qpos] += rng.uniform(-0.3, 0.3, 12)
    mujoco.mj_kinematics(robot.model, d)
    rot = robot.base_rotation
    for leg in range(4):
        q = d.qpos[robot.joint_qpos[3 * leg:3 * leg + 3]]
        rel = rot.T @ (robot.foot_positions[leg] - robot.hip_positions[leg])
        assert np.allclose(robot.leg_forward_kinematics(*q), rel, atol=1e-9)


def test_controller_stance_torques_equal_mujoco_jacobian_transpose():
    """The controller's analytic tau = bias - J^T f equals MuJoCo's Jacobian on a tilted torso."""
    from sim_bridge.controller import TrotController

    robot = StarlETH(load_model(with_ball=False))
    ctrl = TrotController(robot)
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
    assert np.abs(ctrl.foot_force_des[:, 2]).sum() > 200.0  # the QP carried the weight
