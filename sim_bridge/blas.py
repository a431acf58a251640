"""numpy's own BLAS, callable from compiled code: the CBLAS functions numpy's matrix products call.

The rollout engine's compiled kernels (``sim_bridge.engine_kernels``) and the SLFN's batched exact
evaluation (``elm_footstep.opelm.slfn``) form some products with exactly the BLAS call numpy makes for
the serial path, so that both round the same way on any CPU (a BLAS kernel may fuse multiply-adds; a
plain loop would not). :func:`numpy_cblas` finds the library numpy loaded (threadpoolctl) and returns
ctypes functions, which numba kernels take as arguments (a function pointer passed in keeps the kernels
cacheable).
"""
from __future__ import annotations

import ctypes
import functools
from typing import Any, NamedTuple


class CBLAS(NamedTuple):
    """ctypes functions with the CBLAS signatures (row-major enums 101, no-transpose 111, transpose 112)."""

    dgemm: Any
    dgemv: Any
    sgemv: Any


@functools.lru_cache(maxsize=1)
def numpy_cblas() -> CBLAS:
    """numpy's CBLAS ``dgemm``, ``dgemv``, ``sgemv``; RuntimeError where numpy's BLAS cannot be found."""
    import threadpoolctl

    paths = [i["filepath"] for i in threadpoolctl.threadpool_info()
             if i.get("user_api") == "blas" and "numpy" in str(i.get("filepath", ""))]
    e, d, f, p = ctypes.c_int, ctypes.c_double, ctypes.c_float, ctypes.c_void_p
    for path in paths:
        lib = ctypes.CDLL(path)
        # numpy's wheels bundle scipy-openblas (64-bit integers, prefixed symbols); other builds plain CBLAS
        for prefix, suffix, dim in (("scipy_cblas_", "64_", ctypes.c_int64), ("cblas_", "", ctypes.c_int)):
            names = [f"{prefix}{n}{suffix}" for n in ("dgemm", "dgemv", "sgemv")]
            if not all(hasattr(lib, n) for n in names):
                continue
            gemm = ctypes.CFUNCTYPE(None, e, e, e, dim, dim, dim, d, p, dim, p, dim, d, p, dim)((names[0], lib))
            dgemv = ctypes.CFUNCTYPE(None, e, e, dim, dim, d, p, dim, p, dim, d, p, dim)((names[1], lib))
            sgemv = ctypes.CFUNCTYPE(None, e, e, dim, dim, f, p, dim, p, dim, f, p, dim)((names[2], lib))
            return CBLAS(gemm, dgemv, sgemv)
    raise RuntimeError(f"numpy's BLAS (CBLAS dgemm / dgemv / sgemv) not found (threadpoolctl sees {paths})")
