"""The impulse protocol: deterministic case sampling, Wilson interval, policy resolution, a tiny run."""
import pytest

from elm_footstep.policies import make_policy
from elm_footstep.protocol import ProtocolParameters, sample_cases
from elm_footstep.evaluation import (run_cases, summarise,
                                     wilson_interval)
from sim_bridge import InvertedPendulumPolicy


def test_same_seed_same_cases():
    a, b, c = sample_cases(20, 7), sample_cases(20, 7), sample_cases(20, 8)
    assert a == b and a != c
    assert sample_cases(5, 7) == a[:5]  # case i does not depend on n
    p = ProtocolParameters()
    for case in a:
        assert p.ix_range_kgmps[0] <= case.impulse.ix_kgmps <= p.ix_range_kgmps[1]
        assert p.iy_range_kgmps[0] <= case.impulse.iy_kgmps <= p.iy_range_kgmps[1]
        assert 0.0 <= case.command[0] <= 0.6 and -0.3 <= case.command[2] <= 0.3
        assert p.warmup_s <= case.impulse.time_s <= p.warmup_s + 0.8


def test_wilson_interval():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    lo, hi = wilson_interval(293, 1000)
    assert lo == pytest.approx(0.2656, abs=1e-3) and hi == pytest.approx(0.3220, abs=1e-3)


def test_make_policy():
    assert isinstance(make_policy("ip"), InvertedPendulumPolicy)
    with pytest.raises(ValueError, match="unknown foothold policy"):
        make_policy("no-such-policy")
    with pytest.raises(ValueError):
        ProtocolParameters(vx_range_mps=(0.6, 0.0))


def test_tiny_evaluation_runs_and_summarises():
    cases = sample_cases(2, 3, ProtocolParameters(duration_s=1.0))
    rows = run_cases(cases, "ip", workers=1)
    assert [r["index"] for r in rows] == [0, 1]
    f = summarise(rows)
    assert f["n"] == 2 and 0.0 <= f["failure_rate"] <= 1.0
    assert f["failure_ci_low"] <= f["failure_rate"] <= f["failure_ci_high"]


def test_make_policy_loads_a_model_file_and_names_a_bad_one(tmp_path):
    import numpy as np

    from elm_footstep.opelm import SLFN, KernelSet, ModelFileError, save_model
    from elm_footstep.policy import SLFNFootholdPolicy

    d = 12
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 np.zeros((d, 2)), np.zeros(2), np.zeros(d), np.ones(d), np.zeros(2), np.ones(2))
    path = save_model(model, tmp_path / "m.slfn")
    assert isinstance(make_policy(str(path)), SLFNFootholdPolicy)
    with pytest.raises(ModelFileError, match="no such model file"):
        make_policy(str(tmp_path / "missing.xml"))


def test_make_policy_ip_with_gain_and_clamp():
    from sim_bridge import InvertedPendulumPolicy

    pol = make_policy("ip:1.4:0.3")
    assert isinstance(pol, InvertedPendulumPolicy) and (pol.feedback_gain, pol.clamp_m) == (1.4, 0.3)
    default = make_policy("ip:1.1:0.25")
    assert (default.feedback_gain, default.clamp_m) == (InvertedPendulumPolicy.feedback_gain, InvertedPendulumPolicy.clamp_m)
    for bad in ("ip:1.4", "ip:a:0.3", "ip:1.1:0", "ip:nan:0.25", "ip:1:2:3"):
        with pytest.raises(ValueError, match="ip:GAIN:CLAMP_M"):
            make_policy(bad)
    from sim_bridge import RandomCorrectionIPPolicy

    assert make_policy("ip-random:0.05").sigma_m == 0.05 and isinstance(make_policy("ip-random:0"), RandomCorrectionIPPolicy)
    for bad in ("ip-random:x", "ip-random:-1", "ip-random:"):
        with pytest.raises(ValueError, match="ip-random:SIGMA_M"):
            make_policy(bad)
    from sim_bridge import StanceOffsetPolicy

    wide = make_policy("ip-wide:0.05")
    assert isinstance(wide, StanceOffsetPolicy) and wide.outward_m == 0.05
    wide_rule = make_policy("ip-wide:0.1:1.3:0.3")  # on an IP rule of another gain and clamp
    assert wide_rule.outward_m == 0.1 and wide_rule.base.feedback_gain == 1.3 and wide_rule.base.clamp_m == 0.3
    for bad in ("ip-wide:x", "ip-wide:1.0", "ip-wide:", "ip-wide:0.1:1.3", "ip-wide:0.1:1.3:-1"):
        with pytest.raises(ValueError, match="ip-wide:OUTWARD_M"):
            make_policy(bad)
    tuned = make_policy("ip-stance:0.18:0.015:-0.025:0.9:0.85")  # a tuned base: longer stance, other gains
    assert isinstance(tuned, StanceOffsetPolicy) and isinstance(tuned.base, InvertedPendulumPolicy)
    assert (tuned.outward_m, tuned.forward_front_m, tuned.forward_hind_m) == (0.18, 0.015, -0.025)
    assert (tuned.base.feedback_gain, tuned.base.lateral_gain) == (0.9, 0.85)
    for bad in ("ip-stance:0.18", "ip-stance:0.18:0:0:1:x", "ip-stance:0.18:0.5:0:1:1", "ip-stance:0.1:0:0:-1:1"):
        with pytest.raises(ValueError, match="ip-stance:OUTWARD_M"):
            make_policy(bad)


def test_make_policy_ip_base_is_the_trainer_presets_base():
    """``ip-base:PRESET`` evaluates exactly the policy the preset's campaign optimises around."""
    from sim_bridge import InvertedPendulumPolicy, StanceOffsetPolicy

    from elm_footstep.trainer import load_preset

    tuned = make_policy("ip-base:medium_tuned")
    p = load_preset("medium_tuned")
    assert isinstance(tuned, StanceOffsetPolicy) and tuned.outward_m == p.base_outward_m
    assert (tuned.forward_front_m, tuned.forward_hind_m) == p.base_forward_m
    assert (tuned.base.feedback_gain, tuned.base.lateral_gain) == p.base_gain
    assert isinstance(make_policy("ip-base:tiny"), InvertedPendulumPolicy)  # no base settings: the IP rule
    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        make_policy("ip-base:nope")
    for bad in ("ip-base", "ip-base:", "ip-base:tiny:x"):
        with pytest.raises(ValueError, match="ip-base:PRESET"):
            make_policy(bad)


def _rows(failed, costs, policy="p"):
    return [{"index": i, "ix": float(i), "iy": 2.0 * i, "failed": f, "cost": c, "failure_reason": "low_height" if f else "",
             "policy": policy} for i, (f, c) in enumerate(zip(failed, costs))]


def test_compare_counts_paired_cases_and_tests_the_difference():
    from elm_footstep.evaluation import compare

    n = 200
    base = _rows([i < 60 for i in range(n)], [1000.0] * n, "ip")  # 30 %
    pol = _rows([i < 20 or 100 <= i < 110 for i in range(n)], [800.0] * n)  # 15 %
    c = compare(pol, base)
    assert c["paired_cases"] == n
    assert c["failure_rate_ratio"] == pytest.approx(0.5)
    assert c["mcnemar_only_baseline_failed"] == 40 and c["mcnemar_only_policy_failed"] == 10
    # pooled two-proportion z for 30/200 vs 60/200, by hand
    p = 90 / 400
    z = (0.15 - 0.30) / (p * (1 - p) * 2 / n) ** 0.5
    assert c["two_proportion_z"] == pytest.approx(z)
    assert c["two_proportion_p"] < 1e-3 and c["mcnemar_p"] < 1e-4
    assert c["cost_ratio"] == pytest.approx(0.8) and c["cost_ratio_both_survived"] == pytest.approx(0.8)
    same = compare(base, base)
    assert same["two_proportion_p"] == pytest.approx(1.0) and same["mcnemar_p"] == 1.0
    with pytest.raises(ValueError, match="same cases"):
        compare(pol[:-1], base)
    shifted = [dict(r, ix=r["ix"] + 1.0) for r in base]
    with pytest.raises(ValueError, match="same cases"):
        compare(pol, shifted)


def test_cases_csv_round_trip_and_bad_files(tmp_path):
    from elm_footstep.evaluation import read_cases_csv, write_cases_csv

    rows = _rows([True, False, False], [12000.5, 431.25, 1e-3], "ip")
    write_cases_csv(rows, tmp_path / "cases.csv")
    assert read_cases_csv(tmp_path / "cases.csv") == rows
    (tmp_path / "bad.csv").write_text("index,failed\n0,maybe\n")
    with pytest.raises(ValueError, match="'failed'"):
        read_cases_csv(tmp_path / "bad.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(ValueError, match="no case rows"):
        read_cases_csv(tmp_path / "empty.csv")


def test_evaluate_command_names_a_bad_policy_or_baseline_before_running(tmp_path):
    from elm_footstep.cli import main

    for argv, flag in ((["--policy", "nope"], "--policy"), (["--baseline", str(tmp_path / "missing.xml")], "--baseline"),
                       (["--baseline", "ip-estimated:1:2:3"], "--baseline")):
        with pytest.raises(SystemExit) as exc:
            main(["evaluate", "--impulses", "2", "--out", str(tmp_path / "out"), *argv])
        assert str(exc.value).startswith(f"evaluate: {flag}: ")
    assert not (tmp_path / "out").exists()  # nothing was run
