"""`bench trot` nominal-walking figures at a tiny duration: the policy and the IP rule in the same run."""
import json

from elm_footstep.cli import main

KEYS = ("drift_in_place_m_per_min", "speed_ratio_min", "speed_ratio_max", "cost_per_5s_standing",
        "cost_per_5s_walking", "slips", "falls", "max_tracking_rms")


def test_bench_trot_reports_nominal_walking_beside_the_ip_rule(tmp_path):
    js = tmp_path / "trot.json"
    assert main(["bench", "trot", "--policy", "ip-wide:0.05", "--duration", "2.5", "--settle", "1.0",
                 "--workers", "2", "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["policy"] == "ip-wide:0.05" and f["cases"] == f["ip_cases"] == 9
    for key in KEYS:  # each figure for the policy and for the IP rule
        assert key in f and f"ip_{key}" in f, key
    assert f["falls"] == f["ip_falls"] == 0
    for prefix in ("", "ip_"):
        assert 0.0 <= f[prefix + "drift_in_place_m_per_min"] < 1.0  # standing still stays in place
        assert 0.5 < f[prefix + "speed_ratio_min"] <= f[prefix + "speed_ratio_max"] < 1.5
        assert f[prefix + "cost_per_5s_walking"] > f[prefix + "cost_per_5s_standing"] > 0.0
        assert isinstance(f[prefix + "slips"], int) and f[prefix + "slips"] >= 0
    for key in ("speed_ratio_vx0.2_wz+0.0", "speed_ratio_vx0.3_wz-0.3", "ip_speed_ratio_vx0.6_wz+0.0"):
        assert key in f
    assert abs(f["cost_ratio_standing"] - f["cost_per_5s_standing"] / f["ip_cost_per_5s_standing"]) < 1e-9
    assert abs(f["cost_ratio_walking"] - f["cost_per_5s_walking"] / f["ip_cost_per_5s_walking"]) < 1e-9
    assert f["cost_per_5s_walking"] != f["ip_cost_per_5s_walking"]  # another policy: other footholds
    from sim_bridge.cost import TERMS

    for prefix in ("", "ip_"):  # the walking cost by term adds up to the walking cost
        parts = [f[f"{prefix}cost_per_5s_walking_{t}"] for t in TERMS]
        assert min(parts) >= 0.0 and f[f"{prefix}cost_per_5s_walking_energy"] > 0.0
        assert abs(sum(parts) - f[prefix + "cost_per_5s_walking"]) < 1e-9 * f[prefix + "cost_per_5s_walking"]


def test_bench_trot_runs_on_another_physics_set_up_and_refuses_a_bad_one(tmp_path, capsys):
    figures = {}
    for physics in ("nominal", "friction=0.3,torso_mass=1.3"):
        js = tmp_path / f"{len(figures)}.json"
        assert main(["bench", "trot", "--duration", "2", "--settle", "1", "--workers", "1", "--physics", physics,
                     "--json", str(js)]) == 0
        figures[physics] = json.loads(js.read_text())
    assert figures["friction=0.3,torso_mass=1.3"]["physics"] == "friction=0.3,torso_mass=1.3"
    assert figures["nominal"]["cost_per_5s_walking"] != figures["friction=0.3,torso_mass=1.3"]["cost_per_5s_walking"]
    assert main(["bench", "trot", "--physics", "friction=-1"]) == 2
    assert "--physics" in capsys.readouterr().out
