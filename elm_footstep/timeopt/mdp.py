"""The paper's baseline for the simple task: the plant discretised as a deterministic MDP and solved by
value iteration (Section III: n = 85, 85 × 85 states, 85 × 85 actions, states projected onto (−2, 2),
π*_MDP interpolated linearly for control).

Discretisation, as the paper describes it: states on an n × n grid over [−bound, bound]²; actions on an
n × n grid over [−1, 1]², each projected radially onto the control disk ‖u‖ ≤ 1; one step is the exact
zero-order-hold motion over ``dt_s`` seconds, clamped to the state bounds and rounded to the nearest grid
state (the transition table stores only that index, the system being deterministic). Every step costs
``dt_s``; the grid state at the origin is the absorbing goal. Value iteration starts from V = +∞ off the
goal, so after k sweeps V holds the best k-step cost-to-go and it stops once a sweep changes nothing.
π*_MDP takes the *first* minimising action in the table's order — many actions tie because the rounded
dynamics make the value function piecewise constant, and this tie-break is the bias the paper reports.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from .problem import project_to_disk, zoh_step

log = logging.getLogger(__name__)


@dataclass
class GridMDP:
    """A deterministic grid MDP of the plant. State s = i·n + j is the grid point (grid[i], grid[j])."""

    n: int
    bound: float
    dt_s: float
    grid: np.ndarray  # (n,) coordinates of one axis, metres (state units)
    actions: np.ndarray  # (n_actions, 2), inside the unit disk
    transitions: np.ndarray  # (n_states, n_actions) next-state index (int16 when it fits)
    goal: int
    build_time_s: float = 0.0

    @property
    def n_states(self) -> int:
        return self.n * self.n

    @property
    def n_actions(self) -> int:
        return len(self.actions)

    @property
    def spacing(self) -> float:
        return 2.0 * self.bound / (self.n - 1)

    def states(self) -> np.ndarray:
        """Coordinates of every grid state, (n_states, 2), in index order."""
        g1, g2 = np.meshgrid(self.grid, self.grid, indexing="ij")
        return np.stack([g1.ravel(), g2.ravel()], axis=-1)

    def nearest_state(self, x: np.ndarray) -> np.ndarray:
        """Index of the grid state nearest to each state of ``x`` (..., 2), after clamping to the bounds."""
        x = np.clip(np.asarray(x, dtype=float), -self.bound, self.bound)
        ij = np.rint((x + self.bound) / self.spacing).astype(np.int64)
        ij = np.clip(ij, 0, self.n - 1)
        return ij[..., 0] * self.n + ij[..., 1]

    def step(self, s: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The transition model: next-state index from state indices ``s`` under action indices ``a``."""
        x = self.states()[np.asarray(s)]
        return self.nearest_state(zoh_step(x, self.actions[np.asarray(a)], self.dt_s))


def action_grid(n: int) -> np.ndarray:
    """n × n actions on [−1, 1]², projected radially onto the unit disk; order a = k1·n + k2."""
    lin = np.linspace(-1.0, 1.0, n)
    a1, a2 = np.meshgrid(lin, lin, indexing="ij")
    return project_to_disk(np.stack([a1.ravel(), a2.ravel()], axis=-1), mode="clip")


def build_mdp(n: int = 85, bound: float = 2.0, dt_s: float | None = None, n_action: int | None = None,
              chunk_states: int = 256) -> GridMDP:
    """Build the transition table. ``dt_s`` defaults to the grid spacing 2·bound/(n − 1) seconds: the
    largest drift-free displacement per step (‖u‖·dt) is then one cell, the smallest step for which
    every state can leave its own cell. ``n_action`` defaults to ``n`` (n × n actions)."""
    if n < 3 or n % 2 == 0:
        raise ValueError(f"n must be odd and ≥ 3 so that the origin is a grid state, got {n}")
    t0 = time.perf_counter()
    spacing = 2.0 * bound / (n - 1)
    dt_s = float(spacing if dt_s is None else dt_s)
    actions = action_grid(n if n_action is None else n_action)
    grid = np.linspace(-bound, bound, n)
    mdp = GridMDP(n=n, bound=bound, dt_s=dt_s, grid=grid, actions=actions,
                  transitions=np.empty((0, 0), dtype=np.int16), goal=(n // 2) * n + n // 2)
    n_states = n * n
    dtype = np.int16 if n_states <= np.iinfo(np.int16).max else np.int32
    table = np.empty((n_states, len(actions)), dtype=dtype)
    states = mdp.states()
    for lo in range(0, n_states, chunk_states):
        x = states[lo:lo + chunk_states, None, :]
        table[lo:lo + chunk_states] = mdp.nearest_state(zoh_step(x, actions[None, :, :], dt_s))
    mdp.transitions = table
    mdp.build_time_s = time.perf_counter() - t0
    log.info("MDP n=%d: %d states x %d actions, dt=%.4f s, transition table %.1f MB, built in %.2f s",
             n, n_states, len(actions), dt_s, table.nbytes / 1e6, mdp.build_time_s)
    return mdp


@dataclass
class MDPSolution:
    """Value iteration's result: cost-to-go V (s), the greedy policy and its bookkeeping."""

    values: np.ndarray  # (n_states,) seconds; +inf where the goal is unreachable
    policy_index: np.ndarray  # (n_states,) action index (first minimiser)
    iterations: int
    converged: bool
    solve_time_s: float

    @property
    def n_unreachable(self) -> int:
        return int(np.sum(~np.isfinite(self.values)))


def _q_min(mdp: GridMDP, values: np.ndarray, chunk_states: int) -> tuple[np.ndarray, np.ndarray]:
    """min_a V(T(s, a)) and its first argmin, for every state."""
    best = np.empty(mdp.n_states)
    arg = np.empty(mdp.n_states, dtype=np.int64)
    for lo in range(0, mdp.n_states, chunk_states):
        q = values[mdp.transitions[lo:lo + chunk_states]]
        arg[lo:lo + chunk_states] = np.argmin(q, axis=1)
        best[lo:lo + chunk_states] = np.take_along_axis(q, arg[lo:lo + chunk_states, None], axis=1)[:, 0]
    return best, arg


def value_iteration(mdp: GridMDP, max_iter: int = 10_000, chunk_states: int = 256) -> MDPSolution:
    """Solve V(s) = min_a [dt + V(T(s, a))], V(goal) = 0, by Jacobi value iteration to the exact fixed point."""
    t0 = time.perf_counter()
    values = np.full(mdp.n_states, np.inf)
    values[mdp.goal] = 0.0
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        best, _ = _q_min(mdp, values, chunk_states)
        new = mdp.dt_s + best
        new[mdp.goal] = 0.0
        # Equal costs per step make every V a sum of the same dt's: the fixed point is reached exactly.
        if np.array_equal(new, values):
            converged = True
            break
        values = new
    _, arg = _q_min(mdp, values, chunk_states)
    sol = MDPSolution(values=values, policy_index=arg, iterations=it, converged=converged,
                      solve_time_s=time.perf_counter() - t0)
    log.info("value iteration: %d sweeps, converged=%s, %d unreachable states, %.2f s",
             it, converged, sol.n_unreachable, sol.solve_time_s)
    return sol


class MDPPolicy:
    """π*_MDP for the continuous plant: the greedy action table, bilinearly interpolated over the grid."""

    def __init__(self, mdp: GridMDP, solution: MDPSolution, projection: str = "unit") -> None:
        self.grid = mdp.grid
        self.bound = mdp.bound
        self.n = mdp.n
        self.table = mdp.actions[solution.policy_index].reshape(mdp.n, mdp.n, 2)
        self.projection = projection

    @property
    def n_numbers(self) -> int:
        """Numbers stored: the two action components at every grid state (2·n²; the paper's 14,450)."""
        return int(self.table.size)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Actions (m, 2) for states ``x`` (m, 2); states outside the grid use its boundary values."""
        x = np.clip(np.asarray(x, dtype=float), -self.bound, self.bound)
        f = (x + self.bound) / (2.0 * self.bound) * (self.n - 1)
        i0 = np.clip(np.floor(f).astype(np.int64), 0, self.n - 2)
        w = f - i0
        i, j = i0[:, 0], i0[:, 1]
        w1, w2 = w[:, 0:1], w[:, 1:2]
        t = self.table
        u = ((1 - w1) * (1 - w2) * t[i, j] + w1 * (1 - w2) * t[i + 1, j]
             + (1 - w1) * w2 * t[i, j + 1] + w1 * w2 * t[i + 1, j + 1])
        return project_to_disk(u, self.projection)
