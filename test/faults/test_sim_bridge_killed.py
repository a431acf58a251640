"""Fault: the sim bridge is killed under a policy node that runs on simulated time (separate processes).

The policy node reports the stale state (log and /diagnostics, on the wall clock although /clock
has stopped), publishes no foothold from then on, and answers a restarted sim bridge (whose time
starts again at zero) without being restarted itself.
"""
from __future__ import annotations

import pytest

from elm_footstep.bench.fault_scenarios import sim_bridge_killed

pytestmark = pytest.mark.ros


def test_sim_bridge_killed_policy_reports_stale_and_resumes(tmp_path):
    out = sim_bridge_killed(tmp_path, state_timeout_s=0.5)
    f = out.figures
    assert "error" not in f, out.explain()
    assert f["stale_logged"] and f["stale_events"] >= 1, out.explain()
    assert f["footholds_after_timeout"] == 0, out.explain()
    # the policy process answered the restarted sim bridge without being restarted itself
    assert f["resumed"] and f["policy_restarts"] == 0, out.explain()
