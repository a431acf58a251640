"""Closed-loop simulation of a state-feedback policy on the simple task's plant (Section III).

The policy is sampled every ``dt_s`` seconds and its action held in between (a sampled-data controller);
the plant is integrated exactly over each hold (it is linear). A run stops when ‖x‖ < ``goal_radius``
(the paper: 0.01) at a sample instant, or at ``t_max_s`` (the paper: 5.0 s), which is then its time.
All starts are simulated together, so a batched policy is called once per sample instant.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .problem import zoh_step

#: a batched policy: states (m, 2) -> actions (m, 2), already inside the control set
Policy = Callable[[np.ndarray], np.ndarray]


@dataclass
class ClosedLoopResult:
    """Per start: the time taken (``t_max_s`` when the goal was not reached) and whether it was reached;
    with ``record`` the sampled paths, (n_samples, m, 2), NaN after a run stopped."""

    times_s: np.ndarray
    reached: np.ndarray
    final_states: np.ndarray
    paths: np.ndarray | None = None

    @property
    def n_reached(self) -> int:
        return int(np.sum(self.reached))


def simulate(policy: Policy, starts: np.ndarray, *, dt_s: float = 1e-3, t_max_s: float = 5.0,
             goal_radius: float = 0.01, record: bool = False) -> ClosedLoopResult:
    """Run ``policy`` from every row of ``starts`` (m, 2) until each reaches the goal ball or ``t_max_s``."""
    x = np.array(starts, dtype=float).reshape(-1, 2)
    m = len(x)
    n_steps = int(round(t_max_s / dt_s))
    times = np.full(m, float(t_max_s))
    reached = np.zeros(m, dtype=bool)
    active = np.ones(m, dtype=bool)
    paths = np.full((n_steps + 1, m, 2), np.nan) if record else None
    for k in range(n_steps + 1):
        if paths is not None:
            paths[k, active] = x[active]
        hit = active & (np.linalg.norm(x, axis=1) < goal_radius)
        times[hit] = k * dt_s
        reached |= hit
        active &= ~hit
        if k == n_steps or not active.any():
            break
        idx = np.flatnonzero(active)
        x[idx] = zoh_step(x[idx], policy(x[idx]), dt_s)
    return ClosedLoopResult(times_s=times, reached=reached, final_states=x, paths=paths)
