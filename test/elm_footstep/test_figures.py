"""Fig. 3 and Fig. 2 of a tiny campaign: written by `train` next to the model, and by `elm-footstep figures`."""
import json
from dataclasses import replace

import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A finished two-case tiny campaign with its model (about half a minute on 2 cores)."""
    from elm_footstep.trainer import load_preset, train

    out = tmp_path_factory.mktemp("figures") / "campaign"
    summary = train(replace(load_preset("tiny"), n_cases=2, eval_cases=0), out, seed=1, workers=2)
    return out, summary


def test_train_writes_the_figures_next_to_the_model(campaign):
    out, summary = campaign
    from elm_footstep.figures import FIG2_TOP, FIG3

    assert (out / "model.slfn").is_file()
    names = summary["figures"].split("; ")
    assert FIG3 in names and FIG2_TOP in names  # the frames too where an OpenGL backend exists
    for name in names:
        assert (out / name).stat().st_size > 10_000, name
    assert json.loads((out / "summary.json").read_text())["figures"] == summary["figures"]


def test_figures_command_on_a_finished_campaign(campaign, tmp_path):
    out, _ = campaign
    from elm_footstep.cli import main

    assert main(["figures", "--campaign", str(out), "--out", str(tmp_path / "figs"), "--case", "1", "--no-frames"]) == 0
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == ["fig2_push_footholds.png", "fig3_training_data.png"]
    assert main(["figures", "--campaign", str(out), "--out", str(tmp_path / "x"), "--case", "7"]) == 2
    assert main(["figures", "--campaign", str(tmp_path / "nothing")]) == 2


def test_fig2_replays_the_campaigns_optimum_and_degrades_without_gl(campaign, tmp_path, monkeypatch):
    out, _ = campaign
    import elm_footstep.video
    from elm_footstep.figures import FIG2_FRAMES, pick_case, write_campaign_figures
    from elm_footstep.trainer.campaign import finished_cases

    monkeypatch.setattr(elm_footstep.video, "render_frames", lambda *a, **k: ([], "no OpenGL backend (test)"))
    done = write_campaign_figures(out, tmp_path, max_bags=1)
    assert done.case_index == pick_case(out)
    result = finished_cases(out)[done.case_index]
    assert done.rollout_costs["optimised"] == pytest.approx(result.cost, rel=1e-9)  # the campaign's rollout, again
    assert done.rollout_costs["base policy"] == pytest.approx(result.ip_cost, rel=1e-9)
    assert any("no OpenGL backend (test)" in n for n in done.notes) and not (tmp_path / FIG2_FRAMES).exists()
    assert len(done.paths) == 2 and all(p.stat().st_size > 10_000 for p in done.paths)


def test_state_of_features_gives_back_its_features():
    from elm_footstep.figures import state_of_features

    x = np.array([0.3, -0.2, 0.01, 0.05, -0.04, 0.25, 0.41, 0.03, -0.02, 0.3, 0.2, 0.6])
    assert np.allclose(state_of_features(x).features(0), x, atol=1e-12)
