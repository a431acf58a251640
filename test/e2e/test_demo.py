"""The main job end to end (short script, no video): nodes in processes, bag, plots, summary."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from repo_paths import REPO

pytestmark = pytest.mark.ros


def test_short_demo_writes_bag_plots_and_summary(tmp_path):
    out = tmp_path / "demo"
    live = ["--live", "--live-port", "0"] if importlib.util.find_spec("foxglove") else []
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "demo", "--script", "short", "--no-video",
                          "--out", str(out), "--rate", "1.5", *live], cwd=REPO, capture_output=True, text=True,
                         timeout=300)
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
    for topic in ("/odom", "/joint_states", "/gait_state", "/footholds", "/cmd_vel", "/impulse", "/throw_ball", "/clock",
                  "/tf", "/robot_description", "/footholds/swing"):
        assert topics.get(topic, 0) > 0, topics
    # /tf and the URDF decode with rosbags (its own tf2_msgs definition): the robot in the bag
    with AnyReader([Path(summary["bag_path"])]) as reader:
        wanted = [c for c in reader.connections if c.topic in ("/tf", "/robot_description")]
        seen: dict[str, object] = {}
        for conn, _, raw in reader.messages(connections=wanted):
            seen.setdefault(conn.topic, reader.deserialize(raw, conn.msgtype))
            if len(seen) == 2:
                break
    assert '<robot name="starleth">' in seen["/robot_description"].data
    children = {t.child_frame_id for t in seen["/tf"].transforms}
    assert {"base", "heading", "LF_HIP", "RH_SHANK", "LF_FOOT"} <= children
    if live:
        assert "live view: Foxglove" in run.stdout, run.stdout[-2000:]
    assert "[demo] output:" in run.stdout
