"""The random kernel pool of OP-ELM: linear, sigmoid (tanh) and Gaussian kernels.

All kernels act on z-scored inputs ``z = (x - input_mean) / input_scale``:

- linear:   ``h = z[i]`` (the d inputs themselves);
- sigmoid:  ``h = tanh(w . z + b)``, ``w ~ U(-s, s)^d``, ``b ~ U(-s_b, s_b)``;
- Gaussian: ``h = exp(-mean((z - c)^2) / sigma^2)``, ``c`` a random training point,
  ``sigma ~ U(P20, P60)`` of the pairwise RMS distances of the training points.

The OP-ELM toolbox draws sigmoid weights from U(-5, 5), which saturates on 12 z-scored inputs
(pre-activation std ~ 10). The default here is ``s = sqrt(3 / d) * sigmoid_gain`` so that the
pre-activation of ``w . z`` has standard deviation ``sigmoid_gain``; both are parameters.

A pool is a set of parameters; its columns are computed on demand, in chunks, in float32 or
float64, and never kept in float64 unless asked for.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KIND_LINEAR, KIND_SIGMOID, KIND_GAUSSIAN = 0, 1, 2
KIND_NAMES = {KIND_LINEAR: "linear", KIND_SIGMOID: "sigmoid", KIND_GAUSSIAN: "gaussian"}


@dataclass
class KernelSet:
    """Parameters of a set of kernels, in the order ``[linear | sigmoid | gaussian]``.

    Attributes
    ----------
    linear_index : (n_linear,) int array, which input each linear kernel passes through.
    sigmoid_weight : (n_sigmoid, d) weights w; sigmoid_bias : (n_sigmoid,) biases b.
    gaussian_centre : (n_gaussian, d) centres c; gaussian_width : (n_gaussian,) widths sigma.
    All in z-scored input space.
    """

    linear_index: np.ndarray
    sigmoid_weight: np.ndarray
    sigmoid_bias: np.ndarray
    gaussian_centre: np.ndarray
    gaussian_width: np.ndarray

    @property
    def n_inputs(self) -> int:
        return int(self.sigmoid_weight.shape[1])

    @property
    def n_linear(self) -> int:
        return int(self.linear_index.shape[0])

    @property
    def n_sigmoid(self) -> int:
        return int(self.sigmoid_weight.shape[0])

    @property
    def n_gaussian(self) -> int:
        return int(self.gaussian_centre.shape[0])

    def __len__(self) -> int:
        return self.n_linear + self.n_sigmoid + self.n_gaussian

    def kinds(self) -> np.ndarray:
        """Kind code of each kernel (KIND_LINEAR, KIND_SIGMOID, KIND_GAUSSIAN)."""
        return np.concatenate([
            np.full(self.n_linear, KIND_LINEAR, np.int8),
            np.full(self.n_sigmoid, KIND_SIGMOID, np.int8),
            np.full(self.n_gaussian, KIND_GAUSSIAN, np.int8),
        ])

    def subset(self, index: np.ndarray) -> "KernelSet":
        """The kernels at positions ``index`` (kept in pool order within each kind)."""
        index = np.sort(np.asarray(index, dtype=np.int64))
        a, b = self.n_linear, self.n_linear + self.n_sigmoid
        lin = index[index < a]
        sig = index[(index >= a) & (index < b)] - a
        gau = index[index >= b] - b
        return KernelSet(
            linear_index=self.linear_index[lin].copy(),
            sigmoid_weight=self.sigmoid_weight[sig].copy(),
            sigmoid_bias=self.sigmoid_bias[sig].copy(),
            gaussian_centre=self.gaussian_centre[gau].copy(),
            gaussian_width=self.gaussian_width[gau].copy(),
        )

    def astype(self, dtype: np.dtype) -> "KernelSet":
        return KernelSet(
            self.linear_index.astype(np.int64),
            self.sigmoid_weight.astype(dtype),
            self.sigmoid_bias.astype(dtype),
            self.gaussian_centre.astype(dtype),
            self.gaussian_width.astype(dtype),
        )

    def columns(self, Z: np.ndarray, start: int = 0, stop: int | None = None,
                out: np.ndarray | None = None) -> np.ndarray:
        """Kernel outputs ``H[:, start:stop]`` for z-scored inputs ``Z`` (n, d), in Z's dtype.

        ``out`` (n, stop - start) is filled in place when given (it may be a slice of a larger,
        Fortran-ordered matrix).
        """
        n = Z.shape[0]
        stop = len(self) if stop is None else stop
        dtype = Z.dtype
        if out is None:
            out = np.empty((n, stop - start), dtype=dtype, order="F")
        a, b = self.n_linear, self.n_linear + self.n_sigmoid
        # linear part
        lo, hi = max(start, 0), min(stop, a)
        if hi > lo:
            out[:, lo - start:hi - start] = Z[:, self.linear_index[lo:hi]]
        # sigmoid part
        lo, hi = max(start, a), min(stop, b)
        if hi > lo:
            W = self.sigmoid_weight[lo - a:hi - a].astype(dtype, copy=False)
            block = out[:, lo - start:hi - start]
            np.matmul(Z, W.T, out=block)
            block += self.sigmoid_bias[lo - a:hi - a].astype(dtype, copy=False)
            np.tanh(block, out=block)
        # Gaussian part
        lo, hi = max(start, b), min(stop, len(self))
        if hi > lo:
            C = self.gaussian_centre[lo - b:hi - b].astype(dtype, copy=False)
            s = self.gaussian_width[lo - b:hi - b].astype(dtype, copy=False)
            d = Z.shape[1]
            sq = (Z * Z).sum(axis=1)[:, None] - 2.0 * (Z @ C.T) + (C * C).sum(axis=1)[None, :]
            np.maximum(sq, 0.0, out=sq)
            out[:, lo - start:hi - start] = np.exp(-(sq / d) / (s * s))
        return out


def sample_pool(
    Z: np.ndarray,
    n_sigmoid: int,
    n_gaussian: int,
    linear: bool,
    rng: np.random.Generator,
    sigmoid_gain: float = 1.0,
    sigmoid_scale: float | None = None,
    bias_scale: float = 1.0,
    gaussian_percentiles: tuple[float, float] = (20.0, 60.0),
) -> KernelSet:
    """Draw a kernel pool for z-scored training inputs ``Z`` (n, d)."""
    n, d = Z.shape
    s = float(sigmoid_scale) if sigmoid_scale is not None else np.sqrt(3.0 / d) * sigmoid_gain
    W = rng.uniform(-s, s, size=(n_sigmoid, d))
    bias = rng.uniform(-bias_scale, bias_scale, size=n_sigmoid)
    if n_gaussian > 0:
        centres = Z[rng.integers(0, n, size=n_gaussian)].astype(np.float64)
        # RMS pairwise distances on a subsample (the kernel uses mean((z - c)^2))
        m = min(n, 1000)
        sub = Z[rng.choice(n, size=m, replace=False)].astype(np.float64)
        sq = (sub * sub).sum(1)[:, None] - 2 * sub @ sub.T + (sub * sub).sum(1)[None, :]
        iu = np.triu_indices(m, 1)
        dist = np.sqrt(np.maximum(sq[iu], 0.0) / d)
        lo, hi = np.percentile(dist, gaussian_percentiles)
        widths = rng.uniform(lo, hi, size=n_gaussian)
        widths = np.maximum(widths, 1e-6)
    else:
        centres = np.zeros((0, d))
        widths = np.zeros(0)
    return KernelSet(
        linear_index=np.arange(d if linear else 0, dtype=np.int64),
        sigmoid_weight=W,
        sigmoid_bias=bias,
        gaussian_centre=centres,
        gaussian_width=widths,
    )
