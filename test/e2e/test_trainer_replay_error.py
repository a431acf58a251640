"""One feature map, proven end to end: a held-out training bag replayed (replay node) into the policy
node running the model fitted from the other bags (separate processes, over DDS) gives footholds
whose error against the bag's optimised footholds matches the offline test error of the same model
on the same bag (``trainer.dataset.bag_tuples`` → ``SLFN.predict``) within 10 %."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ros_testing import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_replayed_held_out_bag_reproduces_the_offline_error(ros, tmp_path):
    from geometry_msgs.msg import PoseArray

    from elm_footstep.features import mirror_action
    from elm_footstep.opelm import load_model
    from elm_footstep.trainer import load_preset, train
    from elm_footstep.trainer.dataset import bag_tuples
    from elm_footstep.trainer.fit import foothold_errors_mm

    camp = tmp_path / "campaign"
    summary = train(load_preset("tiny"), camp, seed=3, workers=1)
    held_out = [camp / "bags" / name for name in summary["dataset_test_bag_names"].split("; ")]
    bag = held_out[0]
    model_path = camp / "model.slfn"
    model = load_model(model_path)
    from elm_footstep.policies import card_base

    # window tuples, right legs mirrored onto the left (with the base rule's footholds if the model learned
    # the corrections to one)
    offline = bag_tuples(bag, base_rule=card_base(model.card) if "base_rule" in model.card else None)
    assert len(offline.X) > 50

    ctx, start, _env = ros
    got: dict[int, np.ndarray] = {}

    def on_footholds(m):
        got[m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec] = np.array(
            [[p.position.x, p.position.y] for p in m.poses])
    ctx.node.create_subscription(PoseArray, "footholds", on_footholds, 1000)
    start("elm_footstep.nodes.policy", "-p", f"model:={model_path}")
    wait_for(lambda: ctx.node.count_publishers("footholds") >= 1, 60, "the policy node's publisher", ctx.spin)
    ctx.spin(1.0)  # discovery is one-sided: let the footholds connection match both ways
    # the states and the command only: the bag's own /footholds are the optimised ones we compare with
    replay = start("elm_footstep.nodes.replay", "-p", f"bag:={bag}", "-p", "topics:=['/odom', '/gait_state', '/cmd_vel']",
                   "-p", "rate:=0.2", "-p", "wait_for_subscribers_s:=30.0", "-p", "delay_s:=1.5")
    wait_for(lambda: replay.proc.poll() is not None, 240, "the replay to finish", ctx.spin)
    ctx.spin(1.5)

    rows = [i for i, s in enumerate(offline.stamp_ns) if int(s) in got]
    # the policy node answers the newest state (keep-last queues): on a loaded machine it skips some;
    # the comparison needs enough answered ones, not all
    assert len(rows) >= min(200, 0.5 * len(offline.X)), f"{len(rows)} of {len(offline.X)} window tuples answered"
    idx = np.array(rows)
    replayed = np.array([mirror_action(got[int(offline.stamp_ns[i])][offline.leg[i]], int(offline.leg[i]))
                         for i in idx])
    target = offline.a[idx]
    err_online = float(np.sqrt(np.mean(foothold_errors_mm(replayed, target) ** 2)))
    predicted = model.predict(offline.X[idx])
    if model.card.get("target") == "ip_correction":  # the model learned the correction to the IP rule
        predicted = predicted + offline.a_ip[idx]
    elif model.card.get("target") == "base_correction":  # ... to the card's base rule
        predicted = predicted + offline.a_base[idx]
    err_offline = float(np.sqrt(np.mean(foothold_errors_mm(predicted, target) ** 2)))
    report = {"bag": bag.name, "tuples": int(idx.size), "online_rmse_mm": err_online, "offline_rmse_mm": err_offline}
    (tmp_path / "errors.json").write_text(json.dumps(report))
    print(report)  # shown with pytest -s
    assert err_offline > 0.0
    assert abs(err_online - err_offline) <= 0.10 * err_offline, report
