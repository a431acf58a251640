"""Fault: a recorder-format bag cut at random byte offsets (a recorder killed mid-write): the reader
returns exactly the complete messages before the cut and names the file and where the damage
starts; the trainer's dataset uses the tuples before the damage and names it."""
from __future__ import annotations

from elm_footstep.bench.fault_scenarios import truncated_bags


def test_bag_cut_at_random_offsets(tmp_path):
    out = truncated_bags(tmp_path, offsets=25, seed=7)
    assert out.figures["messages"] > 1000
    assert out.figures["worst_messages_lost"] == 0, out.explain()
    assert out.ok, out.explain()
