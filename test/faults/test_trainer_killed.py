"""Fault: the trainer (tiny preset, through the CLI) SIGKILLed at random moments, for several seeds,
then restarted: the campaign completes, every bag on disk is readable, none is duplicated and no
finished case is lost or re-run. (elm_footstep/trainer/test_campaign.py checks one kill in detail: results,
summary, model, rosbags.)"""
from __future__ import annotations

import pytest

from elm_footstep.bench.fault_scenarios import trainer_killed

pytestmark = pytest.mark.slow


def test_trainer_killed_at_random_moments_completes(tmp_path):
    out = trainer_killed(tmp_path, seeds=(11, 12), kills_per_seed=2, max_kill_s=12.0)
    assert out.injected >= 2, out.explain()
    assert out.ok, out.explain()
    for seed in (11, 12):
        assert out.figures[f"seed{seed}_cases"] == 4, out.explain()
