"""The time-optimal BVP of eq. (7) checked against the problem's structure, and the closed-loop simulator."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from elm_footstep.timeopt.closedloop import simulate
from elm_footstep.timeopt.problem import (
    dynamics,
    pmp_bc,
    project_to_disk,
    sample_pairs,
    solve_many,
    solve_time_optimal,
    time_to_reach,
    zoh_step,
)

STARTS = [(0.55, -0.92), (-1.84, -1.93), (1.25, 1.65), (-0.3, 0.05), (1.9, -1.7), (0.02, 0.01)]


@pytest.fixture(scope="module")
def solutions():
    return [solve_time_optimal(x0, seed=(7, i)) for i, x0 in enumerate(STARTS)]


def test_solutions_converge_and_end_at_the_origin(solutions):
    for tr in solutions:
        assert tr.converged, tr.message
        assert tr.T > 0
        np.testing.assert_allclose(tr.state(0.0), tr.x0, atol=1e-9)
        assert np.linalg.norm(tr.state(tr.T)) < 1e-7
        assert abs(np.linalg.norm(tr.costate(tr.T)) - 1.0) < 1e-7  # the unit-norm costate condition


def test_action_is_on_the_unit_circle(solutions):
    for tr in solutions:
        t = np.linspace(0.0, tr.T, 301)
        np.testing.assert_allclose(np.linalg.norm(tr.action(t), axis=1), 1.0, atol=1e-12)


def test_hamiltonian_is_constant_and_one(solutions):
    """H = p1·x2 + ‖p‖ is conserved along an extremal; the free final time makes it 1."""
    for tr in solutions:
        t = np.linspace(0.0, tr.T, 501)
        H = tr.hamiltonian(t)
        assert np.max(np.abs(H - 1.0)) < 1e-6, (tr.x0, np.max(np.abs(H - 1.0)))


def test_costate_equations_hold(solutions):
    """ṗ1 = 0 and ṗ2 = −p1: p1 is constant and p2 linear in t."""
    for tr in solutions:
        t = np.linspace(0.0, tr.T, 101)
        p = tr.costate(t)
        np.testing.assert_allclose(p[:, 0], p[0, 0], atol=1e-9)
        np.testing.assert_allclose(p[:, 1], p[0, 1] - p[0, 0] * t, atol=1e-7)


def test_forward_simulation_of_the_optimal_action_reaches_the_origin(solutions):
    """Integrate the plant, not the collocation: the action of eq. (8) from the costate must steer x0 to 0 in T."""
    for tr in solutions:
        p0 = tr.costate(0.0)

        def rhs(t, x):
            p = np.array([p0[0], p0[1] - p0[0] * t])
            return dynamics(x, p / np.linalg.norm(p))

        out = solve_ivp(rhs, (0.0, tr.T), tr.x0, rtol=1e-10, atol=1e-12)
        assert np.linalg.norm(out.y[:, -1]) < 1e-5


def test_matches_independent_shooting(solutions):
    """Extremals of a linear time-optimal problem are unique: shooting on (costate angle, T) agrees."""
    for tr in solutions[:4]:
        x0 = tr.x0

        def end_state(z):
            ang, T = z
            p0 = np.array([np.cos(ang), np.sin(ang)])

            def rhs(t, x):
                p = np.array([p0[0], p0[1] - p0[0] * t])
                return dynamics(x, p / np.linalg.norm(p))

            return solve_ivp(rhs, (0.0, T), x0, rtol=1e-11, atol=1e-12).y[:, -1]

        p0 = tr.costate(0.0)
        guess = (np.arctan2(p0[1], p0[0]) + 0.05, tr.T * 1.05)  # a nearby, not the same, start
        ang, T = fsolve(end_state, guess, xtol=1e-12)
        assert np.linalg.norm(end_state((ang, T))) < 1e-7
        assert abs(T - tr.T) < 1e-5


def test_not_a_straight_line_when_x2_is_zero():
    """From (a, 0) moving x1 alone takes |a| s; building up x2 with u2 is faster, so T < |a|."""
    tr = solve_time_optimal((1.5, 0.0))
    assert tr.converged and tr.T < 1.5 - 1e-3


def test_boundary_residuals():
    ya = np.array([1.0, 2.0, 0.6, 0.8, 1.0])
    yb = np.array([0.0, 0.0, 0.6, 0.8, 1.0])
    np.testing.assert_allclose(pmp_bc(ya, yb, np.array([1.0, 2.0])), 0.0, atol=1e-15)
    assert pmp_bc(ya, yb * 2, np.array([1.0, 2.0]))[4] == pytest.approx(3.0)


def test_retry_from_another_guess():
    """Far outside the training box the straight-line guess fails; a seeded retry converges."""
    tr = solve_time_optimal((4.7, 3.9), seed=0)
    assert tr.converged and tr.tries > 1
    t = np.linspace(0.0, tr.T, 201)
    assert np.linalg.norm(tr.state(tr.T)) < 1e-7 and np.max(np.abs(tr.hamiltonian(t) - 1.0)) < 1e-6
    assert solve_time_optimal((4.7, 3.9), seed=0).T == tr.T  # seeded: the same retries every time


def test_failure_is_reported_not_dropped():
    tr = solve_time_optimal((1.9, 1.9), max_tries=2, max_nodes=12)  # too few nodes to converge
    assert not tr.converged and tr.tries == 2 and tr.message
    with pytest.raises(RuntimeError):
        tr.state(0.0)
    with pytest.raises(ValueError):
        solve_time_optimal((0.0, 0.0))


def test_results_do_not_depend_on_worker_count():
    starts = np.random.default_rng(3).uniform(-2, 2, size=(6, 2))
    one = solve_many(starts, seed=5, workers=1)
    two = solve_many(starts, seed=5, workers=2)
    assert [t.T for t in one] == [t.T for t in two]


def test_sample_pairs_are_on_the_trajectory(solutions):
    tr = solutions[0]
    x, u = sample_pairs(tr, 10, np.random.default_rng(0))
    assert x.shape == (10, 2) and u.shape == (10, 2)
    t = np.linspace(0.0, tr.T, 20001)
    xs, us = tr.state(t), tr.action(t)
    near = np.argmin(np.linalg.norm(x[:, None, :] - xs[None, :, :], axis=2), axis=1)
    np.testing.assert_allclose(x, xs[near], atol=1e-4)  # each state is on the trajectory ...
    np.testing.assert_allclose(u, us[near], atol=1e-3)  # ... with the optimal action there
    assert np.all(np.diff(near) > 0)  # one per time slice, in order
    assert near[0] < 2000 and near[-1] > 18000


def test_zoh_step_is_exact():
    x0, u = np.array([0.3, -0.7]), np.array([0.6, -0.8])
    ref = solve_ivp(lambda t, x: dynamics(x, u), (0, 0.37), x0, rtol=1e-12, atol=1e-14).y[:, -1]
    np.testing.assert_allclose(zoh_step(x0, u, 0.37), ref, atol=1e-10)


def test_projection():
    u = np.array([[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]])
    np.testing.assert_allclose(project_to_disk(u, "clip"), [[0.6, 0.8], [0.3, 0.4], [0, 0]])
    np.testing.assert_allclose(project_to_disk(u, "unit"), [[0.6, 0.8], [0.6, 0.8], [0, 0]])
    with pytest.raises(ValueError):
        project_to_disk(u, "bogus")


def test_closed_loop_stop_rule():
    # u = −x/‖x‖ from (0.5, 0): x2 stays 0 and x1 shrinks at 1 m/s, so ‖x‖ < 0.01 after 0.491 s
    res = simulate(lambda x: -x / np.linalg.norm(x, axis=1, keepdims=True), np.array([[0.5, 0.0]]),
                   dt_s=1e-3, t_max_s=5.0, goal_radius=0.01)
    assert res.reached[0] and res.times_s[0] == pytest.approx(0.491, abs=1.5e-3)
    # a policy that pushes away never stops before t_max, and its time is t_max
    res = simulate(lambda x: np.tile([1.0, 0.0], (len(x), 1)), np.array([[0.5, 0.0]]), t_max_s=1.0)
    assert not res.reached[0] and res.times_s[0] == 1.0


def test_time_to_reach_on_the_optimum(solutions):
    tr = solutions[2]
    t_hit = time_to_reach(tr, 1e-3, 0.01, 5.0)
    assert tr.T - 0.02 < t_hit <= tr.T + 1e-3
    assert np.linalg.norm(tr.state(t_hit)) < 0.01
