"""Fault: cmd_vel publishers come and go, then two flood at 1 kHz with flapping, out-of-range and
NaN/inf commands (separate processes). The command the controller follows stays within the limits
and the rate limits, decays to zero when all go silent, and the policy node keeps answering."""
from __future__ import annotations

import pytest

from elm_footstep.bench.fault_scenarios import cmd_vel_chaos

pytestmark = pytest.mark.ros


def test_cmd_vel_publishers_come_and_go_and_flood(tmp_path):
    out = cmd_vel_chaos(tmp_path, flood_s=2.0, rate_hz=1000.0)
    f = out.figures
    assert "error" not in f, out.explain()
    assert f["applied_samples"] > 100, out.explain()
    assert f["applied_max_over_limit"] <= 1.0 + 1e-9, out.explain()
    assert f["applied_max_over_rate_limit"] <= 1.0 + 1e-6, out.explain()
    assert f["applied_final"] < 1e-9, out.explain()
    assert f["rejected_commands"] > 0, out.explain()  # the NaN/inf ones, counted
    assert f["footholds_during_flood"] > 0, out.explain()  # the policy node kept answering states
    assert f["sim_bridge_alive"], out.explain()
