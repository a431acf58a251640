"""Fault: the policy node is killed while StarlETH trots at 0.4 m/s (separate processes).

The sim bridge falls back to its IP rule within the stale-foothold timeout, the robot keeps trotting
for 10 s of simulated time without a fall, and a restarted policy node's footholds are taken again.
"""
from __future__ import annotations

import pytest

from elm_footstep.bench.fault_scenarios import policy_killed

pytestmark = pytest.mark.ros


def test_policy_killed_while_trotting_falls_back_to_ip_and_resumes(tmp_path):
    out = policy_killed(tmp_path, speed_mps=0.4, trot_s=10.0)
    f = out.figures
    assert "error" not in f, out.explain()
    assert f["source_after_kill"] == "fallback" and f["fallbacks"] >= 1, out.explain()
    # the IP rule took over within the timeout (+ at most one swing until a leg asks)
    assert 0 < f["fallback_delay_s"] <= f["foothold_timeout_s"] + 0.4, out.explain()
    assert f["falls_total"] == 0, out.explain()
    assert f["distance_m"] >= 0.7 * 0.4 * 10.0, out.explain()
    # nothing arrives from the dead node once what was in flight at the kill has (its count is read from
    # diagnostics a second after the kill; footholds_after_kill also holds those of up to a second before it)
    assert f["footholds_late"] == 0, out.explain()
    assert f["footholds_after_kill"] <= 450, out.explain()
    # the restarted policy node's footholds are taken again (a wait that timed out would be "error")
    assert f["resumed_after_sim_s"] >= 0, out.explain()
