"""The contact force distribution QP: friction pyramid, minimum normal force, wrench reproduction."""
import numpy as np
import pytest

from sim_bridge.force_distribution import ContactForceDistribution

FEET = np.array([[0.25, 0.185, -0.41], [0.25, -0.185, -0.41], [-0.25, 0.185, -0.41], [-0.25, -0.185, -0.41]])


def check_constraints(f, mu=0.7, fmin=2.0):
    assert np.all(f[:, 2] >= fmin - 1e-6)
    assert np.all(np.abs(f[:, 0]) <= mu * f[:, 2] + 1e-6)
    assert np.all(np.abs(f[:, 1]) <= mu * f[:, 2] + 1e-6)


def test_feasible_wrench_is_reproduced_with_four_legs():
    qp = ContactForceDistribution()
    rng = np.random.default_rng(0)
    for _ in range(50):
        w = np.r_[rng.normal(0, 20, 2), 263 + rng.normal(0, 20), rng.normal(0, 4, 3)]
        f = qp.solve(FEET, w)
        check_constraints(f)
        achieved = qp.wrench_matrix(FEET) @ f.ravel()
        assert achieved == pytest.approx(w, abs=0.05)


def test_infeasible_wrench_respects_the_pyramid():
    qp = ContactForceDistribution()
    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 4):
        for _ in range(20):
            w = np.r_[rng.normal(0, 300, 3), rng.normal(0, 60, 3)]
            f = qp.solve(FEET[:n], w)
            check_constraints(f)


def test_list_and_array_solves_agree():
    qp = ContactForceDistribution()
    w = np.array([15.0, -5.0, 280.0, 2.0, -3.0, 1.0])
    feet = FEET[[0, 3]]
    assert np.allclose(qp.solve(feet, w).ravel(), qp.solve_list([tuple(r) for r in feet], w))


def test_fast_path_is_bitwise_quadprog():
    """solve_list's unconstrained fast path (1-3 legs) returns exactly quadprog's forces; problems
    with an active constraint go to quadprog."""
    import quadprog

    qp = ContactForceDistribution()
    rng = np.random.default_rng(2)
    for n in (1, 2, 3, 4):
        for _ in range(400):
            feet = FEET[rng.choice(4, n, replace=False)] + rng.normal(0, 0.05, (n, 3))
            w = np.r_[rng.normal(0, 30, 2), 263 + rng.normal(0, 80), rng.normal(0, 8, 3)]
            f = qp.solve_list([tuple(r) for r in feet.tolist()], w)
            at, at_t, _, as_, h, g, reg, c, b = qp._buffers[n]
            assert f == quadprog.solve_qp(h, g, c, b, 0)[0].tolist()
    assert qp.fast_solves > 500 and qp.quadprog_solves > 400  # both paths exercised
