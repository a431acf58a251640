"""The main job end to end (short script, no video): nodes in processes, bag, plots, summary."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from repo_paths import REPO

pytestmark = pytest.mark.ros


def test_short_demo_writes_bag_plots_and_summary(tmp_path):
    out = tmp_path / "demo"
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "demo", "--script", "short", "--no-video",
                          "--out", str(out), "--rate", "1.5"], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    for key in ("distance_m", "falls", "footholds_received", "policy_latency_us_p50", "bag_path"):
        assert key in summary
    # the 4 kg ball at 6 m/s (24 N s) is at the edge of what the IP rule survives: a fall (and the
    # bridge's reset) must be counted, not crash the run
    assert summary["falls"] in (0, 1)
    assert summary["pushes"] == 1 and summary["balls"] == 1
    assert summary["distance_m"] > 0.8 * 0.4 * 3.5  # at least the walk up to the ball (1 s stand, 0.4 m/s)
    assert summary["footholds_received"] > 500
    for png in ("velocity_tracking.png", "footholds.png", "disturbances.png"):
        assert (out / png).stat().st_size > 10_000
    # the bag reads with the independent reader, with the online topics in it
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(summary["bag_path"])]) as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    for topic in ("/odom", "/joint_states", "/gait_state", "/footholds", "/cmd_vel", "/impulse", "/throw_ball", "/clock"):
        assert topics.get(topic, 0) > 0, topics
    assert "[demo] output:" in run.stdout
