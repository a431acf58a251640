"""The trainer node: the shipped params file loads, a micro campaign runs to a model, bad parameters stop it."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ros_testing import ros_env, unique_domain_id
from repo_paths import REPO

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def _node(tmp_path: Path, *params: str, timeout: float = 120) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "elm_footstep.nodes.trainer", "--ros-args", "--params-file",
           str(REPO / "config" / "trainer.yaml"), *[a for p in params for a in ("-p", p)]]
    return subprocess.run(cmd, env=ros_env(unique_domain_id(), tmp_path), cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


def test_trainer_node_runs_a_micro_campaign(tmp_path):
    out = tmp_path / "c"
    run = _node(tmp_path, f"out:={out}", "workers:=2", "presets.tiny.n_cases:=2", "presets.tiny.max_evals:=3",
                "presets.tiny.duration_s:=0.5", "presets.tiny.opt_duration_s:=0.3", "presets.tiny.eval_cases:=0",
                "presets.tiny.test_fraction:=0.5")
    text = run.stdout + run.stderr
    assert run.returncode == 0, text
    assert "2/2 cases" in text and "test error" in text and "Traceback" not in text
    assert (out / "model.xml").is_file() and (out / "model.slfn").is_file()
    assert len(list((out / "bags").glob("case_*/metadata.yaml"))) == 2
    # a second campaign fitted on its own bags and the first one's (with_bags)
    out2 = tmp_path / "c2"
    run = _node(tmp_path, f"out:={out2}", "workers:=2", "seed:=2", f"with_bags:={out}", "presets.tiny.n_cases:=2",
                "presets.tiny.max_evals:=3", "presets.tiny.duration_s:=0.5", "presets.tiny.opt_duration_s:=0.3",
                "presets.tiny.eval_cases:=0", "presets.tiny.test_fraction:=0.5")
    assert run.returncode == 0, run.stdout + run.stderr
    summary = json.loads((out2 / "summary.json").read_text())
    assert summary["dataset_train_bags"] + summary["dataset_test_bags"] == 4, summary
    assert f"with_bags:={out}" in summary["command"]


def test_trainer_node_refuses_bad_parameters(tmp_path):
    run = _node(tmp_path, "preset:=huge", f"out:={tmp_path}", timeout=60)
    assert run.returncode == 2 and "preset" in run.stderr
    run = _node(tmp_path, timeout=60)  # no out
    assert run.returncode == 2 and "'out'" in run.stderr
    run = _node(tmp_path, f"out:={tmp_path}", "presets.tiny.opt_duration_s:=9.0", timeout=60)
    assert run.returncode == 2 and "opt_duration_s" in run.stderr
