"""average_models: an ensemble of SLFNs as one SLFN, exact for any members' normalisation; its refusals."""
from __future__ import annotations

import numpy as np
import pytest

from elm_footstep.opelm import OPELM, average_models, load_model, save_model


def problem(n: int = 600, d: int = 5, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.5, 1.5, (n, d))
    Y = np.c_[np.sin(X[:, 0] + X[:, 1]) + 0.4 * X[:, 2] ** 2, np.cos(X[:, 3]) * X[:, 4]]
    return X, Y + 0.01 * rng.standard_normal(Y.shape)


def fit(X, Y, seed, n_kernels=40, **kw):
    kw.setdefault("dtype", "float64")
    return OPELM(n_kernels=n_kernels, n_sigmoid=150, random_state=seed, **kw).fit(X, Y).model_


def test_members_on_the_same_data_average_exactly_with_every_kernel_kind():
    X, Y = problem()
    members = [fit(X, Y, s, n_kernels=170, n_gaussian=30) for s in range(3)]
    assert all(m.kernels.n_gaussian > 0 and m.kernels.n_linear > 0 for m in members)
    ens = average_models(members)
    want = np.mean([m.predict(X) for m in members], axis=0)
    np.testing.assert_allclose(ens.predict(X), want, rtol=0, atol=1e-12)
    # the members' linear kernels on the same input became one kernel
    assert ens.kernels.n_linear == len(set(np.concatenate([m.kernels.linear_index for m in members])))
    assert ens.kernels.n_sigmoid == sum(m.kernels.n_sigmoid for m in members)
    assert ens.kernels.n_gaussian == sum(m.kernels.n_gaussian for m in members)
    assert ens.card["ensemble_members"] == "3"
    # and the ensemble is not one of its members: they do differ
    assert np.abs(members[0].predict(X) - want).max() > 1e-4


def test_members_normalised_differently_give_the_weighted_mean():
    X, Y = problem()
    # each member sees a different slice, shifted and scaled: different input and output normalisations
    members = [fit(X[100 * s:100 * s + 400] * (1 + s) + s, Y[100 * s:100 * s + 400] * (1 + 0.5 * s), s)
               for s in range(3)]
    Xq = X * 1.5 + 1.0
    w = [1.0, 2.0, 3.0]
    ens = average_models(members, weights=w)
    want = np.average([m.predict(Xq) for m in members], axis=0, weights=w)
    np.testing.assert_allclose(ens.predict(Xq), want, rtol=0, atol=1e-11)
    np.testing.assert_allclose(ens.predict_one(Xq[3]), want[3], rtol=0, atol=1e-11)


def test_float32_members_average_within_float32_and_every_path_agrees(tmp_path):
    X, Y = problem()
    members = [fit(X, Y, s, dtype="float32") for s in range(4)]
    ens = average_models(members)
    assert ens.dtype == np.float32
    want = np.mean([m.predict(X) for m in members], axis=0)
    np.testing.assert_allclose(ens.predict(X), want, rtol=0, atol=2e-5)
    each = ens.predict_each(X[:50])
    ones = np.array([ens.predict_one(x) for x in X[:50]])
    np.testing.assert_array_equal(each, ones)
    # the ensemble is an ordinary model file
    for name in ("ens.slfn", "ens.xml"):
        save_model(ens, tmp_path / name)
        back = load_model(tmp_path / name)
        np.testing.assert_allclose(back.predict(X), ens.predict(X), rtol=0, atol=1e-6)
        assert back.card["ensemble_members"] == "4"


def test_one_member_is_itself():
    X, Y = problem()
    m = fit(X, Y, 0)
    np.testing.assert_allclose(average_models([m]).predict(X), m.predict(X), rtol=0, atol=1e-12)


def test_refusals_are_specific():
    X, Y = problem()
    a, b = fit(X, Y, 0), fit(X, Y, 1)
    with pytest.raises(ValueError, match="at least one model"):
        average_models([])
    with pytest.raises(ValueError, match="maps 4 inputs"):
        average_models([a, fit(X[:, :4], Y, 2)])
    with pytest.raises(ValueError, match="stored in float32"):
        average_models([a, fit(X, Y, 2, dtype="float32")])
    for bad in ([1.0], [1.0, -1.0], [0.0, 0.0], [1.0, np.nan]):
        with pytest.raises(ValueError, match="weights must be 2 finite non-negative"):
            average_models([a, b], weights=bad)
    g = fit(X, Y, 3, n_gaussian=30)
    with pytest.raises(ValueError, match="Gaussian kernels can only be averaged"):
        average_models([g, fit(X * 2.0, Y, 4, n_gaussian=30)])
    average_models([g, fit(X * 2.0, Y, 4)])  # the member rescaled has no Gaussian kernels: fine
    named = fit(X, Y, 5, output_names=["a", "b"])
    with pytest.raises(ValueError, match="output_names differ"):
        average_models([named, fit(X, Y, 6, output_names=["b", "a"])])
