"""Fault: a recorder taking a 1 kHz stream is stopped with SIGINT and SIGTERM at random moments,
start-up included (separate processes): it leaves no bag, or a finished one whose metadata.yaml and
MCAP summary agree with the messages in it; never a partial bag."""
from __future__ import annotations

import signal

import pytest

from elm_footstep.bench.fault_scenarios import recorder_signalled

pytestmark = pytest.mark.ros


@pytest.mark.parametrize("seed", [0, 1])
def test_recorder_signalled_at_random_moments_finishes_its_bag(tmp_path, seed):
    out = recorder_signalled(tmp_path, (signal.SIGINT, signal.SIGTERM), seed=seed)
    f = out.figures
    assert "error" not in f, out.explain()
    for sig in ("SIGINT", "SIGTERM"):
        assert f[f"{sig}_exit"] is not None, out.explain()  # it ended within 30 s of the signal
        assert not f[f"{sig}_partial_left"], out.explain()  # never a partial bag
        if f[f"{sig}_bag"]:  # a bag (else signalled before it made one): finished, exit 0, counts agree
            assert f[f"{sig}_exit"] == 0 and f[f"{sig}_finished"] and not f[f"{sig}_damaged"], out.explain()
            assert f[f"{sig}_metadata_count"] == f[f"{sig}_summary_count"] == f[f"{sig}_messages"], out.explain()
