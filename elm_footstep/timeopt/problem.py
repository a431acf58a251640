"""The paper's simple task (Section III, eq. (6)–(8)): minimum-time control of
ẋ1 = x2 + u1, ẋ2 = u2 to the origin with u1² + u2² ≤ 1, solved through Pontryagin's principle.

The boundary value problem is eq. (7) verbatim: time is scaled to τ = t/T ∈ [0, 1] and the free final
time T rides along as a fifth, constant state; the costate p = (x3, x4) obeys ṗ1 = 0, ṗ2 = −T·p1; the
boundary conditions are x(0) = x0, x(1) = 0 and ‖p(1)‖ = 1. The last one is the free-final-time
transversality condition: with the (maximum-principle) Hamiltonian H = p·f(x, u) and the control
u = p/‖p‖ of eq. (8), H = p1·x2 + ‖p‖ is constant along an extremal, and at x(T) = 0 it equals ‖p(T)‖,
so ‖p(1)‖ = 1 fixes the costate's scale (H ≡ 1, the normal case). Because the system is linear and the
control set strictly convex, an extremal that reaches the origin is the time-optimal trajectory.

``scipy.integrate.solve_bvp`` is started from a deterministic guess (head straight for the origin), then
retried from seeded random guesses; a start that never converges is returned as a failed
:class:`OptimalTrajectory` (``converged=False``) and is counted by the caller, never dropped silently.
"""
from __future__ import annotations

import logging
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.integrate import solve_bvp

log = logging.getLogger(__name__)

#: bounds of the control set U = {u : ‖u‖ ≤ U_MAX}
U_MAX = 1.0


# --------------------------------------------------------------------------------------------------
# The plant
# --------------------------------------------------------------------------------------------------
def dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """ẋ = (x2 + u1, u2) for states ``x`` (..., 2) and actions ``u`` (..., 2)."""
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    return np.stack([x[..., 1] + u[..., 0], u[..., 1]], axis=-1)


def zoh_step(x: np.ndarray, u: np.ndarray, dt_s: float) -> np.ndarray:
    """Exact state after ``dt_s`` seconds with the action ``u`` held constant (zero-order hold).

    The plant is linear, so the step is closed form: x2⁺ = x2 + u2·dt, x1⁺ = x1 + (x2 + u1)·dt + u2·dt²/2.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    x1 = x[..., 0] + (x[..., 1] + u[..., 0]) * dt_s + 0.5 * u[..., 1] * dt_s**2
    x2 = x[..., 1] + u[..., 1] * dt_s
    return np.stack([x1, x2], axis=-1)


def project_to_disk(u: np.ndarray, mode: str = "unit") -> np.ndarray:
    """Map actions (..., 2) into U.

    ``"clip"``: radial projection onto the disk (‖u‖ ≤ 1, inside points unchanged);
    ``"unit"``: onto its boundary ‖u‖ = 1, where every time-optimal action lies (H is linear in u, so
    its maximiser over the disk is on the circle whenever p ≠ 0). A zero action stays zero.
    """
    u = np.asarray(u, dtype=float)
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    safe = np.where(norm > 0.0, norm, 1.0)
    if mode == "unit":
        return np.where(norm > 0.0, u / safe * U_MAX, 0.0)
    if mode == "clip":
        return np.where(norm > U_MAX, u / safe * U_MAX, u)
    raise ValueError(f"unknown projection mode {mode!r} (expected 'unit' or 'clip')")


# --------------------------------------------------------------------------------------------------
# The boundary value problem of eq. (7)
# --------------------------------------------------------------------------------------------------
def pmp_rhs(tau: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Right-hand side of eq. (7) in scaled time τ; y = (x1, x2, p1, p2, T), shape (5, m)."""
    x2, p1, p2, T = y[1], y[2], y[3], y[4]
    norm = np.sqrt(p1 * p1 + p2 * p2)
    zero = np.zeros_like(p1)
    return np.vstack([T * (x2 + p1 / norm), T * p2 / norm, zero, -T * p1, zero])


def pmp_bc(ya: np.ndarray, yb: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Boundary residuals of eq. (7): x(0) = x0, x(1) = 0, p1(1)² + p2(1)² = 1."""
    return np.array([ya[0] - x0[0], ya[1] - x0[1], yb[0], yb[1], yb[2] ** 2 + yb[3] ** 2 - 1.0])


def initial_guess(x0: np.ndarray, T0: float, angle: float, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """A guess on ``n_nodes`` nodes: the state on the straight line to the origin, the final time ``T0``,
    and the costate of an extremal, p(τ) = (c1, c2 − c1·T0·τ) with (c1, c2) = (cos angle, sin angle)."""
    tau = np.linspace(0.0, 1.0, n_nodes)
    c1, c2 = math.cos(angle), math.sin(angle)
    y = np.empty((5, n_nodes))
    y[0] = x0[0] * (1.0 - tau)
    y[1] = x0[1] * (1.0 - tau)
    y[2] = c1
    y[3] = c2 - c1 * T0 * tau
    y[4] = T0
    return tau, y


@dataclass
class OptimalTrajectory:
    """One solve of eq. (7) from ``x0``. When ``converged`` the trajectory is available in physical time
    t ∈ [0, T] through :meth:`state`, :meth:`costate`, :meth:`action` and :meth:`hamiltonian`."""

    x0: np.ndarray
    converged: bool
    T: float = float("nan")
    tries: int = 0
    solve_time_s: float = 0.0
    message: str = ""
    max_bc_residual: float = float("nan")
    _sol: object = field(default=None, repr=False)

    def _y(self, t_s: np.ndarray | float) -> np.ndarray:
        if not self.converged:
            raise RuntimeError(f"the solve from x0={self.x0} did not converge: {self.message}")
        tau = np.clip(np.asarray(t_s, dtype=float) / self.T, 0.0, 1.0)
        return self._sol.sol(tau)  # type: ignore[attr-defined]

    def state(self, t_s: np.ndarray | float) -> np.ndarray:
        """x(t), shape (..., 2); t is clamped to [0, T]."""
        return np.moveaxis(self._y(t_s)[0:2], 0, -1)

    def costate(self, t_s: np.ndarray | float) -> np.ndarray:
        """p(t) = (x3, x4), shape (..., 2)."""
        return np.moveaxis(self._y(t_s)[2:4], 0, -1)

    def action(self, t_s: np.ndarray | float) -> np.ndarray:
        """The optimal action u = p/‖p‖ of eq. (8), shape (..., 2)."""
        p = self.costate(t_s)
        return p / np.linalg.norm(p, axis=-1, keepdims=True)

    def hamiltonian(self, t_s: np.ndarray | float) -> np.ndarray:
        """H = p·f(x, u) = p1·x2 + ‖p‖ in physical time; 1 everywhere on a normal extremal."""
        x, p = self.state(t_s), self.costate(t_s)
        return p[..., 0] * x[..., 1] + np.linalg.norm(p, axis=-1)


def solve_time_optimal(
    x0: Sequence[float],
    *,
    seed: int | Sequence[int] = 0,
    max_tries: int = 12,
    tol: float = 1e-6,
    n_nodes: int = 20,
    max_nodes: int = 5000,
) -> OptimalTrajectory:
    """Solve eq. (7) from ``x0`` with ``solve_bvp``; retry from seeded random guesses up to ``max_tries``.

    A solve counts as converged when ``solve_bvp`` reports success, T > 0 and the boundary residuals
    are below 10·tol. The first guess heads for the origin (p ∥ −x0, T0 = ‖x0‖); retries draw the
    costate angle ~ U(0, 2π) and T0 ~ ‖x0‖·U(0.5, 2.5) + 0.05 from ``np.random.default_rng(seed)``.
    """
    x0 = np.asarray(x0, dtype=float).reshape(2)
    rng = np.random.default_rng(seed)
    r0 = float(np.linalg.norm(x0))
    t_start = time.perf_counter()
    message = ""
    if r0 == 0.0:
        raise ValueError("x0 is the target itself (T = 0); eq. (7) is degenerate there")
    for attempt in range(max_tries):
        if attempt == 0:
            T0, angle = max(r0, 0.05), math.atan2(-x0[1], -x0[0])
        else:
            T0, angle = r0 * rng.uniform(0.5, 2.5) + 0.05, rng.uniform(0.0, 2.0 * math.pi)
        tau, y = initial_guess(x0, T0, angle, n_nodes)
        with np.errstate(all="ignore"):
            sol = solve_bvp(pmp_rhs, lambda ya, yb: pmp_bc(ya, yb, x0), tau, y, tol=tol, max_nodes=max_nodes)
        T = float(sol.y[4, 0]) if sol.y.size else float("nan")
        bc_res = float(np.max(np.abs(pmp_bc(sol.y[:, 0], sol.y[:, -1], x0)))) if sol.y.size else float("inf")
        if sol.status == 0 and np.isfinite(T) and T > 0.0 and bc_res < 10.0 * tol:
            return OptimalTrajectory(
                x0=x0, converged=True, T=T, tries=attempt + 1, solve_time_s=time.perf_counter() - t_start,
                message=sol.message, max_bc_residual=bc_res, _sol=sol,
            )
        message = f"status {sol.status} ({sol.message}), T={T:.4g}, bc residual {bc_res:.2e}"
        log.debug("x0=%s try %d failed: %s", x0, attempt + 1, message)
    log.warning("x0=%s: no convergence in %d tries (last: %s)", x0, max_tries, message)
    return OptimalTrajectory(
        x0=x0, converged=False, tries=max_tries, solve_time_s=time.perf_counter() - t_start, message=message
    )


def _solve_chunk(args: tuple[np.ndarray, int, list[int], dict]) -> list[OptimalTrajectory]:
    starts, seed, indices, kwargs = args
    # The seed of trajectory i is (seed, i): results do not depend on how the work is split.
    return [solve_time_optimal(x0, seed=(seed, i), **kwargs) for x0, i in zip(starts, indices)]


def solve_many(
    starts: np.ndarray, *, seed: int = 0, workers: int = 1, first_index: int = 0, **kwargs: object
) -> list[OptimalTrajectory]:
    """Solve eq. (7) from every row of ``starts`` (m, 2), on ``workers`` processes.

    Trajectory i is seeded with (seed, first_index + i), so the result is the same for any ``workers``.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, 2)
    indices = list(range(first_index, first_index + len(starts)))
    if workers <= 1 or len(starts) < 2:
        return _solve_chunk((starts, seed, indices, kwargs))
    n_chunks = min(len(starts), 8 * workers)  # small chunks balance the load; each carries its indices
    bounds = np.linspace(0, len(starts), n_chunks + 1).astype(int)
    jobs = [(starts[a:b], seed, indices[a:b], kwargs) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    out: list[OptimalTrajectory] = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for part in pool.map(_solve_chunk, jobs):
            out.extend(part)
    return out


def sample_pairs(
    traj: OptimalTrajectory, n_pairs: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``n_pairs`` state–action pairs (x*(t), u*(t)) from one optimal trajectory, at stratified random
    times: one uniform draw in each of n_pairs equal slices of [0, T)."""
    t = (np.arange(n_pairs) + rng.uniform(0.0, 1.0, n_pairs)) * traj.T / n_pairs
    return traj.state(t), traj.action(t)


def time_to_reach(traj: OptimalTrajectory, dt_s: float, goal_radius: float, t_max_s: float) -> float:
    """First sample time k·dt_s at which ‖x*(t)‖ < goal_radius along the optimal trajectory (the same
    stopping rule as the closed-loop simulations); ``t_max_s`` if it never happens before t_max_s."""
    n = int(round(min(traj.T, t_max_s) / dt_s)) + 1
    t = np.arange(n + 1) * dt_s
    t = t[t <= t_max_s + 1e-12]
    r = np.linalg.norm(traj.state(t), axis=-1)
    hit = np.flatnonzero(r < goal_radius)
    return float(t[hit[0]]) if hit.size else float(t_max_s)
