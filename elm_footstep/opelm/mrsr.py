"""Multiresponse sparse regression (MRSR, Similä & Tikka 2005): the kernel ranking of OP-ELM.

MRSR is LARS for several outputs. Start with the fit Y = 0 and an empty active set. Each step adds
the kernel whose summed absolute correlation with the residual ties the active ones, moves the fit
towards the least-squares fit Ȳ on the active kernels by the largest step γ that keeps the active
correlations the largest,

    γ = min⁺ over inactive j and sign vectors s of (c_max + sᵀu_j) / (c_max + sᵀv_j),
    u_j = (T − Y)ᵀh_j,  v_j = (Ȳ − Y)ᵀh_j,

and stops after the kernel budget (γ = 1 at the last step). For one output it is exactly LARS.

Implementation (why it is fast at the paper's scale). Everything MRSR needs is an inner product of
columns: the m × p matrices C = Hᵀ(T − Y) and D = HᵀȲ. Let Q be an orthonormal basis of the
active columns and P = HᵀQ (m × k, float64). A new column j has Qᵀh_j = P[j] (no pass over H), so

    ρ² = ‖h_j‖² − ‖P[j]‖²,   Hᵀq = (Hᵀh_j − P P[j]) / ρ,   qᵀT = (h_jᵀT − P[j]ᵀ QᵀT) / ρ,

and Ȳ, D grow by rank one (D += (Hᵀq)(qᵀT)). The only pass over the stored H is the Gram column
Hᵀh_j of each kernel that enters. Those passes are batched: at a miss the Gram columns of the b
likeliest next entrants (smallest current γ) are computed in one GEMM, so one read of H serves
several steps. The selection is exact MRSR; with float32 storage the inner products carry float32
rounding, which may reorder near-ties but nothing else. The output weights are fitted afterwards
by a Householder QR of the selected columns in float64 (estimator.py), which is also where the
optional PRESS (leave-one-out) choice of the size is made.
"""
from __future__ import annotations

import itertools
import logging
import time
from dataclasses import dataclass, field

import numpy as np

log = logging.getLogger(__name__)


@dataclass
class MRSRResult:
    """Outcome of an MRSR run.

    order : kernel indices in the order they entered (collinear kernels excluded).
    criterion : c_max (sum over outputs of |correlation|) when each kernel entered.
    dropped : kernels skipped as (numerically) collinear with the active set.
    passes : reads of the whole hidden matrix (Gram-column batches).
    seconds : wall time of the ranking.
    """

    order: np.ndarray
    criterion: np.ndarray
    dropped: list[int] = field(default_factory=list)
    passes: int = 0
    seconds: float = 0.0


def _sign_vectors(p: int) -> np.ndarray:
    """All sign vectors s ∈ {−1, +1}^p up to a global sign (the ratio is symmetric in ±s)."""
    if p > 12:
        raise ValueError(f"MRSR step rule enumerates 2^p sign vectors; p = {p} outputs is too many (max 12)")
    rows = [(1.0,) + s for s in itertools.product((1.0, -1.0), repeat=p - 1)]
    return np.array(rows)


def _step_sizes(C: np.ndarray, V: np.ndarray, c_max: float, signs: np.ndarray) -> np.ndarray:
    """γ_j for every row of C (= u_j) and V (= v_j); +inf where no crossing lies in (0, 1]."""
    Cs = C @ signs.T  # (m, S)
    Vs = V @ signs.T
    best = np.full(C.shape[0], np.inf)
    # ±s both: (c + sᵀu)/(c + sᵀv) and (c − sᵀu)/(c − sᵀv)
    with np.errstate(divide="ignore", invalid="ignore"):
        for num, den in ((c_max + Cs, c_max + Vs), (c_max - Cs, c_max - Vs)):
            g = num / den
            g[~(g > 1e-15)] = np.inf
            g[den <= 0] = np.inf
            np.minimum(best, g.min(axis=1), out=best)
    return best


def mrsr(
    H: np.ndarray,
    T: np.ndarray,
    max_kernels: int,
    *,
    kernel_cost: np.ndarray | None = None,
    max_cost: float | None = None,
    batch: int = 16,
    collinear_tol: float | None = None,
    exclude: np.ndarray | None = None,
) -> MRSRResult:
    """Rank the columns of ``H`` by MRSR for the targets ``T``.

    Parameters
    ----------
    H : (n, m) hidden matrix with z-scored columns (mean 0, ‖h_j‖² = n), float32 or float64.
        Read, never copied (Fortran order makes the per-batch column gather contiguous).
    T : (n, p) z-scored targets (float64).
    max_kernels : stop after this many kernels.
    kernel_cost, max_cost : optional per-kernel cost (e.g. bytes in the model file) and a budget:
        stop before the kernel that would exceed it.
    batch : Gram columns computed per pass over H.
    collinear_tol : a kernel whose squared distance to the active span is below
        ``collinear_tol · ‖h_j‖²`` is dropped (default 1e-10 for float64 H, 1e-4 for float32).
    exclude : boolean mask of kernels never to select (e.g. constant columns).
    """
    t0 = time.perf_counter()
    n, m = H.shape
    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 2 or T.shape[0] != n:
        raise ValueError(f"T must be (n, p) with n = {n}; got {T.shape}")
    p = T.shape[1]
    if max_kernels < 1:
        raise ValueError("max_kernels must be at least 1")
    if collinear_tol is None:
        collinear_tol = 1e-10 if H.dtype == np.float64 else 1e-4
    signs = _sign_vectors(p)
    dtype = H.dtype

    # one pass: correlations with the targets (T cast to H's dtype: no float64 copy of H)
    G0 = (H.T @ T.astype(dtype)).astype(np.float64)  # (m, p) = HᵀT
    E = np.zeros((m, p))  # HᵀY
    D = np.zeros((m, p))  # HᵀȲ
    kmax = min(max_kernels, m)
    P = np.zeros((m, kmax))  # HᵀQ
    QT = np.zeros((kmax, p))  # QᵀT
    passes = 1
    available = np.ones(m, dtype=bool) if exclude is None else ~np.asarray(exclude, dtype=bool)
    order: list[int] = []
    crit: list[float] = []
    dropped: list[int] = []
    cost_used = 0.0

    cache_index: dict[int, int] = {}
    cache = np.empty((m, 0), dtype=dtype)

    def gram_columns(candidates: np.ndarray) -> None:
        nonlocal cache, cache_index, passes
        cols = np.asarray(candidates, dtype=np.int64)
        cache = H.T @ H[:, cols]  # (m, b), one read of H
        cache_index = {int(j): i for i, j in enumerate(cols)}
        passes += 1

    # squared distance of every column to the active span: ‖h_j‖² − ‖P[j]‖², kept up to date for
    # free, so that columns the span has (numerically) swallowed are dropped without a pass over H
    col_norm2 = np.full(m, float(n))  # z-scored columns
    resid2 = col_norm2.copy()
    score = np.abs(G0).sum(axis=1)
    score[~available] = -np.inf
    if not np.isfinite(score).any():
        raise ValueError("every kernel column is excluded (constant?)")
    c_max = float(score.max())
    ranking = -score  # smaller is likelier to enter next
    j = int(np.argmax(score))

    while len(order) < kmax:
        k = len(order)
        if kernel_cost is not None and max_cost is not None and cost_used + kernel_cost[j] > max_cost:
            break
        if j not in cache_index:
            pool = np.flatnonzero(available)
            take = pool[np.argsort(ranking[pool], kind="stable")[:batch]]
            if j not in take:
                take = np.concatenate([[j], take[: batch - 1]])
            gram_columns(take)
        g = cache[:, cache_index[j]].astype(np.float64)
        r = P[j, :k]
        rho2 = g[j] - r @ r
        available[j] = False
        if rho2 <= collinear_tol * g[j]:
            dropped.append(j)
            log.debug("MRSR: kernel %d dropped as collinear (rho^2/|h|^2 = %.3g)", j, rho2 / g[j])
        else:
            rho = np.sqrt(rho2)
            pq = (g - P[:, :k] @ r) / rho
            qT = (G0[j] - r @ QT[:k]) / rho
            P[:, k] = pq
            QT[k] = qT
            D += np.outer(pq, qT)
            resid2 -= pq * pq
            swallowed = available & (resid2 <= collinear_tol * col_norm2)
            if swallowed.any():
                available[swallowed] = False
                dropped.extend(int(i) for i in np.flatnonzero(swallowed))
            order.append(j)
            crit.append(c_max)
            if kernel_cost is not None:
                cost_used += float(kernel_cost[j])
        if len(order) >= kmax or not available.any():
            break
        # step along the equiangular direction
        idx = np.flatnonzero(available)
        C = G0[idx] - E[idx]
        V = D[idx] - E[idx]
        gam = _step_sizes(C, V, c_max, signs)
        ranking[idx] = gam
        i = int(np.argmin(gam))
        gamma = float(gam[i])
        if not np.isfinite(gamma) or gamma >= 1.0:
            # no crossing before the least-squares fit: go to it, restart from the largest criterion
            E[:] = D
            score = np.abs(G0[idx] - E[idx]).sum(axis=1)
            i = int(np.argmax(score))
            c_max = float(score[i])
            ranking[idx] = -score
        else:
            E *= 1.0 - gamma
            E += gamma * D
            c_max *= 1.0 - gamma
        j = int(idx[i])

    return MRSRResult(
        order=np.asarray(order, dtype=np.int64),
        criterion=np.asarray(crit),
        dropped=dropped,
        passes=passes,
        seconds=time.perf_counter() - t0,
    )
