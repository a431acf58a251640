"""The per-case optimiser (trainer.campaign._optimise_steps) on cheap synthetic costs: what the restarts
after a stall change and what they leave alone."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from elm_footstep.trainer import TrainerPreset
from elm_footstep.trainer.campaign import Search, _optimise_steps


def rastrigin(x: np.ndarray) -> float:
    """Many local minima, the global one at x = 0.03 (inside the ±0.15 box), value 0."""
    z = (np.asarray(x, dtype=float) - 0.03) / 0.02
    return float(10 * z.size + np.sum(z * z - 10 * np.cos(2 * np.pi * z)))


def drive(cost, **kw) -> tuple[Search, list[int]]:
    """Run the optimiser on ``cost``; returns the search and the size of every batch it asked for."""
    args = dict(x0=np.zeros(4), sigma0=0.02, bound=0.15, popsize=6, max_evals=400, patience=3,
                min_improvement=0.002, seed=11, initial_cost=cost(np.zeros(4)))
    args.update(kw)
    steps = _optimise_steps(**args)
    sizes = []
    try:
        xs = next(steps)
        while True:
            sizes.append(len(xs))
            xs = steps.send([cost(x) for x in xs])
    except StopIteration as stop:
        return stop.value, sizes


def test_restarts_follow_a_stall_with_a_doubled_population_and_leave_the_first_search_alone():
    alone, alone_sizes = drive(rastrigin)
    assert alone.restarts == 0 and len(alone.history) < 400  # it stalled with budget left
    again, sizes = drive(rastrigin, restarts=3)
    assert again.restarts == 3
    # the first search is the search without restarts, generation for generation
    assert sizes[:len(alone_sizes)] == alone_sizes
    assert again.history[:len(alone.history)] == alone.history
    # then searches of 12, 24, 48 candidates a generation
    assert set(sizes[len(alone_sizes):]) <= {12, 24, 48}
    assert sizes[len(alone_sizes)] == 12 and 48 in sizes
    assert len(again.history) <= 400 and len(again.history) == 1 + sum(sizes)
    # best-so-far: never worse, and the returned cost is the returned point's
    assert np.all(np.diff(again.history) <= 0)
    assert again.f <= alone.f and again.f == rastrigin(again.x) and again.f == again.history[-1]
    assert np.all(np.abs(again.x) <= 0.15)


def test_a_search_ending_on_the_budget_or_without_room_for_the_next_population_is_not_restarted():
    # no stall: a smooth bowl keeps improving until the budget is spent
    bowl = lambda x: float(np.sum((np.asarray(x) - 0.1) ** 2)) * 1e6 + 1.0
    res, _ = drive(bowl, restarts=5, max_evals=40, patience=50)
    assert res.restarts == 0 and len(res.history) == 40
    # a stall with less budget left than the next search's one generation (12) ends the optimisation
    alone, _ = drive(rastrigin)
    tight, _ = drive(rastrigin, restarts=3, max_evals=len(alone.history) + 11)
    assert tight.restarts == 0 and tight.history == alone.history
    roomy, _ = drive(rastrigin, restarts=3, max_evals=len(alone.history) + 12)
    assert roomy.restarts == 1 and len(roomy.history) == len(alone.history) + 12


def test_mean_solution_with_restarts_returns_the_best_final_mean_or_zero():
    res, sizes = drive(rastrigin, restarts=2, solution="mean")
    assert res.restarts == 2
    assert sizes.count(1) == 3  # each search's final mean costed once
    assert len(res.history) == 1 + sum(sizes) <= 400  # the means count against the budget
    assert res.f <= rastrigin(np.zeros(4))
    assert res.f == rastrigin(res.x) or (not np.any(res.x) and res.f == rastrigin(np.zeros(4)))
    # a cost no mean beats: zero correction
    worse = lambda x: 1.0 + float(np.sum(np.abs(x)))
    zero, _ = drive(worse, restarts=2, solution="mean")
    assert not np.any(zero.x) and zero.f == 1.0


def test_bad_restart_settings_are_refused():
    with pytest.raises(ValueError, match="restarts must be an integer >= 0"):
        drive(rastrigin, restarts=-1)
    with pytest.raises(ValueError, match="restart_popsize_factor must be an integer >= 1"):
        drive(rastrigin, restarts=1, restart_popsize_factor=0)
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="restarts must be an integer >= 0"):
            replace(TrainerPreset(), restarts=bad)
    with pytest.raises(ValueError, match="restart_popsize_factor must be an integer >= 1"):
        replace(TrainerPreset(), restart_popsize_factor=0)


def test_files_written_before_the_kgmps_rename_still_load(tmp_path):
    """Impulses were ``*_nsec`` (kg m/s, read as nanoseconds) until 2026-12-25: a protocol, a preset, a campaign
    manifest and a per-case result written with the old names load as the new ones; both names at once is an error."""
    import json

    from elm_footstep.protocol import ProtocolParameters
    from elm_footstep.trainer import load_preset
    from elm_footstep.trainer.campaign import MANIFEST, CaseResult, _check_manifest, load_result

    old = ProtocolParameters.from_mapping({"ix_range_nsec": [-5, 5], "iy_range_nsec": [0, 2], "impulse_scale": 2})
    assert old == ProtocolParameters(ix_range_kgmps=(-5.0, 5.0), iy_range_kgmps=(0.0, 2.0), impulse_scale=2.0)
    with pytest.raises(ValueError, match="'ix_range_nsec' and 'ix_range_kgmps' both given"):
        ProtocolParameters.from_mapping({"ix_range_nsec": [-5, 5], "ix_range_kgmps": [-5, 5]})
    preset = load_preset("tiny")
    flat = preset.flat()
    renamed = {k.replace("_kgmps", "_nsec"): v for k, v in flat.items()}
    assert "protocol.ix_range_nsec" in renamed
    assert TrainerPreset.from_mapping("tiny", renamed) == preset
    # a manifest of that campaign, written with the old protocol keys: the same campaign, so it resumes
    values = preset.as_dict()
    values["protocol"] = {k.replace("_kgmps", "_nsec"): v for k, v in values["protocol"].items()}
    (tmp_path / MANIFEST).write_text(json.dumps({"preset": values, "seed": 3}))
    _check_manifest(tmp_path, preset, 3)
    with pytest.raises(ValueError, match="holds another campaign"):
        _check_manifest(tmp_path, preset, 4)
    # a per-case result with the old impulse keys
    result = CaseResult(index=0, ix_kgmps=12.5, iy_kgmps=-3.0, impulse_time_s=2.1, vx_mps=0.2, wz_radps=0.0,
                        impulse_cycle_phase=0.3, warm=False, first_event=1, corrections=[[0.01, 0.0]], ip_cost_opt=1.0,
                        best_cost_opt=0.9, ip_cost=2.0, cost=1.5, ip_failed=False, failed=False, failure_reason="",
                        evaluations=3, evals_to_95=2, rollouts=4, wall_s=1.0, rollout_s=0.5)
    written = dict(result.__dict__)
    written["ix_nsec"], written["iy_nsec"] = written.pop("ix_kgmps"), written.pop("iy_kgmps")
    path = tmp_path / "case_00000.json"
    path.write_text(json.dumps(written))
    assert load_result(path) == result
