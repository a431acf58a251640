"""Parameters behave under `ros2 param`: ranges and read_only are declared, a change a node cannot
apply is refused with the reason (rclpy's parameter client against a running node process), and
params files take no QoS overrides (no topic offers QoSOverridingOptions)."""
from __future__ import annotations

import math

import pytest

from elm_footstep.nodes import policy, record, replay, sim, teleop, trainer, viewer
from elm_footstep.nodes.common import NodeSpec, Param, StartupError, check_params_files
from ros_testing import wait_for

SPECS = (sim.SPEC, policy.SPEC, record.SPEC, replay.SPEC, teleop.SPEC, trainer.SPEC, viewer.SPEC)


def test_ranges_are_checked_before_rclpy_and_declared_to_ros():
    p = Param("rate_factor", 1.0, "x", range=(0, math.inf))
    assert p.check(-1.0) == "must be >= 0, got -1.0"
    assert p.check(float("nan")) is not None and p.check(0.0) is None
    assert Param("port", 8765, "x", range=(0, 65535)).check(70000) == "must be in [0, 65535], got 70000"
    d = p.descriptor()
    assert d.read_only and d.floating_point_range[0].from_value == 0.0 and d.floating_point_range[0].to_value == math.inf
    port = Param("port", 8765, "x", range=(0, 65535)).descriptor()
    assert (port.integer_range[0].from_value, port.integer_range[0].to_value) == (0, 65535)
    count = Param("n", 1, "x", range=(1, math.inf)).descriptor()
    assert count.integer_range[0].to_value == 2**63 - 1
    for spec in SPECS:  # every default lies in its own range
        for param in spec.params:
            assert param.check(param.default) is None, (spec.name, param.name)


def test_params_files_take_no_qos_overrides(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("/**:\n  ros__parameters:\n    qos_overrides:\n      /odom:\n        publisher:\n          depth: 5\n")
    spec = NodeSpec("sim_bridge", "sim_bridge", "", sim.PARAMS, "x:y")
    with pytest.raises(StartupError, match="'qos_overrides./odom.publisher.depth': node 'sim_bridge' takes no QoS"):
        check_params_files(spec, ["--ros-args", "--params-file", str(path)])
    path.write_text("/**:\n  ros__parameters:\n    rate_factor: -2.0\n")
    with pytest.raises(StartupError, match="parameter 'rate_factor' must be >= 0, got -2.0"):
        check_params_files(spec, ["--ros-args", "--params-file", str(path)])


@pytest.mark.ros
def test_out_of_range_value_on_the_command_line_fails_at_start(ros):
    _, start, _ = ros
    proc = start("elm_footstep.nodes.sim", "-p", "rate_factor:=-1.0")
    assert proc.wait(60) == 2, proc.output()
    assert "parameter 'rate_factor' must be >= 0, got -1.0" in proc.output()


@pytest.mark.ros
def test_ros2_param_set_of_a_read_only_parameter_is_refused(ros):
    """What `ros2 param set /sim_bridge rate_factor 2.0` does, through rclpy's parameter client: refused
    with a reason (before, it reported success and changed nothing); `describe` shows the descriptor."""
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    ctx, start, _ = ros
    proc = start("elm_footstep.nodes.sim", "-p", "rate_factor:=1.0")
    client = AsyncParameterClient(ctx.node, "sim_bridge")
    wait_for(lambda: proc.proc.poll() is None and client.services_are_ready(), 60, "the sim bridge's parameter services",
             spin=ctx.spin)

    def result(future):
        wait_for(future.done, 20, "the parameter service's answer", spin=ctx.spin)
        return future.result()

    refused = result(client.set_parameters([Parameter("rate_factor", value=2.0)])).results[0]
    assert not refused.successful
    assert "read-only" in refused.reason and "rate_factor" in refused.reason, refused.reason
    assert result(client.get_parameters(["rate_factor"])).values[0].double_value == 1.0
    described = result(client.describe_parameters(["rate_factor", "publish_every_ticks"])).descriptors
    assert described[0].read_only and described[0].floating_point_range[0].from_value == 0.0
    assert described[1].integer_range[0].from_value == 1
    # rclpy's own use_sim_time stays settable
    assert result(client.set_parameters([Parameter("use_sim_time", value=False)])).results[0].successful


def test_a_renamed_parameter_is_refused_with_its_new_name(tmp_path):
    """The sim bridge's momentum budget was ``momentum_budget_nsec`` (N s read as nanoseconds): a params file or a
    ``-p`` with the old name fails at start with the new name, where rclpy would run on the default."""
    old_file = tmp_path / "old.yaml"
    old_file.write_text("/**:\n  ros__parameters:\n    momentum_budget_nsec: 100.0\n")
    with pytest.raises(StartupError, match="'momentum_budget_nsec' was renamed to 'momentum_budget_kgmps'"):
        check_params_files(sim.SPEC, ["--ros-args", "--params-file", str(old_file)])
    with pytest.raises(StartupError, match="'momentum_refill_nsec_per_s' was renamed to 'momentum_refill_kgmps_per_s'"):
        check_params_files(sim.SPEC, ["--ros-args", "-p", "momentum_refill_nsec_per_s:=10.0"])
    new_file = tmp_path / "new.yaml"
    new_file.write_text("/**:\n  ros__parameters:\n    momentum_budget_kgmps: 100.0\n")
    check_params_files(sim.SPEC, ["--ros-args", "--params-file", str(new_file), "-p", "momentum_refill_kgmps_per_s:=10.0"])
    for spec in SPECS:  # an old name is no parameter's current name
        names = {p.name for p in spec.params}
        assert not names & {old for old, _ in spec.renamed_params}
        assert {new for _, new in spec.renamed_params} <= names
