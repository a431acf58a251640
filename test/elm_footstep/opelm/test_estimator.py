"""OP-ELM: MRSR against LARS, the LARS tie, recovery of a known SLFN, budgets, PRESS, dtypes, errors."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import lars_path

from elm_footstep.opelm import OPELM, SLFN, KernelSet, kernel_bytes, mrsr
from elm_footstep.opelm.mrsr import _step_sizes, _sign_vectors


def zscore(A: np.ndarray) -> np.ndarray:
    A = A - A.mean(0)
    return A / A.std(0)


def smooth_problem(n: int = 1500, d: int = 6, seed: int = 0, noise: float = 0.01):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.5, 1.5, (n, d))
    Y = np.c_[np.sin(X[:, 0] + X[:, 1]) + 0.4 * X[:, 2] ** 2, np.cos(X[:, 3]) * X[:, 4] + 0.2 * X[:, 5]]
    return X, Y + noise * rng.standard_normal(Y.shape)


def test_mrsr_one_output_is_lars_until_first_sign_change():
    rng = np.random.default_rng(3)
    n, m = 200, 40
    H = np.asfortranarray(zscore(rng.standard_normal((n, m)) + 0.3 * rng.standard_normal((n, 1))))
    t = zscore(H[:, :5] @ rng.normal(size=5) + 0.5 * rng.standard_normal(n))
    _, active, coefs = lars_path(H, t, method="lar", max_iter=30)
    # up to the first step where sklearn's coefficients change sign
    signs = np.sign(coefs)
    first_flip = coefs.shape[1]
    for s in range(1, coefs.shape[1]):
        prev, cur = signs[:, s - 1], signs[:, s]
        if np.any((prev != 0) & (cur != 0) & (prev != cur)):
            first_flip = s
            break
    k = min(first_flip - 1, 25)
    assert k >= 8, "the test problem should allow a long comparison"
    res = mrsr(H, t[:, None], k)
    assert list(res.order) == list(active[:k])


def test_active_correlations_stay_tied():
    """Replay MRSR's path in float64 and check the active |correlations| are equal at each step."""
    rng = np.random.default_rng(5)
    n, m, p = 300, 60, 2
    H = np.asfortranarray(zscore(rng.standard_normal((n, m))))
    T = zscore(H[:, :6] @ rng.normal(size=(6, p)) + 0.3 * rng.standard_normal((n, p)))
    k = 15
    res = mrsr(H, T, k)
    order = res.order
    assert order.size == k
    # reconstruct the fit path: Y_{i} = (1-γ)Y_{i-1} + γ Ȳ_i  with γ from the criterion ratio
    Y = np.zeros_like(T)
    crits = res.criterion
    for i in range(1, k):
        A = order[:i]
        coef, *_ = np.linalg.lstsq(H[:, A], T, rcond=None)
        Ybar = H[:, A] @ coef
        gamma = 1.0 - crits[i] / crits[i - 1]
        Y = (1 - gamma) * Y + gamma * Ybar
        corr = np.abs(H[:, order[: i + 1]].T @ (T - Y)).sum(1)
        spread = (corr.max() - corr.min()) / corr.max()
        assert spread < 1e-9, f"step {i}: active correlations not tied (spread {spread:.2e})"
        inactive = np.setdiff1d(np.arange(m), order[: i + 1])
        assert np.abs(H[:, inactive].T @ (T - Y)).sum(1).max() <= corr.max() * (1 + 1e-9)


def test_step_rule_is_the_first_crossing():
    rng = np.random.default_rng(0)
    C = rng.normal(size=(50, 3))
    V = rng.normal(size=(50, 3))
    c = float(np.abs(C).sum(1).max()) * 1.2
    gam = _step_sizes(C, V, c, _sign_vectors(3))
    for u, v, g in zip(C, V, gam):
        grid = np.linspace(0, 1, 20001)
        f = np.abs(u[None, :] - grid[:, None] * v[None, :]).sum(1) - (1 - grid) * c
        crossing = grid[np.argmax(f >= 0)] if (f >= 0).any() else np.inf
        if np.isfinite(crossing):
            assert abs(g - crossing) < 2e-4
        else:
            assert not (g <= 1.0)


def test_recovers_a_known_slfn():
    rng = np.random.default_rng(11)
    d, p = 5, 2
    X = rng.uniform(-2, 2, (3000, d))
    kw = dict(n_sigmoid=200, linear=False, sigmoid_gain=2.0, dtype="float64", random_state=7)
    est = OPELM(n_kernels=30, **kw)
    # the truth: 10 kernels of the very pool the estimator will draw
    est_pool = OPELM(n_kernels=10, **kw)
    est_pool.fit(X, rng.normal(size=(3000, p)))  # only to get a model with the same input scaling
    truth = est_pool.model_
    beta = rng.normal(size=truth.output_weight.shape)
    truth = SLFN(truth.kernels, beta, np.zeros(p), truth.input_mean, truth.input_scale,
                 np.zeros(p), np.ones(p))
    Y = truth.predict(X)
    est.fit(X, Y)
    Xt = rng.uniform(-2, 2, (1000, d))
    err = np.sqrt(np.mean((est.predict(Xt) - truth.predict(Xt)) ** 2)) / np.std(truth.predict(Xt))
    assert err < 1e-8
    # the true kernels are among the selected ones
    ws = {tuple(np.round(w, 9)) for w in est.model_.kernels.sigmoid_weight}
    for w in truth.kernels.sigmoid_weight:
        assert tuple(np.round(w, 9)) in ws


def test_multi_output_selection_serves_both_outputs():
    X, Y = smooth_problem(seed=1)
    est = OPELM(n_kernels=120, n_sigmoid=500, random_state=0, dtype="float64").fit(X, Y)
    Xt, Yt = smooth_problem(seed=2, noise=0.0)
    P = est.predict(Xt)
    for j in range(2):
        r2 = 1 - np.mean((P[:, j] - Yt[:, j]) ** 2) / np.var(Yt[:, j])
        assert r2 > 0.96, f"output {j}: R² {r2:.3f}"
    # fitting each output alone with the same budget is no better than ~the joint model per output
    single = OPELM(n_kernels=120, n_sigmoid=500, random_state=0, dtype="float64").fit(X, Y[:, 0])
    e_single = np.mean((single.predict(Xt) - Yt[:, 0]) ** 2)
    assert np.mean((P[:, 0] - Yt[:, 0]) ** 2) < 3 * e_single


def test_float32_and_float64_storage_agree():
    X, Y = smooth_problem(seed=4)
    kw = dict(n_kernels=40, n_sigmoid=300, random_state=2)
    a = OPELM(dtype="float32", **kw).fit(X, Y)
    b = OPELM(dtype="float64", **kw).fit(X, Y)
    Xt, Yt = smooth_problem(seed=5, noise=0.0)
    ea = np.mean((a.predict(Xt) - Yt) ** 2)
    eb = np.mean((b.predict(Xt) - Yt) ** 2)
    assert abs(ea - eb) <= 0.05 * eb
    # the rankings agree on the leading kernels (float32 may reorder late near-ties only)
    assert list(a.ranking_[:15]) == list(b.ranking_[:15])
    assert a.model_.dtype == np.float32 and b.model_.dtype == np.float64


def test_press_picks_a_smaller_model_on_noise():
    rng = np.random.default_rng(8)
    X = rng.uniform(-1, 1, (400, 3))
    Y = X[:, :1] * 2 + 0.5 * rng.standard_normal((400, 1))  # linear truth, lots of noise
    est = OPELM(n_kernels=150, n_sigmoid=300, selection="press", random_state=0, dtype="float64").fit(X, Y)
    assert est.press_.shape == (150,)
    assert est.n_kernels_ < 60
    assert est.n_kernels_ == int(np.argmin(est.press_)) + 1
    # PRESS equals brute-force leave-one-out for the chosen size
    H = est.model_.kernels.columns(((X - est.model_.input_mean) / est.model_.input_scale))
    Hc = np.c_[np.ones(len(X)), H]
    T = (Y - Y.mean(0)) / Y.std(0)
    loo = []
    for i in range(0, 400, 40):
        keep = np.arange(400) != i
        c, *_ = np.linalg.lstsq(Hc[keep], T[keep], rcond=None)
        loo.append(float(((T[i] - Hc[i] @ c) ** 2).mean()))
    # PRESS is the mean over all points; compare on the same subsample via the formula
    Q, R = np.linalg.qr(np.c_[np.ones(400) / np.sqrt(400), zscore(H)])
    hdiag = (Q ** 2).sum(1)
    resid = T - Q @ (Q.T @ T)
    formula = ((resid[::40] / (1 - hdiag[::40, None])) ** 2).mean(1)
    np.testing.assert_allclose(formula, loo, rtol=1e-6)
    # and the estimator's PRESS curve at the chosen size is that formula over all points
    allpts = ((resid / (1 - hdiag[:, None])) ** 2).mean()
    np.testing.assert_allclose(est.press_[est.n_kernels_ - 1], allpts, rtol=1e-8)


def test_memory_budget_bounds_the_model():
    X, Y = smooth_problem(seed=6)
    est = OPELM(n_kernels=None, memory_bytes=4000, n_sigmoid=300, random_state=0).fit(X, Y)
    m = est.model_
    nbytes = (m.kernels.sigmoid_weight.nbytes + m.kernels.sigmoid_bias.nbytes + m.output_weight.nbytes
              + m.output_bias.nbytes + 8 * m.kernels.n_linear + m.kernels.gaussian_centre.nbytes
              + m.kernels.gaussian_width.nbytes + 2 * (m.input_mean.nbytes + m.output_mean.nbytes))
    assert nbytes <= 4000
    per = kernel_bytes(np.array([1]), 6, 2, 4)[0]
    assert nbytes + per > 4000 - 64  # it used the budget, not a fraction of it


def test_gaussian_and_mixed_pools():
    X, Y = smooth_problem(seed=7)
    est = OPELM(n_kernels=80, n_sigmoid=200, n_gaussian=200, random_state=1).fit(X, Y)
    kinds = est.model_.kernels
    assert kinds.n_gaussian > 0 and kinds.n_sigmoid > 0
    Xt, Yt = smooth_problem(seed=8, noise=0.0)
    assert est.score(Xt, Yt) > 0.95


def test_random_state_makes_it_deterministic():
    X, Y = smooth_problem(seed=9)
    a = OPELM(n_kernels=30, n_sigmoid=200, random_state=123).fit(X, Y)
    b = OPELM(n_kernels=30, n_sigmoid=200, random_state=123).fit(X, Y)
    c = OPELM(n_kernels=30, n_sigmoid=200, random_state=124).fit(X, Y)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    assert not np.array_equal(a.predict(X), c.predict(X))


def test_predict_one_matches_batch():
    X, Y = smooth_problem(seed=10)
    est = OPELM(n_kernels=50, n_sigmoid=200, n_gaussian=50, random_state=0).fit(X, Y)
    P = est.model_.predict(X[:20])
    for i in range(20):
        np.testing.assert_allclose(est.model_.predict_one(X[i]), P[i], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("bad, match", [
    (dict(X=np.zeros((10, 3, 1))), "2-D"),
    (dict(X=np.full((10, 3), np.nan)), "NaN or inf"),
    (dict(Y=np.r_[np.zeros(9), np.inf]), "NaN or inf"),
    (dict(Y=np.zeros(7)), "samples"),
    (dict(X=np.zeros((0, 3)), Y=np.zeros(0)), "empty"),
    (dict(X=np.array([["a", "b", "c"]] * 10)), "numeric"),
])
def test_bad_inputs_are_rejected_clearly(bad, match):
    X = bad.get("X", np.random.default_rng(0).normal(size=(10, 3)))
    Y = bad.get("Y", np.zeros(10))
    with pytest.raises((ValueError, TypeError), match=match):
        OPELM(n_kernels=3, n_sigmoid=10).fit(X, Y)


def test_budget_larger_than_pool_is_rejected():
    X, Y = smooth_problem(n=50, seed=0)
    with pytest.raises(ValueError, match="larger than the kernel pool"):
        OPELM(n_kernels=100, n_sigmoid=50, linear=True).fit(X, Y)
    with pytest.raises(ValueError, match="cannot hold even one kernel"):
        OPELM(n_kernels=None, memory_bytes=16, n_sigmoid=50).fit(X, Y)
    with pytest.raises(ValueError, match="selection"):
        OPELM(selection="loo", n_sigmoid=5, n_kernels=2).fit(X, Y)


def test_not_fitted_and_wrong_width():
    with pytest.raises(RuntimeError, match="not fitted"):
        OPELM().predict(np.zeros((2, 3)))
    X, Y = smooth_problem(n=100, seed=0)
    est = OPELM(n_kernels=5, n_sigmoid=20).fit(X, Y)
    with pytest.raises(ValueError, match="features"):
        est.predict(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="12|6"):
        est.model_.predict_one(np.zeros(2))


def test_constant_inputs_and_columns_are_harmless():
    X, Y = smooth_problem(n=300, seed=0)
    X[:, 2] = 4.0
    est = OPELM(n_kernels=20, n_sigmoid=50, random_state=0).fit(X, Y)
    assert 2 not in set(est.model_.kernels.linear_index)
    assert np.all(np.isfinite(est.predict(X)))


def test_kernelset_subset_keeps_kinds():
    ks = KernelSet(np.arange(3), np.ones((4, 3)) * np.arange(4)[:, None], np.arange(4.0),
                   np.zeros((2, 3)), np.ones(2))
    sub = ks.subset(np.array([8, 0, 4]))
    assert (sub.n_linear, sub.n_sigmoid, sub.n_gaussian) == (1, 1, 1)
    assert sub.sigmoid_bias[0] == 1.0


def test_slfn_evaluation_matches_the_documented_formula():
    """predict/predict_one (folded, exp-based) against the model file's formula with numpy's tanh in float64."""
    X, Y = smooth_problem(seed=12)
    for dtype in ("float32", "float64"):
        m = OPELM(n_kernels=80, n_sigmoid=200, n_gaussian=40, random_state=0, dtype=dtype,
                  sigmoid_gain=3.0).fit(X, Y).model_
        Xq = np.random.default_rng(1).uniform(-3, 3, (300, X.shape[1]))  # also outside the data: saturation
        ks = m.kernels.astype(np.float64)
        z = (Xq - m.input_mean.astype(np.float64)) / m.input_scale.astype(np.float64)
        H = ks.columns(z)
        ref = m.output_mean.astype(np.float64) + m.output_scale.astype(np.float64) * (
            H @ m.output_weight.astype(np.float64) + m.output_bias.astype(np.float64))
        tol = 2e-4 if dtype == "float32" else 1e-9
        scale = np.abs(ref).max()
        np.testing.assert_allclose(m.predict(Xq), ref, atol=tol * scale)
        np.testing.assert_allclose(np.array([m.predict_one(x) for x in Xq[:50]]), ref[:50], atol=tol * scale)
        big = np.full(X.shape[1], 1e6)  # far saturation: finite, no overflow warnings escaping
        assert np.all(np.isfinite(m.predict_one(big))) and np.all(np.isfinite(m.predict(big[None, :])))
