"""Contact force distribution of loco (ContactForceDistribution.cpp) as a small dense QP.

Over the n stance legs, find ground reaction forces f in R^{3n} (world frame, on the feet) that
minimise ``(A f - b)^T S (A f - b) + f^T W f`` with ``A = [I ... I; [r_1]x ... [r_n]x]`` (r_i: foot
relative to the torso origin) and ``b`` the desired torso wrench ``[F; T]``, subject to a normal
force >= ``min_normal_force_n`` and a 4-face friction pyramid ``|f_x|, |f_y| <= mu f_z`` per foot
(flat ground, normal = world z).

Solver: quadprog (Goldfarb-Idnani dual active set, dense). For this size (<= 12 variables, <= 20
inequalities) it is the fastest maintained option measured here (``elm-footstep bench sim``, which
compares it with OSQP and Clarabel: ``elm_footstep.bench.qp_solvers``): ~10-20 µs a call, no setup phase, exact active-set solution. OSQP and
Clarabel are first-order / interior-point solvers for large sparse problems; their per-problem setup
(sparse matrix conversion, factorisation) alone costs several times quadprog's full solve.

Fast path of the controller's tick (:meth:`ContactForceDistribution.solve_list`, 1-3 stance legs):
Goldfarb-Idnani starts from the unconstrained minimum, and when that already satisfies every
constraint it is the answer (in trotting this is nearly every tick: no constraint is active). The
fast path computes that minimum with quadprog's own arithmetic -- its LINPACK-style Cholesky
``H = R^T R`` and the two triangular solves, the same operations in the same order (straight-line
Python generated per problem size, see :func:`_unconstrained_solver`), and quadprog's feasibility
test with its ``vsmall`` -- so the forces are bitwise identical to quadprog's; any violated
constraint (or a matrix that is not positive definite) goes to quadprog. ~2x cheaper than the call.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import quadprog


def _quadprog_vsmall() -> float:
    """quadprog's (Powell's ZQPCVX) bound on the relative precision: |constraint value| below it is 0."""
    vsmall = 1e-60
    while True:
        vsmall += vsmall
        if vsmall * 0.1 + 1.0 > 1.0 and vsmall * 0.2 + 1.0 > 1.0:
            return vsmall


_VSMALL = _quadprog_vsmall()


def _unconstrained_solver(n: int):
    """``solve(hf, g, mu, fmin)``: the unconstrained minimiser ``H^-1 g`` of ``1/2 x^T H x - g^T x`` as
    quadprog computes it (quadprog/linear-algebra.c: ``cholesky``, ``triangular_solve_transpose``,
    ``triangular_solve``) if it satisfies the friction pyramid and the minimum normal force as quadprog
    tests them, else None -- also where quadprog's Cholesky fails (H not positive definite).

    ``hf``: H (n x n) flattened row-major (only its upper triangle is read, as quadprog's column-major
    Cholesky reads it), ``g``: list of n. Straight-line code with the C loops unrolled: each sum
    starts at 0.0 and adds its products in the C order, so every rounding is the same (IEEE double,
    no fused multiply-add in either), and the result is bitwise quadprog's.
    """
    lines = ["def solve(hf, g, mu, fmin):"]
    for j in range(n):  # cholesky: R[k][j] for k < j, then R[j][j]
        for k in range(j):
            dot = "".join(f" + r{i}_{k} * r{i}_{j}" for i in range(k))
            lines.append(f"    r{k}_{j} = (hf[{k * n + j}] - (0.0{dot})) / r{k}_{k}")
        dot = "".join(f" + r{i}_{j} * r{i}_{j}" for i in range(j))
        lines.append(f"    s = hf[{j * n + j}] - (0.0{dot})")
        lines.append("    if s <= 0.0:")
        lines.append("        return None")
        lines.append(f"    r{j}_{j} = sqrt(s)")
    for k in range(n):  # triangular_solve_transpose: R^T y = g
        dot = "".join(f" + r{i}_{k} * b{i}" for i in range(k))
        lines.append(f"    b{k} = (g[{k}] - (0.0{dot})) / r{k}_{k}")
    for k in range(n - 1, -1, -1):  # triangular_solve: R x = y (axpy with -x_k)
        lines.append(f"    b{k} /= r{k}_{k}")
        if k:
            lines.append(f"    nb = -b{k}")
        for i in range(k):
            lines.append(f"    b{i} += nb * r{i}_{k}")
    # quadprog's first-iteration test on the unconstrained minimum: a constraint value C^T f - b below
    # zero, once values under vsmall in magnitude count as zero, is violated. Each value is formed as
    # quadprog forms it (the zero coefficients of the other legs add exact zeros): f_z - f_min,
    # mu f_z -+ f_x, mu f_z -+ f_y.
    for leg in range(n // 3):
        x, y, z = (f"b{3 * leg + i}" for i in range(3))
        lines.append(f"    m = mu * {z}")
        lines.append(f"    if ({z} - fmin <= NEG_VSMALL or m - {x} <= NEG_VSMALL or m + {x} <= NEG_VSMALL"
                     f" or m - {y} <= NEG_VSMALL or m + {y} <= NEG_VSMALL):")
        lines.append("        return None")
    lines.append("    return [" + ", ".join(f"b{k}" for k in range(n)) + "]")
    namespace = {"sqrt": math.sqrt, "NEG_VSMALL": -_VSMALL}
    exec("\n".join(lines), namespace)  # noqa: S102 - generated from the loops above, no outside input
    return namespace["solve"]


@dataclass
class ForceDistributionParameters:
    """loco ContactForceDistribution parameters (STARLETH.md §2)."""

    friction_coefficient: float = 0.7
    min_normal_force_n: float = 2.0
    wrench_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 20.0, 20.0, 5.0)  # S = diag(F_xyz, T_xyz)
    regularisation: float = 1e-5  # W = w I


class ContactForceDistribution:
    """Solves the force distribution QP; matrices for each stance count are preallocated."""

    def __init__(self, params: ForceDistributionParameters | None = None) -> None:
        self.params = params or ForceDistributionParameters()
        p = self.params
        self._s = np.asarray(p.wrench_weights, dtype=float)
        self._s2 = 2.0 * self._s
        mu = p.friction_coefficient
        # constraint block per foot, quadprog form C^T f >= b: f_z >= fmin, mu f_z -+ f_x >= 0, -+ f_y
        block = np.array([
            [0.0, 0.0, 1.0],
            [-1.0, 0.0, mu],
            [1.0, 0.0, mu],
            [0.0, -1.0, mu],
            [0.0, 1.0, mu],
        ])
        self._c = {}
        self._b = {}
        self._a = {}
        for n in range(1, 5):
            c = np.zeros((5 * n, 3 * n))
            for i in range(n):
                c[5 * i:5 * i + 5, 3 * i:3 * i + 3] = block
            self._c[n] = np.ascontiguousarray(c.T)  # (3n, 5n)
            b = np.zeros(5 * n)
            b[0::5] = p.min_normal_force_n
            self._b[n] = b
            a = np.zeros((6, 3 * n))
            for i in range(n):
                a[0:3, 3 * i:3 * i + 3] = np.eye(3)
            self._a[n] = a
        self._reg = {n: 2.0 * p.regularisation * np.eye(3 * n) for n in range(1, 5)}
        # A^T per stance count, identity blocks preset; the cross-product entries are filled per solve
        self._at, self._at_rows, self._at_cols = {}, {}, {}
        for n in range(1, 5):
            self._at[n] = np.ascontiguousarray(self._a[n].T.copy())
            r, c = [], []
            for i in range(n):
                j = 3 * i
                # (row, col) of z, -y (f_x row), -z, x (f_y row), y, -x (f_z row)
                r += [j, j, j + 1, j + 1, j + 2, j + 2]
                c += [4, 5, 3, 5, 3, 4]
            self._at_rows[n], self._at_cols[n] = np.array(r), np.array(c)
        self._at_flat = {n: self._at_rows[n] * 6 + self._at_cols[n] for n in range(1, 5)}
        self._buffers = {n: (self._at[n], self._at[n].T, self._at_flat[n], np.empty((3 * n, 6)),
                             np.empty((3 * n, 3 * n)), np.empty(3 * n), self._reg[n], self._c[n], self._b[n])
                         for n in range(1, 5)}
        self._h_flat = {n: bufs[4].reshape(-1) for n, bufs in self._buffers.items()}  # views of H
        self.last_iterations = 0
        # the bitwise-quadprog unconstrained solve for 1-3 stance legs (4 legs: straight-line Python
        # for 12 variables is slower than the quadprog call)
        self._unconstrained = {n: _unconstrained_solver(3 * n) for n in range(1, 4)}
        self._mu = float(mu)
        self._fmin = float(p.min_normal_force_n)
        self.fast_solves = 0  # solve_list calls answered by the fast path
        self.quadprog_solves = 0  # solve_list calls that needed quadprog

    def wrench_matrix(self, foot_rel_base: np.ndarray) -> np.ndarray:
        """A (6, 3n) mapping stacked foot forces to the wrench about the torso origin (a view reused)."""
        n = len(foot_rel_base)
        a = self._a[n]
        for i in range(n):
            x, y, z = foot_rel_base[i]
            j = 3 * i
            # [r]x
            a[3, j + 1] = -z
            a[3, j + 2] = y
            a[4, j] = z
            a[4, j + 2] = -x
            a[5, j] = -y
            a[5, j + 1] = x
        return a

    def solve_list(self, foot_rel_base: list, wrench: np.ndarray) -> list[float]:
        """As :meth:`solve` for the controller's tick: feet as a list of (x, y, z), forces as a flat list.

        Works in preallocated buffers (the tick runs at 400 Hz; numpy allocation is a visible cost).
        """
        n = len(foot_rel_base)
        at, at_t, flat, as_, h, g, reg, c, b = self._buffers[n]
        vals = []
        for x, y, z in foot_rel_base:  # the [r]x entries of A^T, in `flat` order
            vals += (z, -y, -z, x, y, -x)
        at.put(flat, vals)
        np.multiply(at, self._s2, out=as_)  # 2 A^T S
        np.dot(as_, at_t, out=h)
        np.add(h, reg, out=h)
        np.dot(as_, wrench, out=g)
        solve = self._unconstrained.get(n)
        if solve is not None:
            f = solve(self._h_flat[n].tolist(), g.tolist(), self._mu, self._fmin)
            if f is not None:
                self.fast_solves += 1
                return f
        self.quadprog_solves += 1
        return quadprog.solve_qp(h, g, c, b, 0)[0].tolist()

    def solve(self, foot_rel_base: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        """Forces (n, 3) on the n stance feet (world frame, N) realising ``wrench`` [F; T] (6,) best.

        ``foot_rel_base`` (n, 3): stance foot positions minus the torso origin, world frame (m).
        With n = 0 returns an empty (0, 3) array.
        """
        n = len(foot_rel_base)
        if n == 0:
            return np.zeros((0, 3))
        a = self.wrench_matrix(foot_rel_base)
        as_ = a.T * self._s  # A^T S  (3n, 6)
        h = as_ @ a
        h *= 2.0
        h += self._reg[n]
        g = as_ @ wrench
        g *= 2.0
        f, _, _, it, _, _ = quadprog.solve_qp(h, g, self._c[n], self._b[n], 0)
        self.last_iterations = int(it[0])
        return f.reshape(n, 3)
