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
    f = out.figures
    assert out.injected == f["seed11_kills"] + f["seed12_kills"] >= 2, out.explain()
    for seed in (11, 12):
        assert f[f"seed{seed}_unreadable_after_kill"] == 0, out.explain()  # after every kill: finished bags only
        assert f[f"seed{seed}_exit"] == 0 and f[f"seed{seed}_bags_readable"], out.explain()  # the last run
        # every case of the tiny preset has exactly one bag and one result, none missing
        assert f[f"seed{seed}_cases"] == f[f"seed{seed}_results"] == 4, out.explain()
        assert f[f"seed{seed}_case_names_in_order"], out.explain()
        assert f[f"seed{seed}_lost_or_rerun"] == 0, out.explain()  # a case finished before a kill is kept
