"""Fault: the recorder's disk fills while it records (a file-size limit, RLIMIT_FSIZE with SIGXFSZ
ignored: its writes fail with EFBIG, as on a full disk with ENOSPC): it stops by itself, says so,
finishes a bag of what reached the disk, read strictly and counted right, and exits 1. The scenario
of `elm-footstep bench faults --only disk_full`; elm_footstep/nodes/test_record_disk_full.py and
elm_footstep/bags/test_disk_full.py test the same in detail."""
from __future__ import annotations

import pytest

from elm_footstep.bench.fault_scenarios import recorder_disk_full

pytestmark = pytest.mark.ros


def test_recorder_on_a_full_disk_finishes_its_bag_and_exits_1(tmp_path):
    out = recorder_disk_full(tmp_path, limit_bytes=60_000)
    f = out.figures
    assert "error" not in f, out.explain()
    assert f["exit"] == 1 and f["stopped_by_itself"] and f["said_so"], out.explain()
    assert f["readable"] and not f["partial_left"], out.explain()
    assert 0 < f["kept"] == f["metadata_count"] < f["sent"], out.explain()
    assert out.ok, out.explain()
