"""elm_footstep.policies: the one reader and writer of foothold policy names."""
from __future__ import annotations

from dataclasses import replace
from repo_paths import REPO

import numpy as np
import pytest

from elm_footstep.policies import (FAMILIES, help_text, make_policy, preset_base_name, stance_name)
from elm_footstep.trainer.presets import PRESET_NAMES, load_preset
from sim_bridge import InvertedPendulumPolicy, StanceOffsetPolicy
from sim_bridge.live import LiveSimulation

DOCS = REPO / "docs" / "commands.md"


@pytest.fixture(scope="module")
def trotting():
    live = LiveSimulation(reset_on_fall=False)
    live.set_command(0.4, 0.0, 0.2)
    for _ in range(600):
        live.step()
    return live.sim.controller.state


def test_every_family_resolves_its_example_and_is_documented():
    docs = DOCS.read_text()
    text = help_text()
    for f in FAMILIES:
        assert make_policy(f.example) is not None
        assert f.usage in text
        assert f"`{f.usage.split(' or ')[0]}`" in docs, f"docs/commands.md does not list {f.usage}"


def test_shorthands_are_the_rules_they_stand_for(trotting):
    """ip-wide:O is ip-stance:O:0:0:1.1:1.1; ip-wide:O:G:C is offset:O:0:0:ip:G:C: the same footholds."""
    pairs = (("ip-wide:0.12", "ip-stance:0.12:0:0:1.1:1.1"), ("ip-wide:0.1:1.3:0.3", "offset:0.1:0:0:ip:1.3:0.3"),
             ("ip-stance:0:0:0:1.1:1.1", "ip"), ("inverted-pendulum", "ip:1.1:0.25"))
    for a, b in pairs:
        pa, pb = make_policy(a), make_policy(b)
        for leg in range(4):
            assert pa.foothold_xy(trotting, leg) == pb.foothold_xy(trotting, leg), (a, b, leg)
    wide = make_policy("ip-wide:0.1:1.3:0.3")
    assert isinstance(wide, StanceOffsetPolicy) and wide.base.clamp_m == 0.3 and wide.base.feedback_gain == 1.3


def test_offset_wraps_any_policy():
    pol = make_policy("offset:0.05:0.01:-0.02:ip-random:0.03")
    assert isinstance(pol, StanceOffsetPolicy) and pol.outward_m == 0.05
    assert (pol.forward_front_m, pol.forward_hind_m) == (0.01, -0.02) and pol.base.sigma_m == 0.03
    with pytest.raises(ValueError, match="an offset of an offset"):
        make_policy("offset:0:0:0:offset:0:0:0:ip")


def test_gated_wraps_any_policy():
    from sim_bridge import DisturbanceGatedPolicy

    pol = make_policy("gated:0.3:0.6:offset:0.05:0:0:ip")
    assert isinstance(pol, DisturbanceGatedPolicy) and (pol.low_mps, pol.high_mps) == (0.3, 0.6)
    assert isinstance(pol.base, StanceOffsetPolicy) and pol.base.outward_m == 0.05
    with pytest.raises(ValueError, match="a gate around a gate"):
        make_policy("gated:0.3:0.6:gated:0.1:0.2:ip")


def test_gated_stance_hands_over_from_a_stance_rule(trotting):
    from sim_bridge import DisturbanceGatedPolicy

    pol = make_policy("gated-stance:0.35:0.7:0.1:0:0:0.8:0.79:ip-base:go1")
    assert isinstance(pol, DisturbanceGatedPolicy) and (pol.low_mps, pol.high_mps) == (0.35, 0.7)
    quiet = make_policy("ip-stance:0.1:0:0:0.8:0.79")
    assert isinstance(pol.quiet, StanceOffsetPolicy)
    for leg in range(4):  # trotting at 0.4 m/s: no disturbance, the quiet rule's footholds
        assert pol.foothold_xy(trotting, leg) == quiet.foothold_xy(trotting, leg)
    with pytest.raises(ValueError, match="a gate around a gate"):
        make_policy("gated-stance:0.35:0.7:0.1:0:0:0.8:0.79:gated:0.1:0.2:ip")


def test_hold_keeps_a_gate_open():
    from sim_bridge import DisturbanceGatedPolicy

    pol = make_policy("trim:0.1:hold:0.8:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:ip-base:medium_tuned")
    gate = pol.base
    assert isinstance(gate, DisturbanceGatedPolicy) and (gate.low_mps, gate.high_mps, gate.hold_s) == (0.25, 0.35, 0.8)
    assert isinstance(gate.quiet, StanceOffsetPolicy) and gate.quiet.outward_m == 0.14
    assert make_policy("hold:0:gated:0.3:0.6:ip").hold_s == 0.0
    assert make_policy("gated:0.3:0.6:ip").hold_s == 0.0
    with pytest.raises(ValueError, match="a gate around a gate"):
        make_policy("gated:0.3:0.6:hold:1:gated:0.1:0.2:ip")


def test_a_shipped_models_policy_is_its_card_s(tmp_path):
    """The model with the velocity trim, behind its card's quiet-rule gate where the card names one."""
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.policies import card_quiet_gate, gated_stance_name, shipped_policy_name  # noqa: F401 - re-exported

    starleth, go1 = shipped_model("starleth"), shipped_model("go1")
    assert shipped_policy_name(starleth) == f"trim:0.1:gated-stance:0.25:0.35:0.14:0.01:-0.015:0.9:0.85:{starleth}"
    assert shipped_policy_name(go1) == f"trim:0.1:gated-stance:0.35:0.7:0.1:0.0:0.0:0.8:0.79:{go1}"
    assert load_preset("go1").quiet_card() == {"quiet_rule": "ip-stance:0.1:0:0:0.8:0.79", "quiet_gate_mps": "0.35 0.7"}
    name = gated_stance_name(0.3, 0.6, (0.05, 0.01, -0.02, 1.0, 0.9), "ip")
    pol = make_policy(name)
    assert name == "gated-stance:0.3:0.6:0.05:0.01:-0.02:1.0:0.9:ip" and pol.quiet.forward_hind_m == -0.02
    assert card_quiet_gate({"quiet_rule": ""}) is None
    for card, says in (({"quiet_rule": "ip"}, "must be an ip-stance rule"),
                       ({"quiet_rule": "ip-stance:0.1:0:0:0.8"}, "4 arguments"),
                       ({"quiet_rule": "ip-stance:0.1:0:0:0.8:0.79"}, "0 arguments"),
                       ({"quiet_rule": "ip-stance:0.1:0:0:0.8:0.79", "quiet_gate_mps": "0.7 0.35"}, "LOW < HIGH")):
        with pytest.raises(ValueError, match=says):
            card_quiet_gate(card)
    with pytest.raises(ValueError, match="preset 'go1': the card's quiet rule"):
        replace(load_preset("go1"), quiet_gate_mps=(0.5, 0.5))


@pytest.mark.parametrize("bad, says", [
    ("gated:0.3:ip", "2 arguments"), ("gated:0.6:0.3:ip", "LOW_MPS < HIGH_MPS"),
    ("gated-stance:0.3:0.6:0.1:0:0:0.8:ip", "7 arguments"), ("gated-stance:0.3:0.6:0.1:0:0:0.8:x:ip", "could not"),
    ("gated-stance:0.6:0.3:0.1:0:0:0.8:0.8:ip", "LOW_MPS < HIGH_MPS"),
    ("hold:1", "1 arguments"), ("hold:-1:gated:0.3:0.6:ip", "SECONDS >= 0"), ("hold:nan:gated:0.3:0.6:ip", "not finite"),
    ("hold:1:ip-base:medium_tuned", "must be a gated or gated-stance name"), ("hold:1:gated:0.6:0.3:ip", "LOW_MPS"),
    ("", "a foothold policy name is needed"), ("ip:1.1", "use ip or ip:GAIN:CLAMP_M"),
    ("ip:1.1:0", "clamp must be > 0"), ("ip-stance:0.1:0:0:1", "4 arguments"),
    ("ip-stance:0.9:0:0:1:1", "outward_m"), ("ip-random:x", "could not convert"),
    ("ip-random:nan", "not finite"), ("offset:0.1:0:0", "3 arguments"), ("ip-base:nope", "unknown preset"),
    ("no-such-policy", "unknown foothold policy"), ("x" * 5000, "unknown foothold policy"),
])
def test_bad_names_say_how_to_write_them(bad, says):
    with pytest.raises(ValueError, match=says):
        make_policy(bad)


def test_the_writers_read_back():
    numbers = (0.18, 0.015, -0.025, 0.9, 0.85)
    name = stance_name(numbers)
    assert name == "ip-stance:0.18:0.015:-0.025:0.9:0.85"
    pol = make_policy(name)
    assert (pol.outward_m, pol.forward_front_m, pol.forward_hind_m) == numbers[:3]
    assert (pol.base.feedback_gain, pol.base.lateral_gain) == numbers[3:]
    for preset in PRESET_NAMES:
        p = load_preset(preset)
        if p.base_model:
            assert preset_base_name(p) == p.base_model
            p = replace(p, base_model="m.slfn", base_outward_m=0.05, target="ip_correction")
            assert preset_base_name(p) == "offset:0.05:0.0:0.0:m.slfn"
            continue
        name = preset_base_name(p)
        assert name == ("ip" if p.base_rule_numbers() == (0.0, 0.0, 0.0, 1.1, 1.1) else stance_name(p.base_rule_numbers()))
        assert type(make_policy(f"ip-base:{preset}")) is type(make_policy(name))
    assert isinstance(make_policy("ip-base:tiny"), InvertedPendulumPolicy)


def test_a_model_file_name_gives_the_learned_policy_with_its_cards_base(trotting):
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.opelm import load_model

    path = shipped_model()
    pol = make_policy(str(path))
    card = load_model(path).card
    base = make_policy(card["base_rule"])
    assert pol.target == "base_correction"
    # leg 0 (LF) is not mirrored: the foothold is the model's output plus the card's base rule
    want = np.clip(pol.model.predict_one(trotting.features(0)) + base.foothold(trotting, 0), -0.4, 0.4)
    np.testing.assert_allclose(pol.foothold(trotting, 0), want, atol=1e-9)


def _gained_copy(path, tmp_path, gain: str, **card):
    from dataclasses import replace as replace_model

    from elm_footstep.opelm import load_model, save_model

    model = load_model(path)
    return save_model(replace_model(model, card={**model.card, "correction_gain": gain, **card}),
                      tmp_path / f"gain_{gain}.slfn")


def test_a_cards_correction_gain_scales_the_learned_correction_alone(trotting, tmp_path):
    """correction_gain G: the footholds are the card's base rule plus G times the file's network, leg by leg
    and in the four-leg path; the base rule is not scaled."""
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.opelm import load_model

    path = shipped_model()
    file_model = load_model(path)
    base = make_policy(file_model.card["base_rule"])
    pol = make_policy(str(_gained_copy(path, tmp_path, "2.5")))
    assert pol.correction_gain == 2.5
    four = pol.footholds(trotting)
    for leg in (0, 1, 2, 3):
        a = pol.foothold(trotting, leg)
        np.testing.assert_allclose(four[leg], a, atol=1e-6)
    x = trotting.features(0)  # leg 0 (LF) is not mirrored
    correction = file_model.predict_one(x)
    assert np.abs(correction).max() > 1e-4  # a correction to scale
    want = np.clip(2.5 * correction + base.foothold(trotting, 0), -0.4, 0.4)
    np.testing.assert_allclose(pol.foothold(trotting, 0), want, atol=1e-6)


@pytest.mark.parametrize("gain, says", [("two", "must be a number"), ("nan", r"must be in \(0, 10\]"),
                                        ("0", r"must be in \(0, 10\]"), ("-1", r"must be in \(0, 10\]"),
                                        ("11", r"must be in \(0, 10\]")])
def test_a_bad_correction_gain_names_the_file_and_the_entry(tmp_path, gain, says):
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.opelm import ModelFileError

    path = _gained_copy(shipped_model(), tmp_path, gain)
    with pytest.raises(ModelFileError, match=f"gain_{gain}.slfn.*correction_gain {says}"):
        make_policy(str(path))


def test_a_model_of_footholds_takes_no_correction_gain(tmp_path):
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.opelm import ModelFileError

    path = _gained_copy(shipped_model(), tmp_path, "2", target="foothold")
    with pytest.raises(ModelFileError, match="correction_gain is for a model of corrections"):
        make_policy(str(path))
