"""OP-ELM as a scikit-learn-style estimator: random kernel pool → MRSR ranking → least squares.

    est = OPELM(n_kernels=1000, n_sigmoid=30000, random_state=0).fit(X, Y)
    est.predict(X_test); est.model_  # the SLFN, ready for save_model(...)

Steps of ``fit``: z-score inputs and outputs; draw the pool; build the hidden matrix H in column
chunks in ``dtype`` (float32 by default: 7.2 GB at the paper's 60,000 × 30,000, never a float64
copy) and z-score its columns in place; rank kernels by MRSR to the budget (a count, a memory
size, or both); recompute the selected columns in float64 and fit the output weights by a
Householder QR; optionally choose the size by PRESS (leave-one-out error for every size at once
from the same QR); fold the normalisation into the SLFN.
"""
from __future__ import annotations

import logging
import time
from typing import Sequence

import numpy as np
from scipy.linalg import solve_triangular

from .mrsr import MRSRResult, mrsr
from .pool import KIND_GAUSSIAN, KIND_LINEAR, KIND_SIGMOID, sample_pool
from .slfn import SLFN

log = logging.getLogger(__name__)


def _as_2d_finite(name: str, A: np.ndarray) -> np.ndarray:
    A = np.asarray(A)
    if A.dtype == object or not np.issubdtype(A.dtype, np.number):
        raise TypeError(f"{name} must be a numeric array, got dtype {A.dtype}")
    if A.ndim == 1 and name == "Y":
        A = A[:, None]
    if A.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n_samples, n_{'outputs' if name == 'Y' else 'features'}), got shape {A.shape}")
    if A.shape[0] == 0 or A.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {A.shape})")
    bad = ~np.isfinite(A)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise ValueError(f"{name} contains NaN or inf in {rows.size} row(s), first at row {rows[0]}")
    return A


def kernel_bytes(kinds: np.ndarray, n_inputs: int, n_outputs: int, itemsize: int) -> np.ndarray:
    """Bytes each kernel adds to the model's parameters (output weights included)."""
    per = np.empty(kinds.shape[0])
    per[kinds == KIND_LINEAR] = 8 + n_outputs * itemsize  # input index + output weights
    per[(kinds == KIND_SIGMOID) | (kinds == KIND_GAUSSIAN)] = (n_inputs + 1 + n_outputs) * itemsize
    return per


class OPELM:
    """Optimally pruned extreme learning machine (Miche et al. 2010) with MRSR selection.

    Parameters
    ----------
    n_kernels : int or None
        Kernels MRSR keeps (the paper's budget). None: only ``memory_bytes`` bounds the size.
    memory_bytes : int or None
        Upper bound on the bytes of the model's parameter arrays (normalisation included).
    n_sigmoid, n_gaussian : int
        Sigmoid (tanh) and Gaussian kernels in the random pool.
    linear : bool
        Include the d linear kernels (the inputs themselves).
    sigmoid_gain : float
        Standard deviation of the sigmoid pre-activation w·z on z-scored inputs
        (weights ~ U(−s, s), s = sqrt(3/d)·gain). Ignored when ``sigmoid_scale`` is given.
    sigmoid_scale : float or None
        Explicit weight range s (the OP-ELM toolbox uses 5).
    bias_scale : float
        Sigmoid biases ~ U(−bias_scale, bias_scale).
    gaussian_percentiles : (float, float)
        Gaussian widths ~ U(P_lo, P_hi) of the training points' pairwise RMS distances.
    selection : {"budget", "press"}
        "budget": keep exactly the budget (the paper). "press": the size ≤ budget with the
        smallest leave-one-out (PRESS) error.
    dtype : "float32" or "float64"
        Storage of the hidden matrix during the fit, and of the model's parameters.
    chunk_columns : int
        Columns of H computed per chunk while building it.
    gram_batch : int
        Gram columns computed per pass over H in MRSR.
    random_state : int, numpy Generator or None
        Seed of the pool.
    input_names, input_units, output_names, output_units : sequences of str, optional
        Carried into the model file.
    """

    def __init__(
        self,
        n_kernels: int | None = 100,
        *,
        memory_bytes: int | None = None,
        n_sigmoid: int = 1000,
        n_gaussian: int = 0,
        linear: bool = True,
        sigmoid_gain: float = 0.5,
        sigmoid_scale: float | None = None,
        bias_scale: float = 1.0,
        gaussian_percentiles: tuple[float, float] = (20.0, 60.0),
        selection: str = "budget",
        dtype: str = "float32",
        chunk_columns: int = 1024,
        gram_batch: int = 16,
        random_state: int | np.random.Generator | None = None,
        input_names: Sequence[str] | None = None,
        input_units: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
        output_units: Sequence[str] | None = None,
    ) -> None:
        self.n_kernels = n_kernels
        self.memory_bytes = memory_bytes
        self.n_sigmoid = n_sigmoid
        self.n_gaussian = n_gaussian
        self.linear = linear
        self.sigmoid_gain = sigmoid_gain
        self.sigmoid_scale = sigmoid_scale
        self.bias_scale = bias_scale
        self.gaussian_percentiles = gaussian_percentiles
        self.selection = selection
        self.dtype = dtype
        self.chunk_columns = chunk_columns
        self.gram_batch = gram_batch
        self.random_state = random_state
        self.input_names = input_names
        self.input_units = input_units
        self.output_names = output_names
        self.output_units = output_units

    # --------------------------------------------------------------- helpers
    def _check_params(self, d: int) -> tuple[np.dtype, int]:
        if self.selection not in ("budget", "press"):
            raise ValueError(f"selection must be 'budget' or 'press', got {self.selection!r}")
        try:
            dtype = np.dtype(self.dtype)
        except TypeError as exc:
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype!r}") from exc
        if dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype!r}")
        for name in ("n_sigmoid", "n_gaussian"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
        pool = (d if self.linear else 0) + int(self.n_sigmoid) + int(self.n_gaussian)
        if pool == 0:
            raise ValueError("the kernel pool is empty: enable linear kernels or ask for sigmoid/Gaussian ones")
        if self.n_kernels is None and self.memory_bytes is None:
            raise ValueError("give a kernel budget: n_kernels, memory_bytes or both")
        if self.n_kernels is not None:
            if not isinstance(self.n_kernels, (int, np.integer)) or self.n_kernels < 1:
                raise ValueError(f"n_kernels must be a positive integer, got {self.n_kernels!r}")
            if self.n_kernels > pool:
                raise ValueError(f"n_kernels = {self.n_kernels} is larger than the kernel pool ({pool} kernels)")
        if self.memory_bytes is not None and (not isinstance(self.memory_bytes, (int, np.integer)) or self.memory_bytes <= 0):
            raise ValueError(f"memory_bytes must be a positive integer, got {self.memory_bytes!r}")
        budget = int(self.n_kernels) if self.n_kernels is not None else pool
        return dtype, budget

    # ------------------------------------------------------------------- fit
    def fit(self, X: np.ndarray, Y: np.ndarray) -> "OPELM":
        """Fit to inputs X (n, d) and targets Y (n, p) or (n,). Returns self."""
        t_start = time.perf_counter()
        X = _as_2d_finite("X", X)
        Y = _as_2d_finite("Y", Y)
        if X.shape[0] != Y.shape[0]:
            raise ValueError(f"X has {X.shape[0]} samples but Y has {Y.shape[0]}")
        n, d = X.shape
        p = Y.shape[1]
        if n < 3:
            raise ValueError(f"OP-ELM needs at least 3 samples, got {n}")
        dtype, budget = self._check_params(d)
        self._y_was_1d = np.ndim(Y) == 1
        rng = self.random_state if isinstance(self.random_state, np.random.Generator) else np.random.default_rng(self.random_state)

        X64 = X.astype(np.float64)
        in_mean = X64.mean(axis=0)
        in_scale = X64.std(axis=0)
        const_inputs = in_scale <= 1e-12 * np.maximum(1.0, np.abs(in_mean))
        in_scale[const_inputs] = 1.0
        Z64 = (X64 - in_mean) / in_scale
        Y64 = Y.astype(np.float64)
        out_mean = Y64.mean(axis=0)
        out_scale = Y64.std(axis=0)
        out_scale[out_scale <= 1e-12 * np.maximum(1.0, np.abs(out_mean))] = 1.0
        T = (Y64 - out_mean) / out_scale

        pool = sample_pool(Z64, int(self.n_sigmoid), int(self.n_gaussian), bool(self.linear), rng,
                           sigmoid_gain=self.sigmoid_gain, sigmoid_scale=self.sigmoid_scale,
                           bias_scale=self.bias_scale, gaussian_percentiles=tuple(self.gaussian_percentiles))
        m = len(pool)

        # hidden matrix, column chunks, z-scored in place (Fortran order: columns contiguous)
        t0 = time.perf_counter()
        Z = Z64.astype(dtype)
        H = np.empty((n, m), dtype=dtype, order="F")
        exclude = np.zeros(m, dtype=bool)
        for s in range(0, m, self.chunk_columns):
            e = min(m, s + self.chunk_columns)
            blk = pool.columns(Z, s, e, out=H[:, s:e])
            # reductions along the contiguous axis are pairwise sums: accurate in float32 too,
            # and no float64 temporary of the block
            mu = blk.mean(axis=0)
            blk -= mu
            sd = np.sqrt(np.einsum("ij,ij->j", blk, blk, dtype=np.float64) / n) if dtype == np.float64 \
                else np.linalg.norm(blk, axis=0).astype(np.float64) / np.sqrt(n)
            flat = sd <= 1e-6 * np.maximum(1.0, np.abs(mu.astype(np.float64)))
            sd[flat] = 1.0
            blk *= (1.0 / sd).astype(dtype)
            blk[:, flat] = 0
            exclude[s:e] = flat
        if self.linear:
            exclude[: d][const_inputs] = True
        build_s = time.perf_counter() - t0

        kinds = pool.kinds()
        cost = None
        max_cost = None
        if self.memory_bytes is not None:
            cost = kernel_bytes(kinds, d, p, dtype.itemsize)
            max_cost = float(self.memory_bytes) - (2 * d + 3 * p) * dtype.itemsize
            if max_cost < cost[~exclude].min():
                raise ValueError(f"memory_bytes = {self.memory_bytes} cannot hold even one kernel "
                                 f"(normalisation alone takes {(2 * d + 3 * p) * dtype.itemsize} bytes)")
        ranking: MRSRResult = mrsr(H, T, budget, kernel_cost=cost, max_cost=max_cost,
                                   batch=self.gram_batch, exclude=exclude)
        del H  # the float64 refit below needs only the selected columns
        order = ranking.order
        k = order.size
        log.info("OP-ELM: pool %d, MRSR kept %d kernels in %.2f s (%d passes over H, %d dropped as collinear)",
                 m, k, ranking.seconds, ranking.passes, len(ranking.dropped))

        # float64 refit of the selected columns, in MRSR order
        srt = np.argsort(order, kind="stable")
        sub = pool.subset(order)  # kernels in pool order
        HA_sorted = sub.columns(Z64)
        HA = np.empty_like(HA_sorted)
        HA[:, srt] = HA_sorted  # column i of HA is kernel order[i]
        del HA_sorted
        col_mean = HA.mean(axis=0)
        col_std = HA.std(axis=0)
        col_std[col_std <= 1e-12] = 1.0
        HA -= col_mean
        HA /= col_std
        Q, R = np.linalg.qr(HA)
        del HA
        QTt = Q.T @ T  # (k, p)

        press = None
        size = k
        if self.selection == "press":
            press = self._press_curve(Q, QTt, T)
            size = int(np.argmin(press)) + 1
            log.info("OP-ELM: PRESS chose %d of %d kernels (LOO MSE %.4g in z-units)", size, k, press[size - 1])
        beta_z = solve_triangular(R[:size, :size], QTt[:size], lower=False)  # (size, p)
        train_res = T - Q[:, :size] @ QTt[:size]
        del Q

        chosen = order[:size]
        beta_raw = beta_z / col_std[:size, None]
        bias = -(col_mean[:size] @ beta_raw)
        srt = np.argsort(chosen, kind="stable")
        kernels = pool.subset(chosen).astype(dtype)
        self.model_ = SLFN(
            kernels=kernels,
            output_weight=beta_raw[srt].astype(dtype),
            output_bias=bias.astype(dtype),
            input_mean=in_mean.astype(dtype),
            input_scale=in_scale.astype(dtype),
            output_mean=out_mean.astype(dtype),
            output_scale=out_scale.astype(dtype),
            input_names=list(self.input_names or []),
            input_units=list(self.input_units or []),
            output_names=list(self.output_names or []),
            output_units=list(self.output_units or []),
            card={
                "pool": f"{pool.n_linear} linear + {pool.n_sigmoid} sigmoid + {pool.n_gaussian} gaussian",
                "kernels": str(size),
                "training_samples": str(n),
                "selection": self.selection,
                "random_state": str(self.random_state),
            },
        )
        self.selected_ = chosen
        self.ranking_ = order
        self.mrsr_ = ranking
        self.press_ = press
        self.pool_size_ = m
        self.n_kernels_ = size
        self.n_features_in_ = d
        self.n_outputs_ = p
        self.train_mse_ = float(np.mean((train_res * out_scale) ** 2))
        self.build_seconds_ = build_s
        self.fit_seconds_ = time.perf_counter() - t_start
        return self

    @staticmethod
    def _press_curve(Q: np.ndarray, QTt: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Mean PRESS (leave-one-out squared error, z-units, averaged over outputs) for every size 1..k."""
        n, k = Q.shape
        resid = T.copy()
        lev = np.full(n, 1.0 / n)  # the intercept of centred columns
        press = np.empty(k)
        for i in range(k):
            q = Q[:, i]
            resid -= np.outer(q, QTt[i])
            lev += q * q
            denom = np.maximum(1.0 - lev, 1e-12)
            press[i] = float(np.mean((resid / denom[:, None]) ** 2))
        return press

    # --------------------------------------------------------------- predict
    def _check_fitted(self) -> None:
        if not hasattr(self, "model_"):
            raise RuntimeError("this OPELM is not fitted yet: call fit(X, Y) first")

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Predictions (n, p) (or (n,) if fitted on a 1-D Y)."""
        self._check_fitted()
        X = _as_2d_finite("X", X)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X has {X.shape[1]} features, the model was fitted on {self.n_features_in_}")
        Yp = self.model_.predict(X)
        return Yp[:, 0] if self._y_was_1d else Yp

    def score(self, X: np.ndarray, Y: np.ndarray) -> float:
        """Coefficient of determination R² averaged over outputs."""
        Y = _as_2d_finite("Y", Y)
        P = self.predict(X).reshape(Y.shape)
        ss_res = ((Y - P) ** 2).sum(0)
        ss_tot = ((Y - Y.mean(0)) ** 2).sum(0)
        return float(np.mean(1.0 - ss_res / np.maximum(ss_tot, 1e-300)))

    def get_params(self, deep: bool = True) -> dict:
        return {k: getattr(self, k) for k in (
            "n_kernels", "memory_bytes", "n_sigmoid", "n_gaussian", "linear", "sigmoid_gain", "sigmoid_scale",
            "bias_scale", "gaussian_percentiles", "selection", "dtype", "chunk_columns", "gram_batch",
            "random_state", "input_names", "input_units", "output_names", "output_units")}

    def set_params(self, **params) -> "OPELM":
        valid = self.get_params()
        for key, value in params.items():
            if key not in valid:
                raise ValueError(f"unknown OPELM parameter {key!r}")
            setattr(self, key, value)
        return self
