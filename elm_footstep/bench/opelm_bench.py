"""OP-ELM training benchmark: time, peak memory and test error, against hpelm 1.0.10 in the same run.

Presets: ``mid`` (10,000 × 12 → 2, 5,000 test samples, 2,000 sigmoid kernels, 300 selected; hpelm's
``ELM.train(X, T, 'LOO', 'OP', kmax=300)`` beside it), ``paper`` (60,000 × 12 → 2, pool 30,000
linear + sigmoid, 1,000 selected; no peer: hpelm's MRSR would need ≈ 36 GB), ``tiny`` (for tests).
"""
from __future__ import annotations

import argparse
import resource
import time
import warnings

PRESETS = {
    "tiny": dict(n_train=1000, n_test=500, n_sigmoid=200, linear=False, n_kernels=40, peer=True),
    "mid": dict(n_train=10_000, n_test=5_000, n_sigmoid=2_000, linear=False, n_kernels=300, peer=True),
    "paper": dict(n_train=60_000, n_test=10_000, n_sigmoid=30_000 - 12, linear=True, n_kernels=1_000, peer=False),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=sorted(PRESETS), default="mid")
    parser.add_argument("--json", metavar="PATH", help="write the figures as one flat JSON object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-peer", action="store_true", help="skip hpelm (figures then lack the comparison)")


def _peak_rss_gib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 ** 2  # kB on Linux


def run_hpelm(X, Y, Xt, Yt, n_sigmoid: int, kmax: int) -> tuple[float, float]:
    """Train hpelm's OP-ELM the documented way; (train seconds, test MSE)."""
    import numpy as np
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from hpelm import ELM
        elm = ELM(X.shape[1], Y.shape[1])
        elm.add_neurons(n_sigmoid, "sigm")
        t0 = time.perf_counter()
        elm.train(X, Y, "LOO", "OP", kmax=kmax)
        dt = time.perf_counter() - t0
        mse = float(np.mean((elm.predict(Xt) - Yt) ** 2))
    return dt, mse


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..opelm import OPELM
    from ..report import format_table, write_json
    from .problems import smooth_problem

    cfg = PRESETS[args.preset]
    X, Y, Xt, Yt = smooth_problem(cfg["n_train"], cfg["n_test"], seed=args.seed)
    est = OPELM(n_kernels=cfg["n_kernels"], n_sigmoid=cfg["n_sigmoid"], linear=cfg["linear"],
                random_state=args.seed)
    t0 = time.perf_counter()
    est.fit(X, Y)
    train_s = time.perf_counter() - t0
    test_mse = float(np.mean((est.predict(Xt) - Yt) ** 2))
    figures = {"preset": args.preset, "train_s": train_s, "test_mse": test_mse,
               "peak_rss_gib": _peak_rss_gib(), "kernels": est.n_kernels_, "pool": est.pool_size_,
               "n_train": cfg["n_train"], "mrsr_passes": est.mrsr_.passes}
    rows = [("elm_footstep OP-ELM", f"{train_s:.2f}", f"{test_mse:.5f}", f"{figures['peak_rss_gib']:.2f}")]
    if cfg["peer"] and not args.no_peer:
        h_s, h_mse = run_hpelm(X, Y, Xt, Yt, cfg["n_sigmoid"], cfg["n_kernels"])
        figures.update(hpelm_train_s=h_s, hpelm_test_mse=h_mse, speedup_vs_hpelm=h_s / train_s)
        rows.append(("hpelm 1.0.10 ELM.train('LOO','OP')", f"{h_s:.2f}", f"{h_mse:.5f}", "-"))
    print(f"OP-ELM benchmark, preset {args.preset}: {cfg['n_train']} x 12 -> 2, "
          f"pool {est.pool_size_}, {est.n_kernels_} kernels, test set {cfg['n_test']}")
    print(format_table(rows, ("implementation", "train_s", "test_mse", "peak_rss_gib")))
    if "hpelm_train_s" in figures:
        ok = figures["speedup_vs_hpelm"] >= 5 and test_mse <= figures["hpelm_test_mse"]
        print(f"speed-up {figures['speedup_vs_hpelm']:.1f}x (target >= 5x), test MSE "
              f"{'no worse' if test_mse <= figures['hpelm_test_mse'] else 'WORSE'} than hpelm: "
              f"{'target met' if ok else 'TARGET MISSED'}")
    if args.preset == "paper":
        ok = train_s <= 240 and figures["peak_rss_gib"] <= 10
        print(f"target <= 240 s and <= 10 GiB: {'met' if ok else 'MISSED'}")
    write_json(args.json, figures)
    return 0
