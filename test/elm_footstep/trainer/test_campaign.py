"""The tiny preset end to end through the CLI, killed with SIGKILL mid-campaign and resumed:
no finished case re-run, none lost or duplicated, every bag readable by rosbags, model fitted,
a short evaluation of the model through SLFNFootholdPolicy."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from elm_footstep.bench.fault_scenarios import finished_cases as _finished
from repo_paths import REPO

pytestmark = pytest.mark.slow


def test_tiny_preset_killed_resumed_end_to_end(tmp_path):
    out = tmp_path / "campaign"
    cmd = [sys.executable, "-m", "elm_footstep.cli", "train", "--preset", "tiny", "--out", str(out),
           "--workers", "2", "--seed", "1"]
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    first = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             start_new_session=True)
    try:
        deadline = time.monotonic() + 150
        while not _finished(out) and time.monotonic() < deadline and first.poll() is None:
            time.sleep(0.1)
        assert first.poll() is None, first.stdout.read().decode()[-3000:]
        os.killpg(first.pid, signal.SIGKILL)  # the whole campaign, workers included, at once
    finally:
        first.wait(timeout=30)
        first.stdout.close()
    before = _finished(out)
    assert 1 <= len(before) < 4, before
    manifest = json.loads((out / "campaign.json").read_text())  # written atomically: always readable
    assert set(manifest["finished"]) <= {int(n[5:]) for n in before}

    run = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=170)
    assert run.returncode == 0, run.stdout + run.stderr
    after = _finished(out)
    assert sorted(after) == [f"case_{i:05d}" for i in range(4)]  # none lost, none duplicated
    for name, stamp in before.items():
        assert after[name] == stamp, f"{name} was re-run"
    rerun = {int(m) for m in re.findall(r"case\s+(\d+) \|I\|", run.stderr)}
    assert rerun == set(range(4)) - {int(n[5:]) for n in before}, run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["campaign_resumed"] == len(before) and summary["campaign_solved_now"] == 4 - len(before)
    assert not list((out / "bags").glob("*.partial")) and not (out / ".work").exists() or \
        not any((out / ".work").iterdir())
    assert len(list((out / "results").glob("case_*.json"))) == 4
    assert "test error" in run.stdout and "rollouts/s/core" in run.stdout
    assert f"elm-footstep judge --policy trim:0.1:{summary['model_binary']} --seed" in run.stdout  # what to run next

    # every bag: rosbags reads it, with the online topics and the trainer's extras
    from rosbags.highlevel import AnyReader
    from elm_footstep.trainer import ONLINE_TOPICS, TRAINER_TOPICS
    for name in after:
        with AnyReader([out / "bags" / name]) as reader:
            topics = {c.topic: c.msgcount for c in reader.connections}
            assert set(ONLINE_TOPICS) | set(TRAINER_TOPICS) <= set(topics), topics
            assert topics["/odom"] == topics["/footholds"] == topics["/gait_state"] > 1000
            conn = [c for c in reader.connections if c.topic == "/trainer/corrections"]
            (_, _, raw), = list(reader.messages(connections=conn))
            msg = reader.deserialize(raw, conn[0].msgtype)
            assert len(msg.data) == 2 * 4
            assert reader.duration > 0

    # the model: both files, same model, a card, and usable as a foothold policy
    from elm_footstep.opelm import load_model
    from elm_footstep.policies import load_policy
    xml, binary = load_model(out / "model.xml"), load_model(out / "model.slfn")
    assert xml.n_kernels == binary.n_kernels == summary["model_kernels"] > 0
    for key in ("campaign", "command", "data_train_tuples", "pool", "test_rmse_mm"):
        assert key in xml.card, key
    assert "elm-footstep train" in xml.card["command"] and "--preset tiny" in xml.card["command"]
    assert summary["test_rmse_mm"] > 0 and summary["dataset_train_tuples"] > 100
    assert summary["eval_cases"] == 4 and 0.0 <= summary["eval_learned_failure_rate"] <= 1.0
    load_policy(out / "model.slfn")


def test_train_refuses_another_campaign_in_the_same_directory(tmp_path):
    from elm_footstep.trainer.campaign import MANIFEST, _check_manifest
    from elm_footstep.trainer import load_preset
    (tmp_path / MANIFEST).write_text(json.dumps({"preset": load_preset("tiny").as_dict(), "seed": 1}))
    _check_manifest(tmp_path, load_preset("tiny"), 1)
    with pytest.raises(ValueError, match="another campaign"):
        _check_manifest(tmp_path, load_preset("tiny"), 2)
    from dataclasses import replace
    tiny = load_preset("tiny")
    with pytest.raises(ValueError, match="another campaign"):  # the cases' optimisation differs
        _check_manifest(tmp_path, replace(tiny, max_evals=tiny.max_evals + 1), 1)
    # dataset / fit settings may change: the same bags are refitted
    _check_manifest(tmp_path, replace(tiny, n_kernels=7, target="foothold", sparsify_threshold=0.9, ensemble=4), 1)
    # under another preset's name too (medium_tuned_ensemble refits a medium_tuned campaign)
    _check_manifest(tmp_path, replace(tiny, name="tiny_ensemble", ensemble=4), 1)
    # a manifest written before a field existed holds that field's default: the campaign resumes
    older = {k: v for k, v in tiny.as_dict().items() if k not in ("base_forward_m", "base_gain")}
    (tmp_path / MANIFEST).write_text(json.dumps({"preset": older, "seed": 1}))
    _check_manifest(tmp_path, tiny, 1)
    with pytest.raises(ValueError, match="another campaign"):
        _check_manifest(tmp_path, replace(tiny, base_gain=(0.9, 0.9)), 1)
    run = subprocess.run([sys.executable, "-m", "elm_footstep.cli", "train", "--preset", "nope", "--out",
                          str(tmp_path / "x")], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "unknown preset" in run.stderr


def test_cases_optimised_together_are_those_optimised_alone(tmp_path):
    """solve_cases puts several cases' CMA-ES generations into one engine batch; each case's result is the
    one it gets alone (same corrections, costs and rollout counts)."""
    from dataclasses import replace

    from elm_footstep.trainer import load_preset
    from elm_footstep.trainer.campaign import CaseTask, sample_campaign, solve_case, solve_cases

    preset = replace(load_preset("tiny"), n_cases=3, max_evals=6, popsize=3)
    cases = sample_campaign(preset, seed=3)
    tasks = [CaseTask(str(tmp_path), c.index, c.case, preset, 3, None, record_bag=False) for c in cases]
    tasks[2] = replace(tasks[2], x0=tuple([0.01, -0.01] * preset.n_events))  # one warm start
    together = solve_cases(tasks)
    for task, got in zip(tasks, together):
        alone = solve_case(task)
        assert got.corrections == alone.corrections and got.history == alone.history
        assert (got.cost, got.ip_cost, got.best_cost_opt, got.rollouts) == (alone.cost, alone.ip_cost,
                                                                            alone.best_cost_opt, alone.rollouts)


def test_undisturbed_cases_follow_the_pushes_and_are_optimised(tmp_path):
    """undisturbed_cases adds cases without an impulse after the n_cases pushes (which stay the cases they
    were), every fourth standing, commands within the protocol's range; the optimiser solves them."""
    from dataclasses import replace

    from elm_footstep.trainer import load_preset
    from elm_footstep.trainer.campaign import CaseTask, sample_campaign, solve_case

    preset = replace(load_preset("tiny"), n_cases=3, max_evals=5, popsize=3)
    pushes = sample_campaign(preset, seed=4)
    both = sample_campaign(replace(preset, undisturbed_cases=5), seed=4)
    assert [c.case for c in both[:3]] == [c.case for c in pushes]
    quiet = both[3:]
    assert [c.index for c in quiet] == [3, 4, 5, 6, 7] and all(c.case.impulse is None for c in quiet)
    assert quiet[0].case.command == (0.0, 0.0, 0.0) and quiet[4].case.command == (0.0, 0.0, 0.0)
    pr = preset.protocol
    for c in quiet[1:4]:
        vx, _, wz = c.case.command
        assert pr.vx_range_mps[0] <= vx <= pr.vx_range_mps[1] and pr.wz_range_radps[0] <= wz <= pr.wz_range_radps[1]
        assert vx != 0.0
    assert all(len(c.key(preset)) == 6 for c in quiet)
    res = solve_case(CaseTask(str(tmp_path), quiet[1].index, quiet[1].case, replace(preset, undisturbed_cases=5),
                              4, None, record_bag=False))
    assert (res.ix_kgmps, res.iy_kgmps) == (0.0, 0.0) and not res.failed and res.cost <= res.ip_cost


def test_robust_objective_and_mean_solution(tmp_path):
    """robust_variants costs each candidate on the case and copies with the impulse scaled and moved (the
    mean of those rollouts is the objective: at x = 0 the base's mean cost); solution "mean" returns
    CMA-ES's final mean, costed once more, or zero where it does not beat the base."""
    from dataclasses import replace

    import numpy as np

    from elm_footstep.trainer import load_preset
    from elm_footstep.trainer.campaign import CaseTask, robust_variants, sample_campaign, solve_case
    from elm_footstep.worker import current

    preset = replace(load_preset("tiny"), n_cases=1, max_evals=4, popsize=3, robust_variants=3,
                     robust_impulse_frac=0.1, robust_time_s=0.004)
    case = sample_campaign(preset, seed=5)[0].case
    copies = robust_variants(case, preset)
    assert copies[0] == case and len(copies) == 3
    assert copies[1].impulse.ix_kgmps == case.impulse.ix_kgmps * 1.1 and copies[1].impulse.time_s == case.impulse.time_s + 0.004
    assert copies[2].impulse.iy_kgmps == case.impulse.iy_kgmps * 0.9 and copies[2].impulse.time_s == case.impulse.time_s - 0.004
    assert robust_variants(replace(case, impulse=None), preset) == [replace(case, impulse=None)]
    task = CaseTask(str(tmp_path), 0, case, preset, 5, None, record_bag=False)
    res = solve_case(task)
    opt_copies = robust_variants(replace(case, duration_s=preset.opt_duration_s), preset)
    base = current().run_many([(c, "ip") for c in opt_copies])
    assert res.ip_cost_opt == float(np.mean([r.cost for r in base]))
    assert res.rollouts >= 3 * 4  # every candidate on the three copies
    mean = solve_case(replace(task, preset=replace(preset, solution="mean", min_sigma_m=0.004)))
    assert len(mean.history) == len(res.history) + 1  # the mean's own rollouts
    assert mean.best_cost_opt <= mean.ip_cost_opt
    # restarts after a stall: recorded in the result, within the budget, never worse than the first search
    restarted = solve_case(replace(task, preset=replace(preset, max_evals=30, patience_generations=1, restarts=2,
                                                        robust_variants=1)))
    single = solve_case(replace(task, preset=replace(preset, max_evals=30, patience_generations=1, robust_variants=1)))
    assert single.restarts == 0 and restarted.restarts >= 1
    assert len(single.history) < len(restarted.history) <= 30
    assert restarted.history[:len(single.history)] == single.history
    assert restarted.best_cost_opt <= single.best_cost_opt
    with pytest.raises(ValueError, match="solution"):
        replace(preset, solution="median")


def test_a_campaign_behind_the_gate_costs_the_gated_rollouts_and_records_the_policy_inside(tmp_path):
    """optimise_behind_gate: every rollout of a case runs the base (or the base + a candidate's corrections)
    behind the preset's quiet rule and gate, as the shipped policy runs the model; the bag records the policy
    inside the gate on the states the gated robot visits (what the model is to learn), so its footholds are
    the IP rule's + the case's corrections, never the quiet rule's 6 cm outward. The flag needs a quiet rule
    and, set, makes the quiet rule part of the campaign."""
    from dataclasses import replace

    import numpy as np

    from elm_footstep.bags import BagReader
    from elm_footstep.trainer import bag_tuples, load_preset
    from elm_footstep.trainer.campaign import MANIFEST, CaseTask, _check_manifest, sample_campaign, solve_case
    from elm_footstep.trainer.recording import TOPIC_FOOTHOLDS, TOPIC_IP_FOOTHOLDS
    from elm_footstep.worker import current

    tiny = replace(load_preset("tiny"), n_cases=1, max_evals=4, popsize=3)
    preset = replace(tiny, quiet_rule="ip-stance:0.06:0:0:1.0:1.0", quiet_gate_mps=(0.05, 0.3),
                     optimise_behind_gate=True)
    case = sample_campaign(preset, seed=6)[0].case
    res = solve_case(CaseTask(str(tmp_path), 0, case, preset, 6, None, record_bag=True))
    opt_case = replace(case, duration_s=preset.opt_duration_s)
    gated, plain = current().run_many([(opt_case, "gated-stance:0.05:0.3:0.06:0:0:1.0:1.0:ip"), (opt_case, "ip")])
    assert res.ip_cost_opt == gated.cost != plain.cost
    feet: dict[str, list] = {TOPIC_FOOTHOLDS: [], TOPIC_IP_FOOTHOLDS: []}
    for m in BagReader(tmp_path / "bags" / "case_00000").messages(list(feet)):
        feet[m.topic].append([[p.position.x, p.position.y] for p in m.message.poses])
    corr = (np.array(feet[TOPIC_FOOTHOLDS]) - np.array(feet[TOPIC_IP_FOOTHOLDS])).reshape(-1, 2)
    assert len(corr) > 1000
    moved = np.abs(corr).max(axis=1) > 0.0
    found = {tuple(np.round(v, 9)) for v in corr[moved]}  # (the IP rule's + a correction, less the IP rule's)
    assert found and found <= {tuple(np.round(v, 9)) for v in np.array(res.corrections)}
    assert len(bag_tuples(tmp_path / "bags" / "case_00000").X) > 0  # a bag the dataset reads
    with pytest.raises(ValueError, match="needs a quiet_rule"):
        replace(tiny, optimise_behind_gate=True)
    (tmp_path / MANIFEST).write_text(json.dumps({"preset": preset.as_dict(), "seed": 6}))
    _check_manifest(tmp_path, preset, 6)
    with pytest.raises(ValueError, match="another campaign"):
        _check_manifest(tmp_path, replace(preset, quiet_gate_mps=(0.1, 0.3)), 6)
    with pytest.raises(ValueError, match="another campaign"):
        _check_manifest(tmp_path, replace(preset, optimise_behind_gate=False), 6)
    (tmp_path / MANIFEST).write_text(json.dumps({"preset": tiny.as_dict(), "seed": 6}))
    _check_manifest(tmp_path, replace(tiny, quiet_rule="ip-stance:0.06:0:0:1.0:1.0"), 6)  # a fit field then
