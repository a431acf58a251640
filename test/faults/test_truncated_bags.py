"""Fault: a recorder-format bag cut at random byte offsets (a recorder killed mid-write): the reader
returns exactly the complete messages before the cut and names the file and where the damage
starts; the trainer's dataset uses the tuples before the damage and names it."""
from __future__ import annotations

from elm_footstep.bench.fault_scenarios import truncated_bags
from elm_footstep.trainer import bag_tuples


def test_bag_cut_at_random_offsets(tmp_path):
    out = truncated_bags(tmp_path, offsets=25, seed=7)
    f = out.figures
    assert f["cuts"] == out.injected == 25 and f["messages"] > 1000, out.explain()
    # every cut: read without an exception, exactly the messages whose records end before the cut (in
    # order, unaltered), the damage named with the file and an offset at or before the cut, and the
    # dataset's tuples a prefix of the intact bag's with the damage named
    assert f["cuts_read"] == 25, out.explain()
    assert f["cuts_exact_prefix"] == 25 and f["worst_messages_lost"] == 0, out.explain()
    assert f["cuts_damage_named"] == 25, out.explain()
    assert f["cuts_dataset_prefix"] == 25, out.explain()
    # cut before the state topics' first messages: no tuples, the damage named (found by the bench)
    mcap = next((tmp_path / "intact").glob("*.mcap"))
    early = tmp_path / "early"
    early.mkdir()
    (early / mcap.name).write_bytes(mcap.read_bytes()[:1823])
    part = bag_tuples(early, window_only=False, strict=False)
    assert len(part.X) == 0 and part.damage is not None and str(early / mcap.name) in str(part.damage)
