"""``elm-footstep bench train`` at a tiny size: the issue's keys, finite, and the paper estimate printed."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from repo_paths import REPO

pytestmark = pytest.mark.slow


def test_bench_train_tiny(tmp_path):
    out = tmp_path / "figures.json"
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "bench", "train", "--preset", "tiny", "--cases", "2",
                          "--rollouts", "2", "--fit-tuples", "2000", "--fit-pool", "400", "--fit-kernels", "40",
                          "--json", str(out)], cwd=REPO, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stdout + run.stderr
    fig = json.loads(out.read_text())
    for key in ("rollouts_per_s_per_core", "case_optimisation_s", "fit_s", "paper_estimate_h",
                "cold_rollouts_median", "warm_rollouts_median"):
        assert key in fig and math.isfinite(fig[key]) and fig[key] > 0, (key, fig)
    assert "paper preset (880 cases" in run.stdout
