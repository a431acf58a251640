"""Built-in regression problems for the OP-ELM benchmarks and the fit demo (seeded, smooth)."""
from __future__ import annotations

import numpy as np


def smooth_targets(X: np.ndarray) -> np.ndarray:
    """Two smooth targets of 12 inputs (each uses a different half of the inputs plus a coupling)."""
    x = X
    y1 = np.sin(x[:, 0] + x[:, 1]) + 0.5 * x[:, 2] * x[:, 3] + np.tanh(x[:, 4]) + 0.3 * np.cos(x[:, 5] - x[:, 11])
    y2 = np.cos(x[:, 6]) * x[:, 7] + np.exp(-x[:, 8] ** 2) + 0.3 * x[:, 9] - 0.2 * x[:, 10] * x[:, 0]
    return np.c_[y1, y2]


def smooth_problem(n_train: int, n_test: int, d: int = 12, noise: float = 0.05, seed: int = 0):
    """(X, Y, X_test, Y_test): inputs U(−2, 2)^d, training targets with Gaussian noise, clean test targets."""
    if d < 12:
        raise ValueError("the built-in problem has 12 inputs")
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2.0, 2.0, (n_train, d))
    Y = smooth_targets(X) + noise * rng.standard_normal((n_train, 2))
    Xt = rng.uniform(-2.0, 2.0, (n_test, d))
    return X, Y, Xt, smooth_targets(Xt)
