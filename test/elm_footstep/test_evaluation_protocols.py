"""Issue 16, items 1-4 at a tiny size: the null model at any base, evaluate --baselines, every direction, the ball."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from elm_footstep import null_model
from elm_footstep.evaluation import compare, compare_baselines, read_cases_csv, run_cases, summarise
from elm_footstep.policies import make_policy, open_model
from elm_footstep.protocol import ProtocolParameters, sample_cases
from sim_bridge import BallThrow, Case, InvertedPendulumPolicy, Simulation, StanceOffsetPolicy

SHORT = ProtocolParameters(warmup_s=0.6, duration_s=0.4, impulse_scale=3.0)


def _model(tmp_path, name="m.slfn", bias=(0.0, 0.0), vy_weight=(0.0, 0.0), target="ip_correction"):
    """A linear SLFN: correction = bias + vy_weight * base_vy (feature 1), card target ``target``."""
    from elm_footstep.opelm import SLFN, KernelSet, save_model

    d = 12
    w = np.zeros((d, 2))
    w[1] = vy_weight
    model = SLFN(KernelSet(np.arange(d), np.zeros((0, d)), np.zeros(0), np.zeros((0, d)), np.zeros(0)),
                 w, np.zeros(2), np.zeros(d), np.ones(d), np.asarray(bias, dtype=float), np.ones(2))
    model.card = {"target": target}
    return save_model(model, tmp_path / name)


@pytest.fixture
def tiny_pool(tmp_path, monkeypatch):
    """Pools of 2 short cases, cached under tmp_path."""
    monkeypatch.setenv("ELM_FOOTSTEP_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(null_model, "POOL_CASES", 2)
    monkeypatch.setattr(null_model, "POOL_PROTOCOL", SHORT)
    return tmp_path


# ------------------------------------------------------------------ 1. the null model
def test_null_names_parse_any_base_and_say_what_is_wrong(tiny_pool):
    path = _model(tiny_pool, bias=(0.02, 0.01))
    pol = make_policy(f"null:offset:0.05:0:0:ip:1.1:0.25:{path}")  # a base with colons of its own
    assert isinstance(pol, null_model.NullModelPolicy) and isinstance(pol.base, StanceOffsetPolicy)
    assert pol.base.outward_m == 0.05 and pol.model_path == path
    assert isinstance(make_policy(f"null:ip:{path}").base, InvertedPendulumPolicy)
    for bad, says in ((f"null:{path}", "a base policy and a model file"), ("null:ip:m.txt", "must be a model file"),
                      (f"null::{path}", "a base policy"), (f"null:nope:{path}", "unknown foothold policy")):
        with pytest.raises(ValueError, match=says):
            make_policy(bad)
    with pytest.raises(ValueError, match="outputs footholds"):
        make_policy(f"null:ip:{_model(tiny_pool, 'f.slfn', target='foothold')}")
    assert not (tiny_pool / "cache").exists()  # naming the policy builds no pool


def test_the_pool_holds_the_models_touchdown_corrections_in_the_left_leg_frame(tiny_pool, monkeypatch):
    # a constant correction (0.02, 0.01) on the left legs, mirrored (0.02, -0.01) on the right legs
    const = null_model.correction_pool(_model(tiny_pool, bias=(0.02, 0.01)), open_model)
    assert len(const) > 8 and np.allclose(const, [0.02, 0.01], atol=1e-9)
    varied_path = _model(tiny_pool, "v.slfn", vy_weight=(0.1, -0.2))
    varied = null_model.correction_pool(varied_path, open_model)
    assert np.ptp(varied[:, 1]) > 1e-3  # the sizes the model's outputs take on its own states
    stats = null_model.pool_statistics(varied)
    assert stats["n"] == len(varied) and 0 < stats["median_abs_m"] <= stats["p90_abs_m"] <= stats["max_abs_m"]
    assert list((tiny_pool / "cache").glob("null_pool_*.npy"))  # cached on disk for the other workers
    monkeypatch.setattr(null_model, "build_pool", None)  # another process: reads it, builds nothing
    assert np.array_equal(null_model.correction_pool(varied_path, open_model), varied)  # read back, not rebuilt


def test_null_draws_are_per_case_and_swing_whatever_the_order(tiny_pool):
    path = _model(tiny_pool, vy_weight=(0.1, -0.2))
    spec = f"null:ip:{path}"
    pol = make_policy(spec)
    pool = pol.pool()
    pol.start_run((0, 1))
    a = [pol.correction(e, 0, (1, 3)) for e in range(20)]
    assert all(any(np.allclose(c, row) for row in pool) for c in a)  # rows of the pool (left leg: as they are)
    pol.start_run((0, 2))
    assert [pol.correction(e, 0, (1, 3)) for e in range(20)] != a  # another case, other draws
    pol.start_run((0, 1))
    assert [pol.correction(e, 0, (1, 3)) for e in reversed(range(20))][::-1] == a
    right = pol.correction(20, 1, (1, 3))
    assert any(np.allclose((right[0], -right[1]), row) for row in pool)  # a right leg: mirrored
    cases = sample_cases(3, 5, SHORT)
    forward = run_cases(cases, spec, workers=1)
    backward = run_cases(cases[::-1], spec, workers=1)[::-1]  # another order (and the same policy object reused)
    assert [r["cost"] for r in forward] == [r["cost"] for r in backward]
    base = run_cases(cases, "ip", workers=1)
    assert [r["cost"] for r in forward] != [r["cost"] for r in base]  # the corrections act


# ------------------------------------------------------------------ 2. evaluate --baselines
def _rows(failed, costs, policy="p"):
    return [{"index": i, "ix": 0.0, "iy": 0.0, "failed": f, "cost": c, "failure_reason": "tilt" if f else "",
             "policy": policy} for i, (f, c) in enumerate(zip(failed, costs))]


def test_compare_baselines_gives_one_flat_block_per_baseline():
    mine = _rows([False, False, True, False], [10.0, 20.0, 99.0, 30.0])
    a = _rows([True, False, False, False], [99.0, 40.0, 50.0, 60.0], "ip")
    b = _rows([False, True, True, False], [5.0, 99.0, 99.0, 15.0], "null:ip:m.slfn")
    out = compare_baselines(mine, [("ip", a), ("null:ip:m.slfn", b)])
    assert out["baselines"] == 2 and out["baseline1_policy"] == "ip" and out["baseline2_policy"] == "null:ip:m.slfn"
    assert out["all_survived_cases"] == 1 and out["mean_cost_all_survived"] == 30.0  # case 3 only
    assert out["baseline1_mean_cost_all_survived"] == 60.0 and out["baseline1_cost_ratio_all_survived"] == 0.5
    assert out["baseline2_cost_ratio_all_survived"] == 2.0
    for k, rows in ((1, a), (2, b)):
        assert {kk: out[f"baseline{k}_{kk}"] for kk in summarise(rows)} == summarise(rows)
        assert {kk: out[f"baseline{k}_{kk}"] for kk in compare(mine, rows)} == compare(mine, rows)
    assert out["baseline1_mcnemar_only_baseline_failed"] == 1 and out["baseline1_mcnemar_only_policy_failed"] == 1
    assert out["baseline2_failure_rate"] == 0.5 and "baseline2_failure_ci_high" in out
    with pytest.raises(ValueError, match="ip: 3 cases"):
        compare_baselines(mine, [("ip", a[:3])])


def test_evaluate_command_runs_several_baselines_and_keeps_the_old_keys(tmp_path):
    from elm_footstep.cli import main

    common = ["evaluate", "--impulses", "2", "--seed", "3", "--duration", "0.3", "--workers", "1", "--impulse-scale", "3"]
    main([*common, "--policy", "ip", "--out", str(tmp_path / "ip"), "--json", str(tmp_path / "ip.json")])
    out, js = tmp_path / "cmp", tmp_path / "cmp.json"
    main([*common, "--policy", "ip-wide:0.1", "--baseline", str(tmp_path / "ip" / "cases.csv"),
          "--baselines", f"{tmp_path / 'ip' / 'cases.csv'},ip-wide:0.05", "--out", str(out), "--json", str(js)])
    f = json.loads(js.read_text())
    assert f["baseline"].endswith("cases.csv") and "baseline_failure_rate" in f and "mcnemar_p" in f  # --baseline
    assert f["baselines"] == 2 and f["baseline1_policy"] == "ip" and f["baseline2_policy"] == "ip-wide:0.05"
    for k in (1, 2):
        for key in ("failure_rate", "failure_ci_low", "failure_ci_high", "mean_cost_success", "mcnemar_p",
                    "mcnemar_only_baseline_failed", "mcnemar_only_policy_failed", "cost_ratio",
                    "cost_ratio_all_survived"):
            assert f"baseline{k}_{key}" in f
        assert (out / f"fig5_baseline{k}.png").is_file() and (out / f"baseline{k}_cases.csv").is_file()
    ip = json.loads((tmp_path / "ip.json").read_text())
    assert f["baseline1_failure_rate"] == ip["failure_rate"] == f["baseline_failure_rate"]
    assert f["baseline1_mean_cost_all"] == pytest.approx(ip["mean_cost_all"])
    with pytest.raises(SystemExit, match="--baselines: "):
        main([*common, "--baselines", "ip,nope", "--out", str(tmp_path / "bad")])


# ------------------------------------------------------------------ 3. --directions all
def test_every_direction_keeps_each_cases_magnitude_command_and_time():
    half, every = sample_cases(40, 11, SHORT), sample_cases(40, 11, replace_protocol(SHORT, directions="all"))
    assert sample_cases(5, 11, replace_protocol(SHORT, directions="all")) == every[:5]  # case i stays case i
    for h, e in zip(half, every):
        assert (h.command, h.impulse.time_s, h.run_seed) == (e.command, e.impulse.time_s, e.run_seed)
        assert h.impulse.magnitude_kgmps == pytest.approx(e.impulse.magnitude_kgmps)
    angles = np.array([math.atan2(c.impulse.iy_kgmps, c.impulse.ix_kgmps) for c in every])
    assert (angles < 0).sum() >= 8 and (angles > 0).sum() >= 8  # both halves
    assert all(c.impulse.iy_kgmps >= 0 for c in half)
    assert ProtocolParameters().as_dict() == {k: v for k, v in replace_protocol(
        ProtocolParameters(), directions="all").as_dict().items() if k != "directions"}
    with pytest.raises(ValueError, match="directions must be one of"):
        ProtocolParameters(directions="some")
    assert ProtocolParameters.from_mapping({"directions": "all"}).directions == "all"


def test_evaluate_command_pushes_from_every_direction(tmp_path):
    from elm_footstep.cli import main

    common = ["evaluate", "--impulses", "3", "--seed", "4", "--duration", "0.2", "--workers", "1"]
    main([*common, "--directions", "all", "--out", str(tmp_path / "all"), "--json", str(tmp_path / "all.json")])
    assert json.loads((tmp_path / "all.json").read_text())["directions"] == "all"
    rows = read_cases_csv(tmp_path / "all" / "cases.csv")
    cases = sample_cases(3, 4)
    for r, c in zip(rows, cases):
        assert math.hypot(r["ix"], r["iy"]) == pytest.approx(c.impulse.magnitude_kgmps)


def replace_protocol(p: ProtocolParameters, **kw) -> ProtocolParameters:
    from dataclasses import replace

    return replace(p, **kw)


# ------------------------------------------------------------------ 4. the ball
def test_ball_cases_are_drawn_like_pushes():
    p = replace_protocol(SHORT, disturbance="ball", directions="all", ball_speed_range_mps=(4.0, 7.0))
    balls, pushes = sample_cases(30, 4, p), sample_cases(30, 4, SHORT)
    for b, c in zip(balls, pushes):
        assert b.impulse is None and b.command == c.command and b.ball.time_s == c.impulse.time_s
        assert 4.0 <= b.ball.speed_mps <= 7.0 and 0.0 <= b.ball.direction_rad < 2 * math.pi
    d = np.array([b.ball.direction_rad for b in balls])
    assert (d < math.pi).any() and (d > math.pi).any()
    half = sample_cases(30, 4, replace_protocol(p, directions="half"))
    assert all(math.pi <= b.ball.direction_rad <= 2 * math.pi for b in half)  # from the right: pushes to +y


def test_the_ball_meter_measures_a_hit_and_a_miss():
    sim = Simulation(with_ball=True)
    hit = sim.run(Case(ball=BallThrow(time_s=0.5, speed_mps=6.0, direction_rad=math.pi / 2), warmup_s=0.5,
                       duration_s=0.4))
    assert hit.ball_hit and hit.ball_incoming_kgmps == pytest.approx((0.0, -24.0), abs=1e-9)  # 4 kg at 6 m/s
    dx, dy = hit.ball_delivered_kgmps
    assert -24.5 < dy < -8.0 and abs(dx) < 0.3 * abs(dy)  # from the left: momentum towards -y, at most what it had
    miss = sim.run(Case(ball=BallThrow(time_s=0.5, height_offset_m=2.0), warmup_s=0.5, duration_s=0.4))
    assert miss.ball_hit is False and miss.ball_delivered_kgmps == (0.0, 0.0)
    push = sim.run(Case(warmup_s=0.3, duration_s=0.1))
    assert push.ball_hit is None and push.ball_delivered_kgmps is None


def test_evaluate_command_throws_the_ball(tmp_path):
    from elm_footstep.cli import main

    js = tmp_path / "ball.json"
    main(["evaluate", "--disturbance", "ball", "--ball-speed", "5", "6", "--impulses", "2", "--seed", "2",
          "--duration", "0.5", "--workers", "1", "--baselines", "ip-wide:0.05", "--out", str(tmp_path / "out"),
          "--json", str(js)])
    f = json.loads(js.read_text())
    assert f["disturbance"] == "ball" and f["directions"] == "all" and f["ball_speed_range_mps_low"] == 5.0
    assert 0 <= f["ball_hits"] <= 2 and f["ball_hit_rate"] == f["ball_hits"] / 2
    assert "baseline1_ball_hit_rate" in f and f["baseline1_paired_cases"] == 2  # paired by the ball's momentum
    rows = read_cases_csv(tmp_path / "out" / "cases.csv")
    assert all(isinstance(r["ball_hit"], bool) and 5.0 <= r["ball_speed_mps"] <= 6.0 for r in rows)
    for r in rows:
        assert math.hypot(r["ix"], r["iy"]) == pytest.approx(4.0 * r["ball_speed_mps"])  # its momentum at the throw
        assert r["ball_delivered_kgmps"] == pytest.approx(math.hypot(r["ball_delivered_x_kgmps"], r["ball_delivered_y_kgmps"]))
    assert (tmp_path / "out" / "fig5.png").is_file()
    with pytest.raises(SystemExit, match="--ball-speed is for --disturbance ball"):  # pushes have no ball speed
        main(["evaluate", "--ball-speed", "5", "6", "--impulses", "2", "--out", str(tmp_path / "push")])
    assert not (tmp_path / "push").exists()


def test_the_simulation_passes_the_cases_run_seed_through_wrappers():
    seen = []

    class Seeded(InvertedPendulumPolicy):
        def start_run(self, run_seed):
            seen.append(run_seed)

    sim = Simulation(policy=StanceOffsetPolicy(0.02, base=Seeded()))
    sim.run(Case(warmup_s=0.1, duration_s=0.1, run_seed=(3, 7)))
    sim.run(Case(warmup_s=0.1, duration_s=0.1))
    assert seen == [(3, 7), ()]
    assert [c.run_seed for c in sample_cases(3, 9)] == [(9, 0), (9, 1), (9, 2)]
