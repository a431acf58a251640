"""The MDP baseline: its transition model, value iteration against a breadth-first search, π*_MDP."""
from __future__ import annotations

from collections import deque

import numpy as np
import pytest

from elm_footstep.timeopt.mdp import MDPPolicy, action_grid, build_mdp, value_iteration
from elm_footstep.timeopt.problem import zoh_step


@pytest.fixture(scope="module")
def small():
    mdp = build_mdp(n=15, bound=2.0)
    return mdp, value_iteration(mdp)


def test_grid_and_goal(small):
    mdp, _ = small
    assert mdp.n_states == 225 and mdp.n_actions == 225
    np.testing.assert_allclose(mdp.states()[mdp.goal], [0.0, 0.0], atol=1e-15)
    assert mdp.dt_s == pytest.approx(4.0 / 14)
    assert np.all(np.linalg.norm(mdp.actions, axis=1) <= 1.0 + 1e-12)
    with pytest.raises(ValueError):
        build_mdp(n=14)


def test_transition_is_the_nearest_state_of_the_exact_step(small):
    """Every table entry is the grid state nearest (Euclidean, brute force) to the clamped ZOH step."""
    mdp, _ = small
    rng = np.random.default_rng(0)
    s = rng.integers(0, mdp.n_states, 400)
    a = rng.integers(0, mdp.n_actions, 400)
    nxt = np.clip(zoh_step(mdp.states()[s], mdp.actions[a], mdp.dt_s), -2.0, 2.0)
    d = np.linalg.norm(nxt[:, None, :] - mdp.states()[None, :, :], axis=2)
    best = d.min(axis=1)
    got = d[np.arange(len(s)), mdp.transitions[s, a]]
    np.testing.assert_allclose(got, best, atol=1e-12)  # ties (exactly half-way) may go either way
    np.testing.assert_array_equal(mdp.step(s, a), mdp.transitions[s, a])


def test_states_are_projected_onto_the_bounds(small):
    mdp, _ = small
    corner = mdp.n_states - 1  # (2, 2)
    np.testing.assert_allclose(mdp.states()[corner], [2.0, 2.0])
    push_out = int(np.argmin(np.linalg.norm(mdp.actions - [0.7071, 0.7071], axis=1)))
    assert mdp.transitions[corner, push_out] == corner  # clamped back onto the corner, not off the grid


def test_zero_action_keeps_the_goal():
    mdp = build_mdp(n=9)
    zero = int(np.flatnonzero(np.all(mdp.actions == 0.0, axis=1))[0])
    assert mdp.transitions[mdp.goal, zero] == mdp.goal


def test_value_iteration_equals_shortest_path(small):
    """Unit cost per step: V/dt is the breadth-first distance to the goal on the reversed graph."""
    mdp, sol = small
    assert sol.converged
    preds: list[list[int]] = [[] for _ in range(mdp.n_states)]
    for s in range(mdp.n_states):
        for t in set(mdp.transitions[s].tolist()):
            preds[t].append(s)
    dist = np.full(mdp.n_states, np.inf)
    dist[mdp.goal] = 0
    queue = deque([mdp.goal])
    while queue:
        t = queue.popleft()
        for s in preds[t]:
            if dist[s] == np.inf:
                dist[s] = dist[t] + 1
                queue.append(s)
    np.testing.assert_allclose(sol.values, dist * mdp.dt_s, rtol=1e-12)


def test_bellman_equation_and_first_minimiser(small):
    mdp, sol = small
    q = sol.values[mdp.transitions]  # (states, actions)
    off = np.arange(mdp.n_states) != mdp.goal
    np.testing.assert_allclose(sol.values[off], mdp.dt_s + q[off].min(axis=1), rtol=1e-12)
    for s in range(mdp.n_states):  # the policy takes the first action attaining the minimum
        assert sol.policy_index[s] == int(np.flatnonzero(q[s] == q[s].min())[0])


def test_policy_interpolation(small):
    mdp, sol = small
    pi = MDPPolicy(mdp, sol, projection="clip")
    assert pi.n_numbers == 2 * 15 * 15
    states = mdp.states()
    np.testing.assert_allclose(pi(states), mdp.actions[sol.policy_index], atol=1e-12)
    # half-way between two grid states along x1: the mean of their actions (then clipped to the disk)
    i, j = 3, 5
    s0, s1 = i * 15 + j, (i + 1) * 15 + j
    mid = 0.5 * (states[s0] + states[s1])
    want = 0.5 * (mdp.actions[sol.policy_index[s0]] + mdp.actions[sol.policy_index[s1]])
    np.testing.assert_allclose(pi(mid[None])[0], want, atol=1e-12)
    assert np.all(np.linalg.norm(MDPPolicy(mdp, sol, "unit")(states), axis=1) <= 1 + 1e-12)


def test_action_grid_is_n_by_n_in_the_disk():
    a = action_grid(5)
    assert a.shape == (25, 2)
    np.testing.assert_allclose(a[0], [-np.sqrt(0.5), -np.sqrt(0.5)])
    np.testing.assert_allclose(a[12], [0.0, 0.0])
