"""The benchmark commands run at a tiny size and write their figures (keys as the issues name them)."""
from __future__ import annotations

import json
import math
import subprocess
import sys

from repo_paths import REPO


def _bench(tmp_path, *args: str) -> dict:
    out = tmp_path / "figures.json"
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "bench", *args, "--json", str(out)], cwd=REPO,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    return json.loads(out.read_text())


def test_bench_opelm_tiny_runs_hpelm_beside_it(tmp_path):
    fig = _bench(tmp_path, "opelm", "--preset", "tiny")
    for key in ("train_s", "test_mse", "hpelm_train_s", "hpelm_test_mse", "peak_rss_gib"):
        assert key in fig and math.isfinite(fig[key]), fig
    assert fig["kernels"] == 40
    # both fit the same smooth problem far better than predicting its mean (variance ~1.2)
    assert fig["test_mse"] < 0.6 and fig["hpelm_test_mse"] < 0.9


def test_bench_eval_small_model(tmp_path):
    fig = _bench(tmp_path, "eval", "--kernels", "100", "--queries", "300", "--batch", "2000")
    for key in ("single_query_us_median", "batch_queries_per_s", "model_bytes_binary", "model_bytes_xml"):
        assert key in fig and fig[key] > 0, fig
    assert fig["kernels"] == 100
    assert fig["model_bytes_binary"] < fig["model_bytes_xml"]


def test_bench_faults_quick_subset_prints_and_writes_its_table(tmp_path):
    """The plain-Python part of `bench faults --quick` (bag cuts, fuzzing); the node scenarios it also
    runs are the test/faults/ tests, and its load checks run only in the bench (minutes)."""
    fig = _bench(tmp_path, "faults", "--quick", "--only", "bags,fuzz", "--fuzz-examples", "20")
    assert fig["all_held"] is True and fig["bags_injected"] == fig["bags_survived"] == 10
    for target in ("model_file_xml", "model_file_binary", "bag_reader", "message_features", "parameter_files",
                   "path_parameters"):
        assert fig[f"fuzz_{target}_inputs"] == 20 and fig[f"fuzz_{target}_crashes"] == 0, fig
