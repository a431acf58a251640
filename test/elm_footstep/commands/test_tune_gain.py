"""tune-gain: the gain of a correction model's outputs chosen on pushes of a tuning seed, at a tiny size."""
import json
from dataclasses import replace

import pytest

from elm_footstep.cli import main
from elm_footstep.opelm import load_model, save_model
from elm_footstep.policies import make_policy, shipped_policy_name
from elm_footstep.trainer.gainsearch import choose
from repo_paths import REPO

SHIPPED = REPO / "config" / "models" / "starleth_footholds.slfn"


def test_tune_gain_writes_the_chosen_copy_with_its_gain_gate_and_scan(tmp_path):
    out, js = tmp_path / "gain", tmp_path / "gain.json"
    assert main(["tune-gain", str(SHIPPED), "--out", str(out), "--gains", "1", "2.5", "--impulses", "3",
                 "--seed", "4", "--quiet-gate", "0.3", "0.6", "--workers", "1", "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["seed"] == 4 and f["impulses"] == 3 and f["impulse_scale"] == 3.0
    assert (f["quiet_gate_low_mps"], f["quiet_gate_high_mps"]) == (0.3, 0.6)
    for g in ("1", "2.5"):
        assert f[f"gain_{g}_policy"] == f"trim:0.1:gated-stance:0.3:0.6:0.18:0.015:-0.025:0.9:0.85:{out}/gain_{g}.slfn"
        assert 0 <= f[f"gain_{g}_failures"] <= 3 and f[f"gain_{g}_mean_cost_all"] > 0
        assert load_model(out / f"gain_{g}.slfn").card["correction_gain"] == repr(float(g))
    assert "gain_2.5_mcnemar_p" in f and "gain_1_mcnemar_p" not in f
    rows = [{"gain": float(g), "failures": f[f"gain_{g}_failures"], "mean_cost_all": f[f"gain_{g}_mean_cost_all"]}
            for g in ("1", "2.5")]
    rows[1]["mcnemar_p"] = f["gain_2.5_mcnemar_p"]
    assert f["chosen_gain"] == choose(rows)["gain"]
    chosen = load_model(out / "model.xml")
    card = chosen.card
    assert card["correction_gain"] == repr(f["chosen_gain"]) and card["quiet_gate_mps"] == "0.3 0.6"
    assert card["quiet_rule"] == card["base_rule"] and "tuning seed 4" in card["correction_gain_tuning"]
    assert card["tune_gain_command"] == (f"elm-footstep tune-gain {SHIPPED} --out {out} --gains 1 2.5 --impulses 3 "
                                         "--seed 4 --impulse-scale 3 --quiet-gate 0.3 0.6")
    assert load_model(out / "model.slfn").card == card
    # the network is the file's (the policy applies the gain), and the policy runs behind the gate
    assert (chosen.output_scale == load_model(SHIPPED).output_scale).all()
    assert shipped_policy_name(out / "model.slfn").startswith("trim:0.1:gated-stance:0.3:0.6:")
    assert make_policy(str(out / "model.slfn")).correction_gain == f["chosen_gain"]


def test_the_choice_keeps_the_first_gain_unless_another_fails_fewer_at_p_005():
    def row(gain, failures, cost=10.0, p=None):
        r = {"gain": gain, "failures": failures, "mean_cost_all": cost}
        return r if p is None else {**r, "mcnemar_p": p}

    first = row(1.0, 20)
    assert choose([first, row(2.0, 17, p=0.75), row(3.0, 32, p=0.007)]) is first  # fewer, not significantly
    assert choose([first, row(2.0, 12, p=0.2), row(3.0, 14, p=0.01)])["gain"] == 3.0  # the only significant one
    assert choose([first, row(2.0, 12, 30.0, p=0.01), row(3.0, 12, 20.0, p=0.001)])["gain"] == 2.0  # tie: nearer 1
    assert choose([first, row(0.5, 12, 10.0, p=0.01), row(2.0, 12, 5.0, p=0.01)])["gain"] == 2.0  # as near: cheaper
    assert choose([first, row(1.5, 10, p=0.04), row(2.0, 12, p=0.001)])["gain"] == 1.5  # the fewest failures
    assert choose([first]) is first


@pytest.mark.parametrize("extra, says", [
    (["--gains", "0"], r"a gain must be in \(0, 10\]"), (["--gains", "nan"], r"a gain must be in \(0, 10\]"),
    (["--impulses", "0"], "--impulses must be >= 1"), (["--quiet-gate", "0.7", "0.3"], "LOW < HIGH"),
    (["--quiet-rule", "ip-stance:0.14:0.01:-0.015:0.9:0.85"], r"needs the gate it hands over through \(--quiet-gate"),
    (["--quiet-gate", "0.3", "0.6", "--quiet-rule", "ip:1.1:0.25"], "quiet_rule must be an ip-stance rule"),
    (["--quiet-gate", "0.3", "0.6", "--quiet-rule", "ip-stance:0.14:0.01:-0.015:0.9"], "quiet rule"),
    (["--quiet-gate", "0.3", "0.6", "--quiet-rule", "ip-stance:0.14:0.01:nan:0.9:0.85"], "quiet rule"),
])
def test_bad_arguments_are_refused_before_any_run(tmp_path, capsys, extra, says):
    import re

    assert main(["tune-gain", str(SHIPPED), "--out", str(tmp_path / "o"), *extra]) == 2
    assert re.search(says, capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_a_model_of_footholds_or_no_model_is_refused(tmp_path, capsys):
    model = load_model(SHIPPED)
    direct = save_model(replace(model, card={**model.card, "target": "foothold"}), tmp_path / "direct.slfn")
    assert main(["tune-gain", str(direct), "--out", str(tmp_path / "o")]) == 2
    assert "not corrections" in capsys.readouterr().err
    assert main(["tune-gain", str(tmp_path / "missing.slfn"), "--out", str(tmp_path / "o")]) == 2
    assert "missing.slfn" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_without_quiet_gate_the_cards_own_quiet_rule_and_gate_are_kept(tmp_path):
    """Go1's card names a quiet rule other than its base rule: tune-gain leaves it as it is."""
    go1 = REPO / "config" / "models" / "go1_footholds.slfn"
    card = load_model(go1).card
    out = tmp_path / "go1"
    assert main(["tune-gain", str(go1), "--out", str(out), "--gains", "1.5", "--impulses", "2", "--workers", "1"]) == 0
    chosen = load_model(out / "model.slfn").card
    assert (chosen["quiet_rule"], chosen["quiet_gate_mps"]) == (card["quiet_rule"], card["quiet_gate_mps"])
    assert chosen["quiet_rule"] != chosen["base_rule"] and chosen["correction_gain"] == "1.5"
    assert "behind the gate 0.35-0.7 m/s" in chosen["correction_gain_tuning"]
    assert "--quiet-gate" not in chosen["tune_gain_command"] and "--impulse-scale 2.5" in chosen["tune_gain_command"]


def test_a_quiet_rule_other_than_the_base_rule_is_written_to_the_card_and_run(tmp_path):
    """--quiet-rule: the robot walks with that stance while undisturbed; the corrections keep their base rule."""
    out, js = tmp_path / "quiet", tmp_path / "quiet.json"
    rule = "ip-stance:0.14:0.01:-0.015:0.9:0.85"
    assert main(["tune-gain", str(SHIPPED), "--out", str(out), "--gains", "2", "--impulses", "2", "--seed", "4",
                 "--quiet-gate", "0.25", "0.35", "--quiet-rule", rule, "--workers", "1", "--json", str(js)]) == 0
    f = json.loads(js.read_text())
    assert f["quiet_rule"] == rule
    assert f["gain_2_policy"] == f"trim:0.1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{out}/gain_2.slfn"
    card = load_model(out / "model.slfn").card
    assert (card["quiet_rule"], card["quiet_gate_mps"]) == (rule, "0.25 0.35")
    assert card["base_rule"] == load_model(SHIPPED).card["base_rule"] != rule
    assert f"from the quiet rule {rule}" in card["correction_gain_tuning"]
    assert card["tune_gain_command"].endswith(f"--quiet-gate 0.25 0.35 --quiet-rule {rule}")
    gated = make_policy(shipped_policy_name(out / "model.slfn"))
    inner = gated.base  # the trim's
    assert inner.quiet.outward_m == 0.14 and inner.quiet.forward_hind_m == -0.015
