"""SLFN evaluation benchmark: one query as the policy node makes it, batched throughput, file sizes.

The model is a real OP-ELM fit (1,000 kernels, 12 inputs, 2 outputs) of the built-in problem.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", metavar="PATH", help="write the figures as one flat JSON object")
    parser.add_argument("--kernels", type=int, default=1000)
    parser.add_argument("--queries", type=int, default=20_000, help="single queries timed")
    parser.add_argument("--batch", type=int, default=200_000, help="batch size for the throughput figure")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..opelm import OPELM, load_model, save_model
    from ..report import format_table, write_json
    from .problems import smooth_problem

    X, Y, Xt, _ = smooth_problem(max(5000, 4 * args.kernels), 10, seed=args.seed)
    est = OPELM(n_kernels=args.kernels, n_sigmoid=max(2000, 2 * args.kernels), linear=False,
                random_state=args.seed).fit(X, Y)
    with tempfile.TemporaryDirectory() as tmp:
        xml_bytes = save_model(est.model_, Path(tmp) / "m.xml").stat().st_size
        bin_bytes = save_model(est.model_, Path(tmp) / "m.slfn").stat().st_size
        model = load_model(Path(tmp) / "m.slfn")

    from ..opelm.slfn import single_thread_blas

    single_thread_blas()  # one core, as the policy node runs it (and the paper's one i7 core)
    rng = np.random.default_rng(args.seed)
    states = rng.uniform(-2, 2, (args.queries, 12))
    for x in states[:500]:  # warm up
        model.predict_one(x)
    times = np.empty(args.queries)
    clock = time.perf_counter_ns
    for i, x in enumerate(states):
        t0 = clock()
        model.predict_one(x)
        times[i] = clock() - t0
    single_us = float(np.median(times)) / 1000.0
    # the floor on this machine: the two operations no SLFN evaluation can avoid (one 13 x k product
    # and k tanh, as the single-query path computes them), timed the same way
    WbT = np.ones((13, model.kernels.n_sigmoid), dtype=np.float32)
    xb = np.ones(13, dtype=np.float32)
    floor = np.empty(2000)
    for i in range(floor.size):
        t0 = clock()
        np.tanh(xb @ WbT)
        floor[i] = clock() - t0
    floor_us = float(np.median(floor)) / 1000.0
    p99_us = float(np.percentile(times, 99)) / 1000.0

    batch = rng.uniform(-2, 2, (args.batch, 12)).astype(np.float32)
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        model.predict(batch)
        best = min(best, time.perf_counter() - t0)
    qps = args.batch / best
    # the ceiling on this CPU: numpy's float32 tanh alone over the same number of kernel values
    vals = np.random.default_rng(1).uniform(-3, 3, 1_000_000).astype(np.float32)
    t0 = time.perf_counter()
    np.tanh(vals, out=vals)
    tanh_per_s = 1e6 / (time.perf_counter() - t0)
    tanh_ceiling_qps = tanh_per_s / model.kernels.n_sigmoid
    vals = np.random.default_rng(1).uniform(-3, 3, 1_000_000).astype(np.float32)
    t0 = time.perf_counter()
    np.exp(vals, out=vals)  # the batched path computes tanh through exp (see SLFN)
    exp_ceiling_qps = 1e6 / (time.perf_counter() - t0) / model.kernels.n_sigmoid

    figures = {"single_query_us_median": single_us, "single_query_us_p99": p99_us,
               "batch_queries_per_s": qps, "model_bytes_binary": bin_bytes, "model_bytes_xml": xml_bytes,
               "kernels": model.n_kernels, "numpy_tanh_values_per_s": tanh_per_s, "single_query_floor_us": floor_us,
               "tanh_ceiling_queries_per_s": tanh_ceiling_qps, "exp_ceiling_queries_per_s": exp_ceiling_qps}
    print(f"SLFN evaluation, {model.n_kernels} kernels, 12 -> 2, dtype {model.dtype}")
    print(format_table([
        ("single query, median (us)", f"{single_us:.2f}", "<= 15 (paper: 68 on an i7 core)"),
        ("single query, p99 (us)", f"{p99_us:.2f}", "-"),
        ("  floor: one 13 x k product + k tanh", f"{floor_us:.2f}", "(numpy on this CPU)"),
        ("batched queries per s", f"{qps:,.0f}", ">= 500,000"),
        ("  ceiling: numpy float32 tanh alone", f"{tanh_ceiling_qps:,.0f}", f"({tanh_per_s / 1e9:.2f}e9 tanh/s on this CPU)"),
        ("  ceiling: numpy float32 exp alone", f"{exp_ceiling_qps:,.0f}", "(the batched path's tanh is exp-based)"),
        ("binary model (bytes)", f"{bin_bytes:,}", "<= 131,072"),
        ("XML model (bytes)", f"{xml_bytes:,}", "<= 614,400 (paper: < 600 kB)"),
    ], ("figure", "value", "target")))
    write_json(args.json, figures)
    return 0
