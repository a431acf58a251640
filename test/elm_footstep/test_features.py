"""The one feature map: messages built from a simulated tick give back exactly the controller's state."""
from __future__ import annotations

import math

import numpy as np
import pytest

from elm_footstep import messages as M
from elm_footstep.features import (FEATURE_NAMES, StateError, mirror_action, mirror_features,
                                   state_from_messages)
from elm_footstep.opelm import SLFN, KernelSet
from elm_footstep.policies import policy_from_model
from elm_footstep.policy import SLFNFootholdPolicy
from sim_bridge.footholds import InvertedPendulumPolicy
from sim_bridge.live import LiveSimulation


def _trotted_and_pushed(config=None, push=(8.0, 6.0)) -> LiveSimulation:
    """2.5 s of trotting at 0.4 m/s turning at 0.25 rad/s, a push, 75 ms more."""
    live = LiveSimulation(config, command_timeout_s=0.0)
    live.set_command(0.4, 0.0, 0.25)
    for _ in range(1000):
        live.step()
    live.push(*push)
    for _ in range(30):
        live.step()
    return live


@pytest.fixture(scope="module")
def trotting():
    return _trotted_and_pushed()


def test_messages_reproduce_the_controllers_features(trotting):
    live = trotting
    snap = live.snapshot()
    ctrl = live.sim.controller
    cmd = tuple(ctrl.command.current)
    st = state_from_messages(M.odometry(snap), M.gait_state(snap), cmd)
    ref = ctrl.state
    for leg in range(4):
        np.testing.assert_allclose(st.features(leg), ref.features(leg), rtol=0, atol=1e-9,
                                   err_msg=f"leg {leg}: " + ", ".join(FEATURE_NAMES))
    np.testing.assert_allclose(st.hip_position_world, ref.hip_position_world, atol=1e-9)
    np.testing.assert_allclose(st.hip_velocity_world, ref.hip_velocity_world, atol=1e-6)
    assert st.yaw_rad == pytest.approx(ref.yaw_rad, abs=1e-9)
    assert st.stance_duration_s == pytest.approx(ref.stance_duration_s, rel=1e-9)
    ip = InvertedPendulumPolicy()
    for leg in range(4):
        np.testing.assert_allclose(ip.foothold(st, leg), ip.foothold(ref, leg), atol=1e-6)


def test_messages_of_another_robot_reproduce_its_controllers_features_and_footholds():
    """Go1's messages (its leg names FR, FL, RR, RL; its hips, gait timing and right legs) read through
    its RobotFrame give its controller's features and IP footholds; the policy node's raw reader and
    state answerer do the same; StarlETH's frame refuses Go1's leg names."""
    from rclpy.serialization import serialize_message

    from elm_footstep.features import StateError, robot_frame
    from elm_footstep.nodes.policy import StateAnswerer
    from sim_bridge.config import sim_config_for

    live = _trotted_and_pushed(sim_config_for("go1"), (4.0, 3.0))
    snap, ctrl = live.snapshot(), live.sim.controller
    cmd = tuple(ctrl.command.current)
    frame = robot_frame("go1")
    st = state_from_messages(M.odometry(snap), M.gait_state(snap), cmd, frame=frame)
    ref = ctrl.state
    assert list(M.gait_state(snap).name) == ["FR", "FL", "RR", "RL"] and st.right_legs == (0, 2)
    ip = InvertedPendulumPolicy()
    for leg in range(4):
        np.testing.assert_allclose(st.features(leg), ref.features(leg), rtol=0, atol=1e-9)
        np.testing.assert_allclose(ip.foothold(st, leg), ip.foothold(ref, leg), atol=1e-6)
    assert st.stance_duration_s == pytest.approx(ref.stance_duration_s, rel=1e-9)
    reader, answerer = M.StateFieldReader(frame.legs), StateAnswerer(ip, frame)
    odom, gait = reader.odom(serialize_message(M.odometry(snap))), reader.gait(serialize_message(M.gait_state(snap)))
    _, answered = answerer.answer(st.time_s, odom, gait, cmd)
    np.testing.assert_allclose(answerer.xy, [ip.foothold(ref, leg) for leg in range(4)], atol=1e-6)
    assert answered.right_legs == (0, 2)
    with pytest.raises(StateError, match="leg names must be"):
        state_from_messages(M.odometry(snap), M.gait_state(snap), cmd)  # read as StarlETH's


@pytest.mark.parametrize("field, value, match", [
    ("twist.twist.linear.x", float("nan"), "NaN or inf"),
    ("pose.pose.position.z", float("inf"), "NaN or inf"),
    ("pose.pose.orientation.w", 0.0, "unit quaternion|NaN"),
])
def test_bad_odometry_is_rejected(trotting, field, value, match):
    snap = trotting.snapshot()
    odom = M.odometry(snap)
    obj = odom
    parts = field.split(".")
    for part in parts[:-1]:
        obj = getattr(obj, part)
    if field.endswith("orientation.w"):
        odom.pose.pose.orientation.x = odom.pose.pose.orientation.y = odom.pose.pose.orientation.z = 0.0
    setattr(obj, parts[-1], value)
    with pytest.raises(StateError, match=match):
        state_from_messages(odom, M.gait_state(snap), (0.4, 0.0, 0.0))


def test_bad_gait_state_and_command_are_rejected(trotting):
    snap = trotting.snapshot()
    odom = M.odometry(snap)
    gait = M.gait_state(snap)
    gait.name = ["LF", "RF", "LH", "XX"]
    with pytest.raises(StateError, match="leg names"):
        state_from_messages(odom, gait, (0.0, 0.0, 0.0))
    gait = M.gait_state(snap)
    gait.position = [0.1, 0.2]
    with pytest.raises(StateError, match="4 legs"):
        state_from_messages(odom, gait, (0.0, 0.0, 0.0))
    with pytest.raises(StateError, match="command"):
        state_from_messages(odom, M.gait_state(snap), (float("nan"), 0.0, 0.0))


def test_mirror_is_an_involution_and_flips_the_lateral_quantities():
    x = np.arange(1.0, 13.0)
    for leg in range(4):
        np.testing.assert_array_equal(mirror_features(mirror_features(x, leg), leg), x)
    xr = mirror_features(x, 1)
    flipped = [i for i in range(12) if xr[i] != x[i]]
    assert [FEATURE_NAMES[i] for i in flipped] == ["base_vy_body_mps", "base_wx_body_radps", "base_wz_body_radps",
                                                 "roll_rad", "command_wz_radps"]
    np.testing.assert_array_equal(mirror_action(np.array([0.1, 0.2]), 3), [0.1, -0.2])
    np.testing.assert_array_equal(mirror_action(np.array([0.1, 0.2]), 2), [0.1, 0.2])


def test_slfn_policy_mirrors_right_legs(trotting):
    """A model of the IP rule's lateral term is odd in v_y: left and right legs mirror each other."""
    d = 12
    lin = np.arange(d)
    beta = np.zeros((d, 2))
    beta[1, 1] = 0.5  # a_y = 0.5 * v_y (z-units = raw here)
    beta[0, 0] = 0.3
    model = SLFN(KernelSet(lin, np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 beta, np.zeros(2), np.zeros(d), np.ones(d), np.zeros(2), np.ones(2))
    pol = SLFNFootholdPolicy(model)
    st = trotting.sim.controller.state
    vx, vy = st.base_linear_velocity_body[:2]
    np.testing.assert_allclose(pol.foothold(st, 0), np.clip([0.3 * vx, 0.5 * vy], -0.25, 0.25), atol=1e-6)
    # right leg: features mirrored (v_y -> -v_y), output mirrored back: same a_y sign convention
    np.testing.assert_allclose(pol.foothold(st, 1), np.clip([0.3 * vx, 0.5 * vy], -0.25, 0.25), atol=1e-6)
    with pytest.raises(ValueError, match="12 features to 2 outputs"):
        SLFNFootholdPolicy(SLFN(KernelSet(np.arange(3), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)),
                                          np.zeros(0)), np.zeros((3, 2)), np.zeros(2), np.zeros(3), np.ones(3),
                                np.zeros(2), np.ones(2)))


def test_slfn_policy_adds_the_ip_rule_to_a_correction_model(trotting):
    """A model whose card says target = ip_correction outputs the correction; the policy adds the IP rule."""
    d = 12
    bias = np.array([0.02, 0.03])  # a constant correction (left-leg frame): the output's mean
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), bias, np.ones(2))
    st = trotting.sim.controller.state
    ip = InvertedPendulumPolicy()
    model.card = {"target": "ip_correction"}
    pol = SLFNFootholdPolicy(model, ip)
    np.testing.assert_allclose(pol.foothold(st, 0), ip.foothold(st, 0) + bias, atol=1e-6)
    np.testing.assert_allclose(pol.foothold(st, 1), ip.foothold(st, 1) + bias * [1, -1], atol=1e-6)  # mirrored
    model.card = {}  # no entry: the paper's direct mapping
    np.testing.assert_allclose(SLFNFootholdPolicy(model).foothold(st, 0), bias, atol=1e-6)
    model.card = {"target": "torques"}
    with pytest.raises(ValueError, match="target 'torques'"):
        SLFNFootholdPolicy(model)


def test_slfn_policy_adds_the_cards_base_rule_to_a_base_correction_model(trotting, tmp_path):
    """target = base_correction: the policy adds the footholds of the rule the card's base_rule names
    (fore and hind legs offset apart, which one shared model could not output); a card without a usable
    base_rule is refused, and load_policy names the file."""
    from sim_bridge import stance_rule

    from elm_footstep.opelm import ModelFileError, save_model
    from elm_footstep.policies import load_policy, make_policy, stance_name

    d = 12
    bias = np.array([0.02, 0.03])
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), bias, np.ones(2))
    st = trotting.sim.controller.state
    numbers = (0.18, 0.015, -0.025, 0.9, 0.85)
    spec = stance_name(numbers)
    assert spec == "ip-stance:0.18:0.015:-0.025:0.9:0.85"
    rule = stance_rule(*numbers)
    model.card = {"target": "base_correction", "base_rule": spec}
    pol = policy_from_model(model)
    for leg, sign in ((0, 1), (1, -1), (2, 1), (3, -1)):
        np.testing.assert_allclose(pol.foothold(st, leg), rule.foothold(st, leg) + bias * [1, sign], atol=1e-6)
    four = pol.footholds(st)
    np.testing.assert_allclose(four, [pol.foothold(st, leg) for leg in range(4)], atol=1e-6)
    assert four[0, 0] - InvertedPendulumPolicy(0.9).foothold(st, 0)[0] > four[2, 0] - InvertedPendulumPolicy(0.9).foothold(st, 2)[0]
    for card, fault in (({"target": "base_correction"}, "names no base_rule"),
                        ({"target": "base_correction", "base_rule": "ip-random:0.03"}, "an ip or ip-stance rule"),
                        ({"target": "base_correction", "base_rule": "ip-stance:0.1:0:0:1"}, "4 arguments"),
                        ({"target": "base_correction", "base_rule": "ip-stance:0.1:0:0:1:x"}, "could not convert"),
                        ({"target": "base_correction", "base_rule": "ip-stance:0.9:0:0:1:1"}, "outward_m")):
        model.card = card
        with pytest.raises(ValueError, match=fault):
            policy_from_model(model)
        with pytest.raises(ValueError, match="needs the policy its outputs are added to"):
            SLFNFootholdPolicy(model)  # a correction model alone
    path = save_model(model, tmp_path / "bad_base.slfn")
    with pytest.raises(ModelFileError, match="bad_base.slfn: .*outward_m"):
        load_policy(path)
    with pytest.raises(ValueError, match="5 numbers"):
        stance_name((0.1, 0.0))
    assert isinstance(make_policy("ip-stance:0:0:0:1.1:1.1").base, InvertedPendulumPolicy)


def test_four_legs_at_once_equal_leg_by_leg(trotting):
    """``footholds`` (the policy node's path: one model evaluation for the four legs) gives what
    ``foothold`` gives leg by leg, for the shipped correction model, a direct model and the IP rule."""
    from elm_footstep.opelm import load_model
    from elm_footstep.nodes.policy import shipped_model

    st = trotting.sim.controller.state
    shipped = load_model(shipped_model())
    direct = load_model(shipped_model())
    direct.card = {}
    for pol in (policy_from_model(shipped), SLFNFootholdPolicy(direct), InvertedPendulumPolicy()):
        out = np.full((4, 2), np.nan)
        got = pol.footholds(st, out=out)
        assert got is out
        want = np.array([pol.foothold(st, leg) for leg in range(4)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)  # a float32 model: gemm vs gemv rounding
        assert np.ptp(want[:, 1]) > 1e-4  # the legs differ: a mix-up of legs would show
    with pytest.raises(ValueError, match="shape"):
        shipped.predict_rows(np.zeros((4, 11)))


def test_footholds_message_round_trip_and_validation():
    xy = np.array([[0.1, 0.02], [0.1, -0.02], [0.05, 0.0], [-0.03, 0.01]])
    msg = M.footholds(xy, 3.25)
    back, stamp = M.footholds_from_msg(msg)
    np.testing.assert_array_equal(back, xy)
    assert stamp == pytest.approx(3.25)
    msg.poses.pop()
    with pytest.raises(ValueError, match="4 poses"):
        M.footholds_from_msg(msg)
    msg = M.footholds(xy, 1.0)
    msg.poses[2].position.x = math.nan
    with pytest.raises(ValueError, match="NaN"):
        M.footholds_from_msg(msg)
    msg = M.footholds(xy, 1.0, frame_id="map")
    with pytest.raises(ValueError, match="frame"):
        M.footholds_from_msg(msg)


def test_serialised_footholds_are_rclpys_serialisation_of_the_message():
    """The policy node publishes FootholdsPayload bytes: what rclpy makes of footholds() (its padding
    bytes aside, which rclpy leaves as they were in memory), read back by rclpy as that message."""
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message, serialize_message

    rng = np.random.default_rng(3)
    writer = M.FootholdsPayload()
    for t_s in (0.0, 0.0025, 3.25, 1e5 + 0.9999999996, *rng.uniform(0, 1e4, 50)):
        xy = rng.normal(scale=0.2, size=(4, 2))
        data = writer.payload(xy, t_s)
        assert data == serialize_message(M.footholds(xy, t_s))  # "heading": a layout without padding
        back, stamp = M.footholds_from_msg(deserialize_message(data, PoseArray))
        np.testing.assert_array_equal(back, xy)
        assert stamp == pytest.approx(t_s, abs=1e-9)
    other = M.FootholdsPayload(frame_id="a_longer_frame_name")  # 4 bytes of padding before the poses
    data = other.payload(xy, 2.0)
    assert len(data) == len(serialize_message(M.footholds(xy, 2.0, frame_id="a_longer_frame_name")))
    assert deserialize_message(data, PoseArray) == M.footholds(xy, 2.0, frame_id="a_longer_frame_name")


def test_tick_payloads_are_the_serialisation_of_each_state_message(trotting):
    """The sim bridge node publishes, and the trainer's bags store, TickPayload bytes: for snapshots of a
    trotting robot (and of Go1), each is byte for byte the bag codec's encoding of the message builder's
    message, with the frames asked for, and rclpy reads it back as that message."""
    from rclpy.serialization import deserialize_message

    from elm_footstep.bags.cdr import codec_for
    from elm_footstep.bags.msgtypes import message_class, message_definition, type_name_of
    from sim_bridge.config import sim_config_for

    def encode(msg):
        name = type_name_of(msg)
        return codec_for(name, message_definition(name)).encode(msg)

    frames = {"clock": {}, "gait_state": {}, "joint_state": {"frame_id": "trunk"},
              "imu": {"frame_id": "imu_link"}, "odometry": {"odom_frame": "world", "base_frame": "trunk"}}
    builders = {kind: build for kind, (build, _) in M.TICK_MESSAGES.items()}
    for live in (trotting, _trotted_and_pushed(sim_config_for("go1"), (4.0, 3.0))):
        payloads = {kind: M.TickPayload(kind, live.snapshot(), **frames[kind]) for kind in M.TICK_MESSAGES}
        for k in range(12):
            snap = live.snapshot()
            for kind, payload in payloads.items():
                msg = builders[kind](snap, **frames[kind])
                data = payload.payload(snap)
                assert data == encode(msg), kind
                assert deserialize_message(data, message_class(payload.type_name)) == msg, kind
            for _ in range(7):
                live.step()
    with pytest.raises(ValueError, match="joint or leg names"):  # a snapshot of another robot
        payloads["odometry"].payload(trotting.snapshot())


def test_payload_template_refuses_what_it_cannot_refill():
    """A number the builder transforms, or one that is not a float64 field, is found at construction
    (RuntimeError); a stamp no Time carries is a ValueError that changes nothing."""
    from rclpy.serialization import deserialize_message
    from geometry_msgs.msg import PoseArray

    with pytest.raises(RuntimeError, match="differs|float64"):
        M.PayloadTemplate(lambda v: M.footholds(2.0 * v, 0.0), 8)
    with pytest.raises(RuntimeError, match="float64"):  # the last of the 8 numbers is not in the message
        M.PayloadTemplate(lambda v: M.footholds(np.r_[v[:7], 0.5], 0.0), 8)
    template = M.PayloadTemplate(lambda v: M.footholds(v, 0.0), 8)
    before = template.payload(np.arange(8.0), 3, 4)
    with pytest.raises(ValueError, match="does not fit"):
        template.payload(np.ones(8), 2**31, 0)
    with pytest.raises(ValueError, match="4 numbers for a template of 8"):
        template.payload(np.ones(4), 3, 4)
    assert template.payload(np.arange(8.0), 3, 4) == before
    assert deserialize_message(before, PoseArray) == M.footholds(np.arange(8.0), 3.000000004)
