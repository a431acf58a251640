"""The policy node's ``model`` parameter takes every policy name of ``elm-footstep evaluate --policy``
(resolved by ``make_policy``), not only ``ip`` and model files; a bad name fails at start-up naming
the parameter."""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from elm_footstep.evaluation import make_policy
from elm_footstep.nodes.common import StartupError
from elm_footstep.nodes.policy import resolve_policy, shipped_model
from ros_testing import ros_env, unique_domain_id, wait_for

NAMED = ["ip-base:medium_tuned", "ip-stance:0.18:0.015:-0.025:0.9:0.85", "ip-random:0.03", "ip-wide:0.05",
         "ip-estimated:40:0.15", "ip:1.1:0.25", "trim:0.1:ip", "trim:0.2:0.05:ip-base:medium_tuned",
         "trim:0.2:0.1:0.05:0.03:ip"]


@pytest.mark.parametrize("name", NAMED)
def test_every_evaluate_policy_name_resolves(name):
    policy, what = resolve_policy(name)
    assert type(policy) is type(make_policy(name))
    assert what == f"{name} ({type(policy).__name__})"


def test_ip_empty_and_model_paths_resolve_as_before(tmp_path):
    from dataclasses import replace

    from elm_footstep.opelm import load_model, save_model

    assert resolve_policy("ip")[1] == "the inverted-pendulum rule"
    path = shipped_model()
    if path is not None:  # empty: the shipped model with the velocity trim; a model file: that file alone
        policy, what = resolve_policy("")  # behind its card's quiet rule, its corrections times its card's gain (1)
        gate = "gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85"
        assert what == (f"SLFN model {path} with the velocity trim and its card's quiet rule while undisturbed "
                        f"(trim:0.1:{gate}:{path})")
        assert type(policy).__name__ == "VelocityTrimPolicy" and policy.gain == 0.1
        assert type(policy.base).__name__ == "DisturbanceGatedPolicy"
        assert type(policy.base.base).__name__ == "SLFNFootholdPolicy" and policy.base.base.correction_gain == 1.0
        assert resolve_policy(str(path))[1] == f"SLFN model {path}"
        model = load_model(path)  # a card that names another gain says so
        doubled = save_model(replace(model, card={**model.card, "correction_gain": "2.0"}), tmp_path / "x2.slfn")
        assert resolve_policy(str(doubled))[1] == f"SLFN model {doubled}, its corrections x2 (its card's correction_gain)"


def test_the_robot_parameter_picks_its_shipped_model_and_refuses_another_robots_model():
    """robot:=go1 with no model loads Go1's shipped model (its card says go1), whose states are read with
    Go1's legs; a model of one robot is refused for another; an unknown robot is named."""
    from elm_footstep.nodes.policy import resolve_robot

    policy, what = resolve_policy("", "go1")  # as its card runs it: trimmed, behind its quiet rule's gate
    from sim_bridge import DisturbanceGatedPolicy

    assert isinstance(policy.base, DisturbanceGatedPolicy) and policy.base.base.robot == "go1"
    assert what.startswith(f"SLFN model {shipped_model('go1')} with the velocity trim and its card's quiet rule")
    assert resolve_robot("", policy).legs == ["FR", "FL", "RR", "RL"]
    with pytest.raises(StartupError, match="trained on 'go1'"):
        resolve_robot("starleth", policy)
    starleth, _ = resolve_policy("", "")
    assert starleth.base.base.robot == "starleth" and resolve_robot("", starleth).legs == ["LF", "RF", "LH", "RH"]
    assert resolve_robot("go1", make_policy("ip")).spec.name == "go1"  # a rule runs on any robot
    with pytest.raises(StartupError, match="trained on 'go1'"):  # through any wrapper
        resolve_robot("starleth", make_policy(f"trim:0.1:offset:0.01:0:0:{shipped_model('go1')}"))
    with pytest.raises(StartupError, match="parameter 'robot': unknown robot 'anymal'"):
        resolve_robot("anymal", starleth)


@pytest.mark.parametrize("name, message", [
    ("ip-random:abc", "ip-random:SIGMA_M"),
    ("ip-base:no_such_preset", "unknown preset 'no_such_preset'"),
    ("ip-stance:0.1", "ip-stance:OUTWARD_M"),
    ("trim:0.1:0.2:0.3:ip", "3 numbers before the policy"),
    ("trim:-0.1:ip", "gain must be finite and >= 0"),
    ("trim:0.1:trim:0.1:ip", "a trim around a trim"),
    ("trim:0.1", "trim:GAIN:POLICY"),
    ("walk-nicely", "unknown foothold policy 'walk-nicely'"),
    ("/nonexistent/m.slfn", "no such model file"),
    ("a" * 5000, "parameter 'model'"),
])
def test_bad_names_are_startup_errors_naming_the_parameter(name, message):
    with pytest.raises(StartupError, match="parameter 'model'") as info:
        resolve_policy(name)
    assert message in str(info.value)


def test_bad_name_fails_the_process(tmp_path):
    env = ros_env(unique_domain_id(), tmp_path)
    run = subprocess.run([sys.executable, "-m", "elm_footstep.nodes.policy", "--ros-args", "-p", "model:=ip-random:x"],
                         env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2, run.stderr
    assert "policy: parameter 'model': bad policy 'ip-random:x' (could not convert string to float: 'x'): use ip-random:SIGMA_M" in run.stderr


@pytest.mark.ros
def test_policy_node_runs_a_named_base_policy(ros):
    """``-p model:=ip-base:medium_tuned``: the node logs that policy and answers a state with its footholds."""
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from elm_footstep import messages as M
    from elm_footstep.features import state_from_messages
    from sim_bridge.live import LiveSimulation

    ctx, start, _ = ros
    proc = start("elm_footstep.nodes.policy", "-p", "model:=ip-base:medium_tuned")
    node = ctx.node
    po = node.create_publisher(Odometry, "odom", 10)
    pg = node.create_publisher(JointState, "gait_state", 10)
    got: list = []
    node.create_subscription(PoseArray, "footholds", got.append, 10)
    wait_for(lambda: po.get_subscription_count() > 0 and pg.get_subscription_count() > 0, 30,
             "the policy node to subscribe", ctx.spin)

    live = LiveSimulation()  # real trotting states, as the sim bridge publishes them
    sent: dict = {}
    deadline = time.monotonic() + 20
    while not got:  # discovery may still drop the first states
        assert time.monotonic() < deadline, f"no foothold from the node; its output:\n{proc.output()}"
        for _ in range(40):
            live.step()
        snap = live.snapshot()
        o, g = M.odometry(snap), M.gait_state(snap)
        sent[(o.header.stamp.sec, o.header.stamp.nanosec)] = (o, g)
        pg.publish(g)
        po.publish(o)
        ctx.spin(0.2)
    xy, _ = M.footholds_from_msg(got[0])
    o, g = sent[(got[0].header.stamp.sec, got[0].header.stamp.nanosec)]
    expected = make_policy("ip-base:medium_tuned").footholds(state_from_messages(o, g, (0.0, 0.0, 0.0)))
    np.testing.assert_allclose(xy, expected, atol=1e-9)
    ip = make_policy("ip").footholds(state_from_messages(o, g, (0.0, 0.0, 0.0)))
    assert not np.allclose(xy, ip, atol=1e-3)  # the tuned base, not the IP rule
    wait_for(lambda: "foothold policy: ip-base:medium_tuned (StanceOffsetPolicy)" in proc.output(), 10,
             "the node to log its policy")
