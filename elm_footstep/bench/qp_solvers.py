"""The force-distribution QP solved by quadprog, OSQP and Clarabel on the same problems (``bench sim``).

Why the controller uses quadprog (``sim_bridge.force_distribution``): for this size (<= 12 variables,
<= 20 inequalities) a dense active-set solve with no set-up phase beats the sparse first-order and
interior-point solvers, whose per-problem set-up alone costs several times quadprog's full solve. OSQP
and Clarabel are benchmark peers only (the ``bench`` extra), not dependencies of the controller.
"""
from __future__ import annotations

import numpy as np
import quadprog

from sim_bridge.force_distribution import ContactForceDistribution


def compare_solvers(repeats: int = 2000, seed: int = 0) -> dict[str, float]:
    """Median solve time (µs) of this QP with quadprog, OSQP and Clarabel on random 4-leg stances,
    and of the controller's :meth:`ContactForceDistribution.solve_list` on a trot's diagonal pair
    (``trot_pair_solve_list_us``, whole call with the matrices' set-up) beside quadprog's call alone
    on the same problems (``trot_pair_quadprog_call_us``).

    Each solver builds its problem from scratch per call, as the controller must (the matrices
    change every tick). Missing solvers are skipped. ``*_max_diff_n`` is the largest force difference
    to quadprog's exact active-set solution: ~1-2 N, all of it along the force distribution's null
    space, which only the tiny regulariser W = 1e-5 I decides (objective differences ~1e-5), i.e.
    within the first-order / interior-point solvers' tolerances.
    """
    import time

    rng = np.random.default_rng(seed)
    dist = ContactForceDistribution()
    feet = np.array([[0.25, 0.19, -0.41], [0.25, -0.19, -0.41], [-0.25, 0.19, -0.41], [-0.25, -0.19, -0.41]])
    cases = [(feet + rng.normal(0, 0.03, feet.shape), np.r_[rng.normal(0, 30, 2), 263 + rng.normal(0, 20),
                                                             rng.normal(0, 5, 3)]) for _ in range(repeats)]
    out: dict[str, float] = {}

    def timed(fn) -> float:
        ts = []
        for r, w in cases:
            t0 = time.perf_counter()
            fn(r, w)
            ts.append(time.perf_counter() - t0)
        return float(np.median(ts) * 1e6)

    out["quadprog_us"] = timed(dist.solve)
    # the controller's case: a trot's diagonal pair, through solve_list (bitwise quadprog's forces, by
    # the unconstrained fast path where no constraint is active), against the quadprog call alone
    pair = [0, 3]
    trot = [([tuple(f) for f in r[pair].tolist()], w) for r, w in cases]
    ts, tq = [], []
    for rel, w in trot:
        t0 = time.perf_counter()
        dist.solve_list(rel, w)
        t1 = time.perf_counter()
        at, at_t, _, as_, h, g, reg, c, b = dist._buffers[2]
        quadprog.solve_qp(h, g, c, b, 0)
        ts.append(t1 - t0)
        tq.append(time.perf_counter() - t1)
    out["trot_pair_solve_list_us"] = float(np.median(ts) * 1e6)
    out["trot_pair_quadprog_call_us"] = float(np.median(tq) * 1e6)
    reference = [dist.solve(r, w).ravel() for r, w in cases[:50]]

    def agreement(fn) -> float:  # largest force difference to quadprog's solution, N
        return float(max(np.abs(np.asarray(fn(r, w)) - ref).max() for (r, w), ref in zip(cases[:50], reference)))

    def matrices(r, w):
        a = dist.wrench_matrix(r).copy()
        s = dist._s
        h = 2.0 * (a.T * s) @ a + dist._reg[len(r)]
        g = 2.0 * (a.T * s) @ w
        return h, g, dist._c[len(r)].T, dist._b[len(r)]

    try:
        import osqp
        from scipy import sparse

        def osqp_solve(r, w):
            h, g, c, b = matrices(r, w)
            prob = osqp.OSQP()
            prob.setup(sparse.csc_matrix(np.triu(h)), -g, sparse.csc_matrix(c), b, np.full(len(b), np.inf),
                       verbose=False, eps_abs=1e-7, eps_rel=1e-7)
            return prob.solve(raise_error=False).x
        out["osqp_us"] = timed(osqp_solve)
        out["osqp_max_diff_n"] = agreement(osqp_solve)
    except ImportError:  # pragma: no cover - optional comparison
        pass
    try:
        import clarabel
        from scipy import sparse

        def clarabel_solve(r, w):
            h, g, c, b = matrices(r, w)
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            solver = clarabel.DefaultSolver(sparse.csc_matrix(np.triu(h)), -g, sparse.csc_matrix(-c), -b,
                                            [clarabel.NonnegativeConeT(len(b))], settings)
            return solver.solve().x
        out["clarabel_us"] = timed(clarabel_solve)
        out["clarabel_max_diff_n"] = agreement(clarabel_solve)
    except ImportError:  # pragma: no cover
        pass
    return out
