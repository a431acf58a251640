"""`elm-footstep table1 --preset tiny` end to end: files, the JSON's keys and the figures' sanity."""
from __future__ import annotations

import json
import time

import pytest

from elm_footstep.cli import build_parser
from elm_footstep.commands import table1

KEYS = ["elm_test_error", "elm_numbers_stored", "elm_avg_time_s", "optimal_avg_time_s", "mdp_avg_time_s",
        "mdp_numbers_stored", "mdp_reached", "elm_compute_s", "optimal_compute_s", "n_starts"]


def _cli_args(*argv: str):
    """``elm-footstep table1 ARGV`` as the CLI parses it: its options and the ``run`` it dispatches to."""
    return build_parser().parse_args(["table1", *argv])


def test_registered_in_the_cli(tmp_path):
    # the CLI's `table1` imports the command module (not the stand-in for a module that failed to
    # import) and has its options
    args = _cli_args("--preset", "tiny", "--workers", "3", "--out", str(tmp_path))
    assert args._run is table1.run
    assert (args.preset, args.workers, args.out) == ("tiny", 3, str(tmp_path))


@pytest.mark.slow
def test_tiny_preset_end_to_end(tmp_path):
    out, js = tmp_path / "out", tmp_path / "t1.json"
    args = _cli_args("--preset", "tiny", "--out", str(out), "--json", str(js), "--seed", "1", "--workers", "2")
    t0 = time.perf_counter()
    assert args._run(args) == 0  # what `elm-footstep table1 ...` runs writes the files below
    assert time.perf_counter() - t0 < 60

    fig = json.loads(js.read_text())
    assert list(fig) == KEYS
    assert fig["n_starts"] == 20
    assert fig["elm_numbers_stored"] <= 906
    assert fig["mdp_numbers_stored"] == 2 * 25 * 25
    # every run of the coarse MDP fails to reach the 0.01 ball: the failure mode of the paper
    assert fig["mdp_reached"] == 0 and fig["mdp_avg_time_s"] == pytest.approx(5.0)
    # even the tiny ELM is close to the optimum, and far from the MDP
    assert fig["optimal_avg_time_s"] <= fig["elm_avg_time_s"] + 0.01  # (the goal is a ball, not the origin)
    assert fig["elm_avg_time_s"] < 1.10 * fig["optimal_avg_time_s"]
    assert 0 < fig["elm_test_error"] < 0.4
    assert fig["elm_compute_s"] * 20 < fig["optimal_compute_s"]  # loose: the machine is shared

    details = json.loads((out / "details.json").read_text())
    assert details["bvp_data_failed"] == 0 and details["bvp_data_solves"] == 100
    assert details["elm_reached"] == 20
    md = (out / "table1.md").read_text()
    assert "906" in md and "14,450" in md and "RMS over the test pairs" in md
    png = (out / "fig1.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    assert (out / "policy.xml").stat().st_size > 1000
