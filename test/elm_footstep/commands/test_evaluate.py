"""The evaluate command and the trot/sim benchmarks end to end, at a tiny size: their JSON keys."""
import json

from elm_footstep.cli import main


def test_evaluate_writes_the_summary_and_fig5(tmp_path):
    out, js = tmp_path / "eval", tmp_path / "eval.json"
    assert main(["evaluate", "--policy", "ip", "--impulses", "3", "--seed", "1", "--duration", "0.5",
                 "--workers", "1", "--json", str(js), "--out", str(out)]) == 0
    f = json.loads(js.read_text())
    for key in ("n", "failure_rate", "failure_ci_low", "failure_ci_high", "mean_cost_success"):
        assert key in f
    assert f["n"] == 3 and f["impulse_method"] == "force_window" and f["impulse_scale"] == 1.0
    assert (out / "fig5.png").stat().st_size > 10_000
    assert len((out / "cases.csv").read_text().splitlines()) == 4


def test_trot_and_sim_benchmarks_write_their_keys(tmp_path):
    js = tmp_path / "trot.json"
    assert main(["bench", "trot", "--duration", "2.5", "--settle", "1.5", "--workers", "2", "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["cases"] == 9 and f["falls"] == 0 and 0.0 <= f["max_tracking_rms"] < 0.3
    assert f["policy"] == "ip" and f["mean_cost_per_5s"] > 0.0
    js_wide = tmp_path / "trot_wide.json"  # another policy, same cases: other footholds, other figures
    assert main(["bench", "trot", "--duration", "2.5", "--settle", "1.5", "--workers", "2", "--policy", "ip-wide:0.1",
                 "--json", str(js_wide)]) == 0
    w = json.loads(js_wide.read_text())
    assert w["policy"] == "ip-wide:0.1" and w["falls"] == 0 and w["mean_cost_per_5s"] != f["mean_cost_per_5s"]
    assert main(["bench", "trot", "--policy", "ip-wide:nope"]) == 2
    assert main(["bench", "trot", "--policy", str(tmp_path / "missing.slfn")]) == 2
    js = tmp_path / "sim.json"
    assert main(["bench", "sim", "--seconds", "1", "--repeats", "1", "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["real_time_factor"] > 1.0 and f["qp_quadprog_us"] > 0.0
