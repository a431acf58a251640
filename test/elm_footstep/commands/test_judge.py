"""`elm-footstep judge`: who a learned policy is judged against, the verdict's logic, and a tiny run."""
from __future__ import annotations

import json
import types

import numpy as np
import pytest

from elm_footstep import null_model
from elm_footstep.cli import main
from elm_footstep.commands.judge import gate_prefix, lineup, trim_prefix, verdict
from elm_footstep.opelm import load_model
from elm_footstep.protocol import ProtocolParameters

SHIPPED = "config/models/starleth_footholds.slfn"
GO1 = "config/models/go1_footholds.slfn"


def _linear_model(tmp_path, target="ip_correction", bias=(0.01, 0.0), card=None):
    """A linear SLFN (a constant correction), card target ``target``."""
    from elm_footstep.opelm import SLFN, KernelSet, save_model

    d = 12
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), np.asarray(bias, dtype=float), np.ones(2))
    model.card = {"target": target, **(card or {})}
    return save_model(model, tmp_path / f"{target}.slfn")


def test_the_lineup_of_the_shipped_models_runs_every_policy_with_the_judged_trim():
    best = load_model(SHIPPED).card["base_rule"]
    team = lineup(f"trim:0.1:{SHIPPED}")
    assert team.policy == f"trim:0.1:{SHIPPED}" and team.ip == "trim:0.1:ip"
    assert team.best == f"trim:0.1:{best}"  # the shipped model's base rule is StarlETH's best rule
    assert team.base is None  # ... and the model's own base: not run twice
    assert team.null.startswith(f"trim:0.1:null:{best}:") and team.null.endswith("starleth_footholds.slfn")
    assert (team.target, team.robot) == ("base_correction", "starleth")
    plain = lineup(SHIPPED)  # a model file alone: every policy as named
    assert (plain.ip, plain.best) == ("ip", best) and plain.null.startswith(f"null:{best}:")
    assert lineup(SHIPPED, trim=0.1) == team  # --trim: the same as naming the trimmed model
    go1 = lineup(f"trim:0.1:0:{GO1}")  # Go1's model, judged on Go1 against Go1's best rule, trims as given
    assert go1.robot == "go1" and go1.best == "trim:0.1:0:" + load_model(GO1).card["base_rule"]
    other = lineup(SHIPPED, best_rule="ip-wide:0.1")  # another best rule: the model's base is run as well
    assert other.best == "ip-wide:0.1" and other.base == load_model(SHIPPED).card["base_rule"]


def test_models_of_other_targets(tmp_path):
    ipc = lineup(str(_linear_model(tmp_path, "ip_correction")))
    assert ipc.base is None and ipc.null.startswith("null:ip:")  # its base is the IP rule, already in the lineup
    direct = lineup(str(_linear_model(tmp_path, "foothold")))
    assert direct.null is None and direct.base is None  # footholds: no corrections to draw a null from


def test_what_cannot_be_judged_is_named():
    with pytest.raises(ValueError, match="must be a model file"):
        lineup("ip-base:medium_tuned")  # a rule has no corrections to judge against a null
    with pytest.raises(ValueError, match="has a trim already"):
        lineup(f"trim:0.1:{SHIPPED}", trim=0.2)
    with pytest.raises(ValueError):
        lineup("trim:0.1:no/such/model.slfn")
    with pytest.raises(ValueError):
        lineup(SHIPPED, best_rule="no-such-rule")
    with pytest.raises(ValueError, match="trained on 'go1', not on 'starleth'"):
        lineup(GO1, robot="starleth")


def test_trim_prefix():
    assert trim_prefix("trim:0.1:m.slfn") == "trim:0.1:"
    assert trim_prefix("trim:0.1:0:0.1:0.05:m.slfn") == "trim:0.1:0:0.1:0.05:"
    assert trim_prefix("m.slfn") == trim_prefix("offset:0.05:0:0:m.slfn") == ""
    assert trim_prefix("trim:0.1:offset:0.05:0:0:m.slfn") == ""  # a trim around another wrapper
    gated = "trim:0.1:gated-stance:0.35:0.7:0.1:0:0:0.8:0.79:m.slfn"  # ... except a gate
    assert (trim_prefix(gated), gate_prefix(gated)) == ("trim:0.1:", "gated-stance:0.35:0.7:0.1:0:0:0.8:0.79:")
    assert gate_prefix("gated:0.3:0.6:m.slfn") == "gated:0.3:0.6:" and trim_prefix("gated:0.3:0.6:m.slfn") == ""
    assert gate_prefix("m.slfn") == gate_prefix("trim:0.1:m.slfn") == gate_prefix("gated:0.3:0.6:ip:m.slfn") == ""
    held = "trim:0.1:hold:1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:m.slfn"
    assert (trim_prefix(held), gate_prefix(held)) == ("trim:0.1:", "hold:1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:")
    assert gate_prefix("hold:1:m.slfn") == gate_prefix("hold:x:gated:0.3:0.6:m.slfn") == ""


def test_a_gated_model_is_judged_against_rules_behind_the_same_gate():
    """Go1's shipped policy: the best rule and the null run behind its gate, the IP rule with its trim only."""
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.policies import shipped_policy_name

    go1 = shipped_model("go1")
    name = shipped_policy_name(go1)
    best = load_model(GO1).card["base_rule"]
    team = lineup(name)
    gate = "trim:0.1:gated-stance:0.35:0.7:0.1:0.0:0.0:0.8:0.79:"
    assert team.policy == name and team.ip == "trim:0.1:ip" and team.best == gate + best
    assert team.null == f"{gate}null:{best}:{go1}" and team.robot == "go1"
    # its quiet rule is not its best rule: the best rule is also run as tuned, without the gate
    assert team.best_alone == "trim:0.1:" + best


def test_the_best_rule_is_run_without_the_gate_too_where_the_gate_hands_over_from_another_rule(tmp_path):
    best = load_model(SHIPPED).card["base_rule"]  # ip-stance:0.18:0.015:-0.025:0.9:0.85
    same = lineup(f"trim:0.1:gated-stance:0.3:0.6:0.18:0.015:-0.025:0.9:0.85:{SHIPPED}")
    assert same.best_alone is None  # the gate hands over from the best rule itself: gated, it walks as it is
    assert lineup(f"trim:0.1:gated-stance:0.3:0.6:0.18:0.015:-0.025:0.9:0.85:{SHIPPED}",
                  best_rule="ip-base:medium_tuned").best_alone is None  # the same rule by its preset's name
    narrow = lineup(f"trim:0.1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{SHIPPED}")
    assert narrow.best == f"trim:0.1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{best}"
    assert narrow.best_alone == f"trim:0.1:{best}"
    assert lineup(f"gated:0.3:0.6:{SHIPPED}").best_alone == best  # a plain gate's quiet rule is the IP rule
    assert lineup(f"gated:0.3:0.6:{SHIPPED}", best_rule="ip").best_alone is None
    assert lineup(f"trim:0.1:{SHIPPED}").best_alone is None  # no gate
    held = lineup(f"trim:0.1:hold:1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{SHIPPED}")
    assert held.best == f"trim:0.1:hold:1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{best}"  # the same hold
    assert held.best_alone == f"trim:0.1:{best}"
    assert lineup(f"hold:1:gated-stance:0.3:0.6:0.18:0.015:-0.025:0.9:0.85:{SHIPPED}").best_alone is None


def _figures(ratio_ip=0.2, b_c_ip=(50, 5), p_ip=1e-6, ratio_best=0.6, b_c_best=(20, 5), p_best=0.003,
             b_c_null=(9, 10), p_null=0.8):
    f = {"failure_rate": 0.05, "n": 1000}
    for k, (ratio, (b, c), p) in enumerate(((ratio_ip, b_c_ip, p_ip), (ratio_best, b_c_best, p_best),
                                            (1.0, b_c_null, p_null)), start=1):
        f.update({f"baseline{k}_failure_rate_ratio": ratio, f"baseline{k}_failure_rate": 0.05 / ratio,
                  f"baseline{k}_mcnemar_only_baseline_failed": b, f"baseline{k}_mcnemar_only_policy_failed": c,
                  f"baseline{k}_mcnemar_p": p, f"baseline{k}_cost_ratio": 0.8,
                  f"baseline{k}_cost_ratio_all_survived": 0.8})
    return f


WALK = {"falls": 0, "ip_falls": 0, "drift_in_place_m_per_min": 0.05, "ip_drift_in_place_m_per_min": 0.0,
        "speed_ratio_min": 0.97, "speed_ratio_max": 1.02, "ip_speed_ratio_min": 0.9, "ip_speed_ratio_max": 1.0,
        "cost_ratio_standing": 1.01, "cost_ratio_walking": 1.08}
ARGS = types.SimpleNamespace(target_ip_ratio=0.25, target_best_ratio=0.65)
ORDER = {"ip": 1, "best": 2, "null": 3}


def _met(rows):
    return {r[0]: r[4] == "yes" for r in rows if r[0]}


def test_the_verdict_judges_each_figure_against_its_target():
    met = _met(verdict(_figures(), ORDER, WALK, ARGS))
    assert met == {"vs_ip": True, "vs_best": True, "vs_null": False, "undisturbed_falls": True, "drift": True,
                   "speed_ratio": True, "cost_standing": True, "cost_walking": False}
    # a small ratio is not enough without significance, and significance the wrong way is not "better"
    assert not _met(verdict(_figures(p_best=0.02), ORDER, WALK, ARGS))["vs_best"]
    assert not _met(verdict(_figures(b_c_null=(5, 40), p_null=1e-7), ORDER, WALK, ARGS))["vs_null"]
    assert _met(verdict(_figures(b_c_null=(40, 5), p_null=1e-7), ORDER, WALK, ARGS))["vs_null"]
    assert not _met(verdict(_figures(ratio_ip=0.3), ORDER, WALK, ARGS))["vs_ip"]
    assert _met(verdict(_figures(ratio_ip=0.3), ORDER, WALK, types.SimpleNamespace(target_ip_ratio=0.65,
                                                                                   target_best_ratio=0.65)))["vs_ip"]
    slow = dict(WALK, speed_ratio_min=0.9, drift_in_place_m_per_min=0.5, falls=1)
    met = _met(verdict(_figures(), ORDER, slow, ARGS))
    assert not (met["speed_ratio"] or met["drift"] or met["undisturbed_falls"])
    no_null = {"ip": 1, "best": 2}  # a map of footholds: the null row is shown as not run, not judged
    rows = verdict(_figures(), no_null, WALK, ARGS)
    assert "vs_null" not in _met(rows) and any("not run" in r[2] for r in rows)


def test_a_tiny_judgement_writes_its_verdict_and_every_policys_cases(tmp_path, monkeypatch):
    monkeypatch.setenv("ELM_FOOTSTEP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(null_model, "POOL_CASES", 2)
    monkeypatch.setattr(null_model, "POOL_PROTOCOL", ProtocolParameters(warmup_s=0.6, duration_s=0.4, impulse_scale=3))
    model = _linear_model(tmp_path)
    out, js = tmp_path / "judge", tmp_path / "judge.json"
    assert main(["judge", "--policy", f"trim:0.1:{model}", "--seed", "5", "--impulses", "6", "--trot-duration", "2",
                 "--trot-settle", "1", "--workers", "2", "--out", str(out), "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["policy"] == f"trim:0.1:{model}" and f["n"] == 6 and f["baselines"] == 3  # ip, best, null
    assert [f[f"baseline{k}_policy"].split(":")[:3] for k in (1, 2, 3)] == [
        ["trim", "0.1", "ip"], ["trim", "0.1", "ip-stance"], ["trim", "0.1", "null"]]
    verdicts = {k: v for k, v in f.items() if k.startswith("verdict_")}
    assert len(verdicts) == f["criteria"] == 8 and f["passed"] == sum(verdicts.values())
    assert f["walking_cases"] == f["walking_ip_cases"] == 9 and "walking_cost_ratio_walking" in f
    text = (out / "verdict.md").read_text()
    assert f"{f['passed']} of 8 criteria met" in text and "failures vs the null at its base" in text
    for name in ("cases", "ip_cases", "best_cases", "null_cases"):
        assert len((out / f"{name}.csv").read_text().splitlines()) == 7  # a header and the 6 cases


def test_several_seeds_are_judged_as_one_paired_set(tmp_path, monkeypatch):
    """--seed A B: --impulses cases of each seed, every policy's rows one seed after the other (each row
    saying its seed), the McNemar counts over all of them; each seed's rows are evaluate's on that seed."""
    import csv

    from elm_footstep.evaluation import evaluate
    from elm_footstep.protocol import protocol_for

    monkeypatch.setenv("ELM_FOOTSTEP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(null_model, "POOL_CASES", 2)
    monkeypatch.setattr(null_model, "POOL_PROTOCOL", ProtocolParameters(warmup_s=0.6, duration_s=0.4, impulse_scale=3))
    out, js = tmp_path / "judge", tmp_path / "judge.json"
    assert main(["judge", "--policy", str(_linear_model(tmp_path)), "--seed", "5", "6", "--impulses", "3",
                 "--impulse-scale", "6", "--trot-duration", "1.5", "--trot-settle", "1", "--out", str(out),
                 "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["seed"] == "5 6" and f["n"] == 6
    assert "3 push cases of each of seeds 5, 6 (6 in all" in (out / "verdict.md").read_text()
    mine = list(csv.DictReader((out / "cases.csv").open()))
    ip = list(csv.DictReader((out / "ip_cases.csv").open()))
    assert [r["seed"] for r in mine] == [r["seed"] for r in ip] == ["5"] * 3 + ["6"] * 3
    k = int(f["role_ip"][len("baseline"):])
    only_ip = sum(a["failed"] == "False" and b["failed"] == "True" for a, b in zip(mine, ip))
    only_mine = sum(a["failed"] == "True" and b["failed"] == "False" for a, b in zip(mine, ip))
    assert (f[f"baseline{k}_mcnemar_only_baseline_failed"], f[f"baseline{k}_mcnemar_only_policy_failed"]) == (
        only_ip, only_mine)
    alone = evaluate(f[f"baseline{k}_policy"], 3, 6, protocol_for(None, impulse_scale=6.0, directions="half")).rows
    assert [(str(r["index"]), str(r["failed"]), repr(r["cost"])) for r in alone] == [
        (r["index"], r["failed"], r["cost"]) for r in ip[3:]]
    assert sum(r["failed"] == "True" for r in ip) > 0  # (impulses x6: the IP rule falls in some)


def test_a_judgement_under_the_ball(tmp_path, monkeypatch):
    monkeypatch.setenv("ELM_FOOTSTEP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(null_model, "POOL_CASES", 2)
    monkeypatch.setattr(null_model, "POOL_PROTOCOL", ProtocolParameters(warmup_s=0.6, duration_s=0.4, impulse_scale=3))
    js = tmp_path / "ball.json"
    assert main(["judge", "--policy", str(_linear_model(tmp_path)), "--seed", "5", "--impulses", "3", "--disturbance",
                 "ball", "--ball-speed", "9", "12", "--trot-duration", "1.5", "--trot-settle", "1",
                 "--out", str(tmp_path / "o"), "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert (f["disturbance"], f["directions"], f["n"]) == ("ball", "all", 3) and "ball_hits" in f
    assert (f["ball_speed_range_mps_low"], f["ball_speed_range_mps_high"]) == (9.0, 12.0)  # as evaluate writes it
    text = (tmp_path / "o" / "verdict.md").read_text()
    assert "failures under the ball" in text and "the 4 kg ball at 9-12 m/s" in text


def test_unusable_arguments_exit_2_before_any_run(tmp_path, capsys):
    assert main(["judge", "--policy", "ip", "--seed", "1", "--out", str(tmp_path)]) == 2
    assert "must be a model file" in capsys.readouterr().out
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--impulses", "0"]) == 2
    assert main(["judge", "--policy", SHIPPED, "--seed", "7", "8", "7", "--out", str(tmp_path)]) == 2
    assert "names a seed twice" in capsys.readouterr().out
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--trot-settle", "5", "--trot-duration", "2"]) == 2
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--physics", "moon", "--out", str(tmp_path)]) == 2
    assert "unknown physics set-up 'moon'" in capsys.readouterr().out
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--physics", "timestep=0.0007", "--out", str(tmp_path)]) == 2
    assert "whole number of physics steps" in capsys.readouterr().out
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--ball-speed", "9", "12", "--out", str(tmp_path)]) == 2
    assert "--ball-speed is for --disturbance ball" in capsys.readouterr().out
    assert main(["judge", "--policy", SHIPPED, "--seed", "1", "--disturbance", "ball", "--ball-speed", "12", "9",
                 "--out", str(tmp_path)]) == 2
    assert "ball_speed_range_mps must be a finite (low, high) pair" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="whole number of physics steps"):  # evaluate takes the same set-ups
        main(["evaluate", "--impulses", "2", "--physics", "timestep=0.0007", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())


def test_where_the_best_rule_is_run_without_the_gate_too_both_are_judged():
    f = _figures()
    f.update({"baseline4_failure_rate_ratio": 0.8, "baseline4_failure_rate": 0.0625,
              "baseline4_mcnemar_only_baseline_failed": 30, "baseline4_mcnemar_only_policy_failed": 18,
              "baseline4_mcnemar_p": 0.1, "baseline4_cost_ratio": 0.9, "baseline4_cost_ratio_all_survived": 0.9})
    order = {**ORDER, "best_alone": 4}
    rows = verdict(f, order, WALK, ARGS)
    met = _met(rows)
    assert met["vs_best"] and not met["vs_best_alone"]  # 0.8 x and p = 0.1: not met
    assert any(r[1] == "cost of successes vs the best rule without the gate" for r in rows)
    f.update({"baseline4_failure_rate_ratio": 0.6, "baseline4_mcnemar_p": 0.001})
    assert _met(verdict(f, order, WALK, ARGS))["vs_best_alone"]
    assert "vs_best_alone" not in _met(verdict(_figures(), ORDER, WALK, ARGS))
