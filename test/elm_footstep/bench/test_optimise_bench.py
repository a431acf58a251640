"""`bench optimise`: the quality figures' definitions on made-up optima, and the command at a tiny size."""
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from elm_footstep.bench.optimise_bench import quality_figures, settings

from repo_paths import REPO  # noqa: E402


def _result(x, ip_cost=100.0, cost=80.0, ip_failed=False, failed=False, best_cost_opt=40.0, restarts=0):
    return SimpleNamespace(corrections=np.asarray(x, dtype=float).reshape(-1, 2).tolist(), ip_cost=ip_cost, cost=cost,
                           ip_failed=ip_failed, failed=failed, rollouts=10, evaluations=8, wall_s=1.0,
                           ip_cost_opt=50.0, best_cost_opt=best_cost_opt, restarts=restarts)


def test_quality_figures_follow_their_definitions():
    rng = np.random.default_rng(0)
    keys = np.linspace(0, 1, 60)[:, None] * np.ones((1, 6))
    # optima a smooth function of the key, the same from every optimiser seed: repeatable, consistent
    smooth = [[_result(np.sin(3 * k[0] + np.arange(4))) for _ in range(3)] for k in keys]
    f = quality_figures(smooth, keys)
    assert f["repeatability_ratio"] < 1e-12 and f["rollouts_per_case"] == 10
    assert f["neighbour_cosine"] > 0.95 and f["neighbour_consistency"] > 0.3
    assert f["median_cost_reduction"] == pytest.approx(0.2) and math.isnan(f["rescue_rate"])
    assert f["median_objective_reduction"] == pytest.approx(0.2) and f["restarts_per_case"] == 0
    # optima that are the optimiser's noise: the spread across seeds is the corrections' size
    noise = [[_result(rng.normal(size=4)) for _ in range(3)] for _ in keys]
    g = quality_figures(noise, keys)
    assert 0.85 < g["repeatability_ratio"] < 1.15 and abs(g["neighbour_consistency"]) < 0.15
    # rescues: of the optimisations of base failures, those that stayed up
    mixed = [[_result([1, 0, 0, 0], ip_failed=True, failed=False, restarts=2),
              _result([1, 0, 0, 0], ip_failed=True, failed=True, best_cost_opt=45.0, restarts=1)],
             [_result([0, 0, 0, 0], cost=100.0, best_cost_opt=50.0), _result([0, 0, 0, 0], cost=100.0, best_cost_opt=50.0)]]
    h = quality_figures(mixed, keys[:2])
    assert h["restarts_per_case"] == 0.75 and h["median_objective_reduction"] == pytest.approx(0.05)
    assert h["rescue_rate"] == 0.5 and h["base_failures"] == 1 and h["zero_optima"] == 0.5
    assert h["median_cost_reduction"] == pytest.approx(0.1)
    # per correction vector: the first repeatable, the second the optimiser's noise
    half = [[_result(np.r_[np.sin(3 * k[0] + np.arange(2)), rng.normal(size=2)]) for _ in range(3)] for k in keys]
    v = quality_figures(half, keys)
    assert v["repeatability_ratio_vector1"] < 1e-12 and 0.85 < v["repeatability_ratio_vector2"] < 1.15
    assert v["repeatability_ratio_vector1"] < v["repeatability_ratio"] < v["repeatability_ratio_vector2"]


def test_settings_adds_a_variant_of_the_first_preset():
    base, variant = settings(["tiny"], ["max_evals=5", "protocol.impulse_scale=2"])
    assert (variant.max_evals, variant.protocol.impulse_scale) == (5, 2.0) and base.max_evals != 5
    assert variant.name == "tiny+max_evals=5,protocol.impulse_scale=2"
    assert [p.name for p in settings(["tiny,small"], [])] == ["tiny", "small"]
    with pytest.raises(ValueError, match="unknown key"):
        settings(["tiny"], ["nope=1"])


def test_bench_optimise_tiny_two_settings(tmp_path):
    out = tmp_path / "opt.json"
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "bench", "optimise", "--preset", "tiny", "--set",
                          "max_evals=5", "--cases", "2", "--optimiser-seeds", "2", "--workers", "2", "--json", str(out)],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    f = json.loads(out.read_text())
    assert (f["cases"], f["seed"], f["optimiser_seeds"], f["settings"]) == (2, 31, 2, 2)
    assert f["preset"] == "tiny" and f["setting2_preset"] == "tiny+max_evals=5" and f["setting2_preset_max_evals"] == 5
    for prefix in ("", "setting2_"):
        for key in ("median_cost_reduction", "median_objective_reduction", "rescue_rate", "repeatability_ratio",
                    "neighbour_consistency", "rollouts_per_case", "restarts_per_case"):
            assert prefix + key in f, prefix + key
        assert f[prefix + "rollouts_per_case"] > 1 and f[prefix + "median_cost_reduction"] >= 0.0
    assert f["setting2_evaluations_median"] <= 5 < f["rollouts_per_case"]
    assert f["median_base_cost"] == f["setting2_median_base_cost"]  # the same cases, the same base policy
    assert "max_evals" in run.stdout and "repeatability_ratio" in run.stdout  # settings and figures side by side
    bad = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "bench", "optimise", "--preset", "tiny", "--set",
                          "nope=1"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown key" in bad.stdout
