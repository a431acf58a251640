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
    assert "error" not in out.figures, out.explain()
    assert out.ok, out.explain()
