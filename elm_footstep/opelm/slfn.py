"""The single-hidden-layer feed-forward network (SLFN) that an OP-ELM fit produces.

    z = (x − input_mean) / input_scale
    h = [ z[linear_index] | tanh(W z + b) | exp(−mean((z − c)²) / σ²) ]
    y = output_mean + output_scale · (h · output_weight + output_bias)

The kernel columns' z-scoring of the fit is folded into ``output_weight`` / ``output_bias``, so a
model is exactly these arrays plus names, units and a card (where it came from). Parameters are
stored in the model's dtype (float32 by default; the fit is done in float64 and rounded once), and
evaluation uses that dtype for the hidden layer. For speed the input normalisation and the output
scaling are folded once more into evaluation arrays when the model is built; the stored arrays
stay the documented ones.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

from .pool import KernelSet

_CHUNK_BYTES = 1024 * 1024  # hidden-layer block per chunk: stays in cache


def single_thread_blas():
    """Limit BLAS to one thread for the rest of the process (or as a context manager).

    An SLFN's products are small (12 × 1,000): a multi-threaded BLAS spends more time waking and
    synchronising threads than computing, and on a loaded machine 3-50× longer. The policy node
    and the evaluation benchmark call this once; OP-ELM fitting keeps all threads.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


@dataclass
class SLFN:
    """A fitted SLFN (see module docstring for the formula). Build with OP-ELM or ``load_model``."""

    kernels: KernelSet
    output_weight: np.ndarray  # (k, p), rows in the kernels' order
    output_bias: np.ndarray  # (p,)
    input_mean: np.ndarray  # (d,)
    input_scale: np.ndarray  # (d,)
    output_mean: np.ndarray  # (p,)
    output_scale: np.ndarray  # (p,)
    input_names: list[str] = field(default_factory=list)
    input_units: list[str] = field(default_factory=list)
    output_names: list[str] = field(default_factory=list)
    output_units: list[str] = field(default_factory=list)
    card: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        d, p = self.n_inputs, self.n_outputs
        checks = {
            "output_weight": (self.output_weight.shape, (len(self.kernels), p)),
            "output_bias": (self.output_bias.shape, (p,)),
            "input_mean": (self.input_mean.shape, (d,)),
            "input_scale": (self.input_scale.shape, (d,)),
            "output_mean": (self.output_mean.shape, (p,)),
            "output_scale": (self.output_scale.shape, (p,)),
            "sigmoid_weight": (self.kernels.sigmoid_weight.shape, (self.kernels.n_sigmoid, d)),
            "sigmoid_bias": (self.kernels.sigmoid_bias.shape, (self.kernels.n_sigmoid,)),
            "gaussian_centre": (self.kernels.gaussian_centre.shape, (self.kernels.n_gaussian, d)),
            "gaussian_width": (self.kernels.gaussian_width.shape, (self.kernels.n_gaussian,)),
        }
        for name, (got, want) in checks.items():
            if tuple(got) != tuple(want):
                raise ValueError(f"SLFN array {name} has shape {tuple(got)}, expected {want}")
        li = self.kernels.linear_index
        if li.size and (li.min() < 0 or li.max() >= d):
            raise ValueError(f"linear kernel index out of range 0..{d - 1}")
        # Scales divide (input) or multiply (output) every value: a subnormal or huge one makes
        # every prediction non-finite, so each must be a normal positive number whose reciprocal
        # is finite in the model's dtype too.
        finfo = np.finfo(self.dtype) if np.issubdtype(self.dtype, np.floating) else np.finfo(np.float64)
        for name in ("input_scale", "output_scale"):
            a = getattr(self, name)
            if not np.all(np.isfinite(a)) or np.any(a < finfo.tiny) or np.any(a > 1.0 / finfo.tiny):
                raise ValueError(f"SLFN {name} must be normal positive finite numbers "
                                 f"({finfo.tiny:.3g} to {1.0 / finfo.tiny:.3g} in {finfo.dtype})")
        for name in ("output_weight", "output_bias", "input_mean", "output_mean"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ValueError(f"SLFN {name} contains NaN or inf")
        if not (np.all(np.isfinite(self.kernels.sigmoid_weight)) and np.all(np.isfinite(self.kernels.sigmoid_bias))
                and np.all(np.isfinite(self.kernels.gaussian_centre))):
            raise ValueError("SLFN kernel parameters contain NaN or inf")
        width = self.kernels.gaussian_width
        if np.any(~np.isfinite(width)) or np.any(width <= 0):
            raise ValueError("SLFN Gaussian widths must be finite and positive")
        # evaluation divides by d·σ²: it must stay finite in the model's dtype (a subnormal σ gives inf,
        # and inf · 0 = NaN at the centre)
        if width.size and np.any(1.0 / (d * width.astype(np.float64) ** 2) > finfo.max):
            raise ValueError(f"SLFN Gaussian widths are too small for {finfo.dtype} (d·σ² underflows)")
        for names, count, what in ((self.input_names, d, "input_names"), (self.input_units, d, "input_units"),
                                   (self.output_names, p, "output_names"), (self.output_units, p, "output_units")):
            if names and len(names) != count:
                raise ValueError(f"SLFN {what} has {len(names)} entries, expected {count}")
        self._build_eval()

    # ------------------------------------------------------------------ sizes
    @property
    def n_inputs(self) -> int:
        return int(self.input_mean.shape[0])

    @property
    def n_outputs(self) -> int:
        return int(self.output_mean.shape[0])

    @property
    def n_kernels(self) -> int:
        return len(self.kernels)

    @property
    def dtype(self) -> np.dtype:
        return self.output_weight.dtype

    @property
    def n_numbers(self) -> int:
        """Numbers a controller must store to evaluate the model (all parameters, normalisation included)."""
        ks = self.kernels
        return int(
            ks.n_linear  # which input each linear kernel passes
            + ks.sigmoid_weight.size + ks.sigmoid_bias.size
            + ks.gaussian_centre.size + ks.gaussian_width.size
            + self.output_weight.size + self.output_bias.size
            + 2 * self.n_inputs + 2 * self.n_outputs
        )

    def with_output_gain(self, gain: float) -> "SLFN":
        """The same network with every output multiplied by ``gain`` (> 0): ``output_mean`` and
        ``output_scale`` scaled, everything else shared. What a correction model runs as behind its
        card's ``correction_gain`` (:class:`elm_footstep.policy.SLFNFootholdPolicy`)."""
        gain = float(gain)
        if not (np.isfinite(gain) and gain > 0):
            raise ValueError(f"an output gain must be a finite number > 0, got {gain!r}")
        mean, scale = self.output_mean, self.output_scale
        return replace(self, output_mean=(mean * gain).astype(mean.dtype),
                       output_scale=(scale * gain).astype(scale.dtype), card=dict(self.card))

    # ------------------------------------------------------------- evaluation
    def _build_eval(self) -> None:
        ks = self.kernels
        dt = self.dtype
        mu = self.input_mean.astype(np.float64)
        sc = self.input_scale.astype(np.float64)
        osc = self.output_scale.astype(np.float64)
        beta = self.output_weight.astype(np.float64) * osc[None, :]
        const = self.output_mean.astype(np.float64) + osc * self.output_bias.astype(np.float64)
        nl, ns = ks.n_linear, ks.n_sigmoid
        # linear: z_i = (x_i − μ_i)/s_i folded into weights on raw x
        bl = beta[:nl] / sc[ks.linear_index][:, None]
        const = const - (mu[ks.linear_index] / sc[ks.linear_index]) @ beta[:nl]
        # sigmoid: w·z + b = (w/s)·x + (b − (w/s)·μ)
        W = ks.sigmoid_weight.astype(np.float64) / sc[None, :]
        b = ks.sigmoid_bias.astype(np.float64) - W @ mu
        lin_full = np.zeros((self.n_inputs, self.n_outputs))
        np.add.at(lin_full, ks.linear_index, bl)  # linear kernels as one (d, p) matrix on raw x
        self._d = d = self.n_inputs
        # sigmoid weights with the bias as an extra input row: h = tanh([x, 1] · WbT)
        # tanh(u) = 1 − 2 / (exp(2u) + 1): numpy's exp is vectorised where its tanh is not (about 2-3×
        # faster on CPUs without AVX-512); the 2 goes into the weights, the 1 and the −2 into the output
        # layer, so the hidden layer costs exp, +1, reciprocal. exp overflows to inf for large u,
        # giving exactly the limit tanh = 1; nothing can produce NaN.
        beta_s = beta[nl:nl + ns]
        const = const + beta_s.sum(axis=0)
        self._sig_WbT = np.ascontiguousarray(2.0 * np.vstack([W.T, b[None, :]]), dtype=dt)
        self._sig_beta = np.ascontiguousarray(-2.0 * beta_s, dtype=dt)
        self._lin_full = np.ascontiguousarray(lin_full, dtype=dt)
        self._gau_beta = np.ascontiguousarray(beta[nl + ns:], dtype=dt)
        self._gau_CT = np.ascontiguousarray(ks.gaussian_centre.T, dtype=dt)
        self._gau_C2 = (ks.gaussian_centre.astype(np.float64) ** 2).sum(1).astype(dt)
        self._gau_inv = (1.0 / (d * ks.gaussian_width.astype(np.float64) ** 2)).astype(dt)
        self._const = const.astype(dt)
        # single-query path: numpy's per-call overhead (~2 µs a call on slow VMs) dominates 1,000 values,
        # so it uses tanh itself (one call instead of exp, +1, reciprocal) and the output bias as one
        # more row of the output weights, fed by a constant 1
        self._one_WbT = np.ascontiguousarray(np.vstack([W.T, b[None, :]]), dtype=dt)
        self._one_beta_aug = np.ascontiguousarray(np.vstack([beta_s, (const - beta_s.sum(axis=0))[None, :]]), dtype=dt)
        self._tls = threading.local()  # per-thread buffers of predict_one (no allocation per query)
        self._mu = mu.astype(dt)
        self._inv_sc = (1.0 / sc).astype(dt)
        self._has_lin, self._has_sig, self._has_gau = nl > 0, ns > 0, ks.n_gaussian > 0

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """One input (d,) → one output (p,) in float64; the path a controller calls per foothold.

        Works in per-thread buffers (thread-safe, nothing allocated but the result).
        """
        try:
            return self._predict_rows(x, 0)
        except ValueError:
            raise ValueError(f"predict_one expects a vector of {self._d} inputs, got shape {np.shape(x)}") from None

    def predict_each(self, X: np.ndarray) -> np.ndarray:
        """Inputs (n, d) → outputs (n, p) in float64, each row exactly as :meth:`predict_one` computes it
        (the same BLAS call per row, one vectorised tanh over all rows): what the batched rollout engine
        evaluates a learned policy with, so that its rollouts equal the serial ones bit for bit. Models
        with Gaussian kernels (or without numpy's BLAS at hand) go row by row through predict_one."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self._d:
            raise ValueError(f"predict_each expects an array of shape (n, {self._d}), got {X.shape}")
        n = X.shape[0]
        sgemv = getattr(self, "_each_sgemv", None)
        if sgemv is None:  # numpy's own sgemv, for the exact batched path (False: row by row instead)
            sgemv = False
            if self._has_sig and not self._has_gau and self.dtype == np.float32:
                try:
                    from sim_bridge.blas import numpy_cblas

                    sgemv = numpy_cblas().sgemv
                except RuntimeError:
                    pass
            self._each_sgemv = sgemv
        if sgemv is False:
            return np.array([self.predict_one(x) for x in X]).reshape(n, self.n_outputs)
        k = self.kernels.n_sigmoid
        bufs = getattr(self._tls, "each", None)  # per-thread buffers, grown to the largest batch seen
        if bufs is None or bufs[0].shape[0] < n:
            cap = max(n, 2 * bufs[0].shape[0] if bufs is not None else 16)
            bufs = self._tls.each = (np.ones((cap, self._d + 1), dtype=np.float32),
                                     np.ones((cap, k + 1), dtype=np.float32))
        xb, hb = bufs[0][:n], bufs[1][:n]
        xb[:, :self._d] = X
        hb[:, k] = 1.0
        out = np.empty((n, self.n_outputs))
        _first_layer(sgemv, xb, self._one_WbT, hb)
        np.tanh(hb[:, :k], out=hb[:, :k])  # row by row over k contiguous values, as predict_one's call
        _output_layer(sgemv, hb, self._one_beta_aug, np.ascontiguousarray(xb[:, :self._d]), self._lin_full,
                      self._has_lin, out)
        return out

    def predict_rows(self, X: np.ndarray) -> np.ndarray:
        """A few inputs (n, d) → outputs (n, p) in float64 with :meth:`predict_one`'s arithmetic
        (tanh, per-thread buffers): e.g. the four legs of one state in one call."""
        X = np.asarray(X)
        if X.ndim != 2 or X.shape[1] != self._d:
            raise ValueError(f"predict_rows expects an array of shape (n, {self._d}), got {X.shape}")
        return self._predict_rows(X, X.shape[0])

    def _predict_rows(self, x: np.ndarray, n: int) -> np.ndarray:
        """``x`` (d,) when ``n`` = 0, else (n, d)."""
        bufs_by_n = getattr(self._tls, "bufs", None)
        if bufs_by_n is None:
            bufs_by_n = self._tls.bufs = {}
        bufs = bufs_by_n.get(n)
        if bufs is None:
            d, k = self._d, self.kernels.n_sigmoid
            lead = (n,) if n else ()
            xb = np.ones(lead + (d + 1,), dtype=self.dtype)
            hb = np.ones(lead + (k + 1,), dtype=self.dtype)
            bufs = bufs_by_n[n] = (xb, xb[..., :d], hb, hb[..., :k])
        xb, xv, hb, hv = bufs
        xv[...] = x
        if self._has_sig:
            np.matmul(xb, self._one_WbT, out=hv)
            np.tanh(hv, out=hv)
            y = hb @ self._one_beta_aug  # includes the output bias (hb's last entry is 1)
        else:
            y = np.broadcast_to(self._const, (n, self.n_outputs) if n else self._const.shape).copy()
        if self._has_lin:
            y += xv @ self._lin_full
        if self._has_gau:
            z = (xv - self._mu) * self._inv_sc
            sq = (z * z).sum(-1)[..., None] - 2.0 * (z @ self._gau_CT) + self._gau_C2
            np.maximum(sq, 0, out=sq)
            y += np.exp(-sq * self._gau_inv) @ self._gau_beta
        return y.astype(np.float64)

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Inputs (n, d) → outputs (n, p) in float64, in cache-sized chunks (memory stays bounded)."""
        X = np.asarray(X)
        d = self._d
        if X.ndim != 2 or X.shape[1] != d:
            raise ValueError(f"predict expects an array of shape (n, {d}), got {X.shape}")
        n = X.shape[0]
        out = np.empty((n, self.n_outputs))
        k = max(self.n_kernels, 1)
        chunk = max(1, min(n, _CHUNK_BYTES // (k * self.dtype.itemsize)))
        xb = np.ones((chunk, d + 1), dtype=self.dtype)
        h = np.empty((chunk, self.kernels.n_sigmoid), dtype=self.dtype)
        for s in range(0, n, chunk):
            m = min(chunk, n - s)
            xs = xb[:m]
            xs[:, :d] = X[s:s + m]
            y = np.broadcast_to(self._const, (m, self.n_outputs)).copy()
            if self._has_sig:
                hs = h[:m]
                np.matmul(xs, self._sig_WbT, out=hs)
                with np.errstate(over="ignore"):
                    np.exp(hs, out=hs)
                hs += 1.0
                np.reciprocal(hs, out=hs)
                y += hs @ self._sig_beta
            if self._has_lin:
                y += xs[:, :d] @ self._lin_full
            if self._has_gau:
                z = (xs[:, :d] - self._mu) * self._inv_sc
                sq = (z * z).sum(1)[:, None] - 2.0 * (z @ self._gau_CT) + self._gau_C2[None, :]
                np.maximum(sq, 0, out=sq)
                y += np.exp(-sq * self._gau_inv) @ self._gau_beta
            out[s:s + m] = y
        return out


@njit(cache=True)
def _first_layer(sgemv, xb, WbT, hb):
    """hb[q, :k] = xb[q] @ WbT for every row: numpy's call for a vector times a matrix (row-major, the
    matrix transposed)."""
    d1, k = WbT.shape
    for q in range(xb.shape[0]):
        sgemv(101, 112, d1, k, 1.0, WbT.ctypes, k, xb[q].ctypes, 1, 0.0, hb[q].ctypes, 1)


@njit(cache=True)
def _output_layer(sgemv, hb, beta_aug, xv, lin_full, has_lin, out):
    """out[q] = hb[q] @ beta_aug (+ xv[q] @ lin_full), in float32 as predict_one, then as float64."""
    p = beta_aug.shape[1]
    y = np.empty(p, dtype=np.float32)
    y2 = np.empty(p, dtype=np.float32)
    for q in range(hb.shape[0]):
        sgemv(101, 112, beta_aug.shape[0], p, 1.0, beta_aug.ctypes, p, hb[q].ctypes, 1, 0.0, y.ctypes, 1)
        if has_lin:
            sgemv(101, 112, lin_full.shape[0], p, 1.0, lin_full.ctypes, p, xv[q].ctypes, 1, 0.0, y2.ctypes, 1)
            for j in range(p):
                y[j] = y[j] + y2[j]
        for j in range(p):
            out[q, j] = np.float64(y[j])


def average_models(models, weights=None, card: dict[str, str] | None = None) -> SLFN:
    """One SLFN computing the weighted mean of ``models``' outputs exactly: an ensemble of ELMs.

    An SLFN is linear in its output layer, so the mean of K networks is one network with the K hidden
    layers side by side and each member's output weights scaled by its weight. The result is expressed
    in the first model's input and output normalisation: a member normalised differently has its
    sigmoid weights and biases (and linear kernels) re-expressed in that normalisation, which is exact;
    Gaussian kernels can only be carried over between members with equal input scales (their widths
    are isotropic). The linear kernels of all members on the same input become one kernel.

    ``weights``: one non-negative number per model (default: equal), normalised to sum to 1.
    ``card``: the result's card (default: the first model's, with ``ensemble_members`` added).
    """
    models = list(models)
    if not models:
        raise ValueError("average_models needs at least one model")
    ref = models[0]
    d, p = ref.n_inputs, ref.n_outputs
    for i, m in enumerate(models[1:], start=1):
        if (m.n_inputs, m.n_outputs) != (d, p):
            raise ValueError(f"model {i} maps {m.n_inputs} inputs to {m.n_outputs} outputs, model 0 {d} to {p}")
        if m.dtype != ref.dtype:
            raise ValueError(f"model {i} is stored in {m.dtype}, model 0 in {ref.dtype}")
        for what in ("input_names", "output_names", "input_units", "output_units"):
            if getattr(m, what) and getattr(ref, what) and getattr(m, what) != getattr(ref, what):
                raise ValueError(f"model {i}'s {what} differ from model 0's: {getattr(m, what)} vs {getattr(ref, what)}")
    if weights is None:
        w = np.full(len(models), 1.0 / len(models))
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (len(models),) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ValueError(f"weights must be {len(models)} finite non-negative numbers with a positive sum")
        w = w / w.sum()
    mu, sc = ref.input_mean.astype(np.float64), ref.input_scale.astype(np.float64)
    om, osc = ref.output_mean.astype(np.float64), ref.output_scale.astype(np.float64)
    lin_beta = np.zeros((d, p))
    has_lin = np.zeros(d, dtype=bool)
    sig_w, sig_b, sig_beta, gau_c, gau_s, gau_beta = [], [], [], [], [], []
    bias = np.zeros(p)
    for wk, m in zip(w, models):
        ks = m.kernels
        mu_k, sc_k = m.input_mean.astype(np.float64), m.input_scale.astype(np.float64)
        # y = om_k + os_k (h_k β_k + b_k) → in the reference scale: os (h_k β' + b') with β' = wk os_k / os β_k
        scale = wk * m.output_scale.astype(np.float64) / osc
        beta = m.output_weight.astype(np.float64) * scale[None, :]
        bias += (wk * (m.output_mean.astype(np.float64) - om) / osc
                 + m.output_bias.astype(np.float64) * scale)
        ratio = sc / sc_k  # z_k = ratio · z + shift
        shift = (mu - mu_k) / sc_k
        nl, ns = ks.n_linear, ks.n_sigmoid
        for j, i in enumerate(ks.linear_index):
            lin_beta[i] += ratio[i] * beta[j]
            bias += shift[i] * beta[j]
            has_lin[i] = True
        W = ks.sigmoid_weight.astype(np.float64)
        sig_w.append(W * ratio[None, :])
        sig_b.append(ks.sigmoid_bias.astype(np.float64) + W @ shift)
        sig_beta.append(beta[nl:nl + ns])
        if ks.n_gaussian:
            if not np.allclose(ratio, 1.0, rtol=1e-6, atol=0.0):
                raise ValueError("a model with Gaussian kernels can only be averaged with models of equal input scales")
            gau_c.append(ks.gaussian_centre.astype(np.float64) - shift[None, :])
            gau_s.append(ks.gaussian_width.astype(np.float64))
            gau_beta.append(beta[nl + ns:])
    lin_index = np.flatnonzero(has_lin)
    kernels = KernelSet(linear_index=lin_index.astype(np.int64),
                        sigmoid_weight=np.vstack(sig_w) if sig_w else np.zeros((0, d)),
                        sigmoid_bias=np.concatenate(sig_b) if sig_b else np.zeros(0),
                        gaussian_centre=np.vstack(gau_c) if gau_c else np.zeros((0, d)),
                        gaussian_width=np.concatenate(gau_s) if gau_s else np.zeros(0)).astype(ref.dtype)
    out_w = np.vstack([lin_beta[lin_index], *sig_beta, *gau_beta])
    if card is None:
        card = dict(ref.card)
        card["ensemble_members"] = str(len(models))
    dt = ref.dtype
    return SLFN(kernels=kernels, output_weight=out_w.astype(dt), output_bias=bias.astype(dt),
                input_mean=ref.input_mean.copy(), input_scale=ref.input_scale.copy(),
                output_mean=ref.output_mean.copy(), output_scale=ref.output_scale.copy(),
                input_names=list(ref.input_names), input_units=list(ref.input_units),
                output_names=list(ref.output_names), output_units=list(ref.output_units), card=dict(card))
