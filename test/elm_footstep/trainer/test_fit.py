"""fit_model: one OP-ELM fit, or an ensemble of fits averaged into one model (preset ``ensemble``)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from elm_footstep.opelm import OPELM, load_model
from elm_footstep.trainer import TrainerPreset
from elm_footstep.trainer.dataset import Dataset
from elm_footstep.trainer.fit import fit_model


def dataset(n: int = 800, seed: int = 0) -> Dataset:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 12))
    a = 0.01 * np.c_[np.tanh(X[:, 0] + X[:, 3]), X[:, 1] * X[:, 2] / 4] + 0.001 * rng.standard_normal((n, 2))
    return Dataset(X_train=X[:600], a_train=a[:600], X_test=X[600:], a_test=a[600:],
                   train_bags=[Path("case_00000")], test_bags=[Path("case_00001")], raw_train_tuples=600,
                   target="ip_correction")


def preset(**kw) -> TrainerPreset:
    return replace(TrainerPreset(name="t"), n_sigmoid=200, n_kernels=30, target="ip_correction", **kw)


def test_one_fit_is_the_default(tmp_path):
    data = dataset()
    fit = fit_model(data, preset(), tmp_path, seed=4)
    model = load_model(fit.binary_path)
    assert model.n_kernels == fit.n_kernels <= 30 and "ensemble_members" not in model.card
    alone = OPELM(n_kernels=30, n_sigmoid=200, random_state=4, sigmoid_gain=0.5).fit(data.X_train, data.a_train).model_
    np.testing.assert_allclose(model.predict(data.X_test), alone.predict(data.X_test), rtol=0, atol=1e-6)


def test_an_ensemble_is_the_mean_of_its_members_fits(tmp_path):
    data = dataset()
    fit = fit_model(data, preset(ensemble=3), tmp_path, seed=4)
    model = load_model(fit.xml_path)
    members = [OPELM(n_kernels=30, n_sigmoid=200, random_state=4 + 1000 * i, sigmoid_gain=0.5)
               .fit(data.X_train, data.a_train).model_ for i in range(3)]
    want = np.mean([m.predict(data.X_test) for m in members], axis=0)
    np.testing.assert_allclose(model.predict(data.X_test), want, rtol=0, atol=1e-6)
    card = model.card
    assert card["ensemble_members"] == "3" and card["random_state"] == "4 1004 2004"
    assert card["kernels"] == str(model.n_kernels) == str(fit.n_kernels)
    assert model.kernels.n_sigmoid == sum(m.kernels.n_sigmoid for m in members)
    member_rmse = [float(r) for r in card["ensemble_member_test_rmse_mm"].split()]
    assert len(member_rmse) == 3
    # the card's test error is the ensemble's own, and here averaging helps
    assert fit.test_rmse_mm == pytest.approx(float(card["test_rmse_mm"]), abs=1e-3)
    assert fit.test_rmse_mm < min(member_rmse)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_an_ensemble_size_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="ensemble must be an integer >= 1"):
        preset(ensemble=bad)
