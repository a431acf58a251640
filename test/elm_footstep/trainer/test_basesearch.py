"""The population-level search over the base rule (``elm-footstep tune-base``): its scores are the
evaluation's, it is deterministic, its result is what a trainer preset reads, bad input is refused."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from elm_footstep.evaluation import evaluate
from elm_footstep.policies import make_policy
from elm_footstep.protocol import ProtocolParameters
from elm_footstep.trainer.basesearch import PARAMETERS, START, preset_lines, search, stance_spec, validate
from elm_footstep.trainer.presets import TrainerPreset
from repo_paths import REPO


def test_the_search_scores_rules_as_the_evaluation_does_and_is_deterministic():
    a = search(3, seed=21, generations=1, popsize=2, workers=1)
    # the start is medium_wide's base; its score is `evaluate --policy ip-wide:0.12` on the same cases
    assert a["start"]["spec"] == stance_spec(START)
    ev = evaluate("ip-wide:0.12", 3, 21, ProtocolParameters(impulse_scale=3.0), workers=1)
    costs = [r["cost"] for r in ev.rows]
    assert a["start"]["mean_cost"] == pytest.approx(np.mean(costs), rel=1e-12)
    assert a["start"]["failure_rate"] == pytest.approx(np.mean([r["failed"] for r in ev.rows]))
    # the best so far never costs more than the start; the mean is a rule of the searched family
    assert a["best"]["mean_cost"] <= a["start"]["mean_cost"]
    assert len(a["generations"]) == 1 and a["mean"] == a["generations"][0]["mean"]
    x = [a["mean"][k] for k in PARAMETERS]
    assert x != list(START)
    make_policy(a["mean"]["spec"])  # a valid policy name
    b = search(3, seed=21, generations=1, popsize=2, workers=1)  # seeded: the same search again
    assert b["mean"] == a["mean"] and b["best"] == a["best"]
    checked = validate([START], 2, seed=22, workers=1)  # other cases, the same scoring
    ev22 = evaluate("ip-wide:0.12", 2, 22, ProtocolParameters(impulse_scale=3.0), workers=1)
    assert checked[0]["mean_cost"] == pytest.approx(np.mean([r["cost"] for r in ev22.rows]), rel=1e-12)


def test_the_result_is_what_a_trainer_preset_reads():
    import yaml

    x = (0.18, 0.015, -0.025, 0.9, 0.85)
    keys = yaml.safe_load(preset_lines(x))
    p = TrainerPreset.from_mapping("t", keys)
    assert (p.base_outward_m, p.base_forward_m, p.base_gain) == (0.18, (0.015, -0.025), (0.9, 0.85))
    from elm_footstep.trainer.campaign import base_policy

    # the preset's base and the searched rule's policy name give the same footholds
    from sim_bridge.live import LiveSimulation

    live = LiveSimulation(command_timeout_s=0.0)
    live.set_command(0.3, 0.0, 0.1)
    live.sim.robot.data.qvel[1] += 0.3
    for _ in range(500):
        live.step()
    st = live.sim.controller.state
    spec_pol, preset_pol = make_policy(stance_spec(x)), base_policy(p)
    for leg in range(4):
        assert spec_pol.foothold(st, leg).tolist() == preset_pol.foothold(st, leg).tolist()


def test_bad_search_arguments_are_refused():
    with pytest.raises(ValueError, match="popsize"):
        search(2, 21, generations=1, popsize=1, workers=1)
    with pytest.raises(ValueError, match="start must be 5 numbers"):
        search(2, 21, generations=1, popsize=2, start=(0.5, 0, 0, 1, 1), workers=1)
    with pytest.raises(ValueError, match="expected 5 numbers"):
        stance_spec((0.1, 0.0))
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "tune-base", "--cases", "0"], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "n_cases" in run.stderr


def test_tune_base_command_prints_the_preset_keys_and_writes_its_figures(tmp_path):
    out = tmp_path / "tune.json"
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "tune-base", "--cases", "2", "--generations", "1",
                          "--popsize", "2", "--workers", "1", "--validate-cases", "2", "--json", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "base_outward_m:" in run.stdout and "base_gain: [" in run.stdout and "seed 22" in run.stdout
    figures = json.loads(out.read_text())
    for key in ("start_mean_cost", "best_mean_cost", "mean_mean_cost", "mean_spec", "validation_mean_mean_cost",
                "mean_outward_m", "wall_s"):
        assert key in figures, key
    assert figures["mean_spec"].startswith("ip-stance:") and figures["validation_seed"] == 22
