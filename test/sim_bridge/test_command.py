"""Velocity command validation (NaN error, clamp with a warning), smoothing; parameter files."""
import logging
import math

import pytest

from sim_bridge.command import VelocityCommand


def test_nan_command_is_an_error():
    cmd = VelocityCommand()
    for bad in ((math.nan, 0, 0), (0, math.inf, 0), (0, 0, -math.inf)):
        with pytest.raises(ValueError, match="not finite"):
            cmd.set(*bad)


def test_out_of_range_command_is_clamped_with_a_warning(caplog):
    cmd = VelocityCommand()
    with caplog.at_level(logging.WARNING, logger="sim_bridge.command"):
        cmd.set(3.0, -1.0, 2.0)
    assert cmd.target == [1.0, -0.3, 0.8]
    assert len([r for r in caplog.records if "clamped" in r.getMessage()]) == 3


def test_command_is_rate_limited():
    cmd = VelocityCommand()
    cmd.set(0.6, 0.0, 0.0)
    for _ in range(40):  # 0.1 s at 400 Hz, 1 m/s^2
        cmd.advance(0.0025)
    assert cmd.current[0] == pytest.approx(0.1)


def test_shipped_parameter_files_equal_the_defaults():
    from sim_bridge.config import default_config_dir, dump_defaults, load_sim_config
    from sim_bridge.simulation import SimConfig

    d = default_config_dir()
    assert load_sim_config(d / "sim.yaml", d / "cost.yaml") == SimConfig()
    sim_text, cost_text = dump_defaults()
    assert (d / "sim.yaml").read_text() == sim_text and (d / "cost.yaml").read_text() == cost_text


def test_unknown_parameter_is_rejected(tmp_path):
    from sim_bridge.config import load_sim_config

    p = tmp_path / "bad.yaml"
    p.write_text("/**:\n  ros__parameters:\n    controller:\n      no_such_gain: 1.0\n")
    with pytest.raises(ValueError, match="no_such_gain"):
        load_sim_config(p)
