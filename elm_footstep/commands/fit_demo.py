"""Fit an OP-ELM on the built-in smooth 12 → 2 problem, write the model files, reload and check them.

A small, complete job of the library: pool → MRSR → least squares → XML and binary model →
reload → identical predictions. Writes DIR/model.xml, DIR/model.slfn and DIR/summary.json.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="out/fit-demo", help="output folder (default: out/fit-demo)")
    parser.add_argument("--kernels", type=int, default=300, help="kernels MRSR keeps")
    parser.add_argument("--pool", type=int, default=2000, help="sigmoid kernels in the random pool")
    parser.add_argument("--samples", type=int, default=10_000, help="training samples")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", metavar="PATH", help="also write the summary here")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..bench.problems import smooth_problem
    from ..opelm import OPELM, load_model, save_model
    from ..report import format_table, write_json

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"[fit-demo] built-in problem: {args.samples} x 12 -> 2 (smooth targets, noise 0.05), seed {args.seed}")
    X, Y, Xt, Yt = smooth_problem(args.samples, 5000, seed=args.seed)
    t0 = time.perf_counter()
    est = OPELM(n_kernels=args.kernels, n_sigmoid=args.pool, linear=True, random_state=args.seed,
                input_names=[f"x{i}" for i in range(12)], output_names=["y1", "y2"]).fit(X, Y)
    fit_s = time.perf_counter() - t0
    model = est.model_
    model.card["command"] = (f"elm-footstep fit-demo --kernels {args.kernels} --pool {args.pool} "
                             f"--samples {args.samples} --seed {args.seed}")
    pred = model.predict(Xt)
    mse = float(np.mean((pred - Yt) ** 2))
    linear = OPELM(n_kernels=12, n_sigmoid=0, linear=True).fit(X, Y)
    mse_linear = float(np.mean((linear.predict(Xt) - Yt) ** 2))
    xml_path = save_model(model, out / "model.xml")
    bin_path = save_model(model, out / "model.slfn")
    same_bin = bool(np.array_equal(load_model(bin_path).predict(Xt), pred))
    xml_err = float(np.max(np.abs(load_model(xml_path).predict(Xt) - pred) / np.maximum(np.abs(pred), 1e-12)))
    summary = {
        "train_samples": args.samples, "pool": est.pool_size_, "kernels": est.n_kernels_, "fit_s": fit_s,
        "test_mse": mse, "test_mse_linear_baseline": mse_linear, "target_variance": float(np.mean(np.var(Yt, 0))),
        "numbers_stored": model.n_numbers, "model_bytes_xml": xml_path.stat().st_size,
        "model_bytes_binary": bin_path.stat().st_size, "binary_round_trip_identical": same_bin,
        "xml_round_trip_max_rel_err": xml_err,
    }
    print(format_table([
        ("OP-ELM", str(est.n_kernels_), f"{mse:.4f}", f"{fit_s:.2f}"),
        ("linear least squares (baseline)", "12", f"{mse_linear:.4f}", "-"),
    ], ("model", "kernels", "test MSE", "fit s")))
    print(f"[fit-demo] target variance {summary['target_variance']:.3f}; model {model.n_numbers} numbers, "
          f"XML {summary['model_bytes_xml']:,} B, binary {summary['model_bytes_binary']:,} B")
    print(f"[fit-demo] reload: binary identical = {same_bin}, XML max relative error = {xml_err:.1e}")
    write_json(out / "summary.json", summary)
    write_json(args.json, summary)
    print(f"[fit-demo] wrote {out}/model.xml, {out}/model.slfn, {out}/summary.json")
    return 0 if same_bin and xml_err <= 1e-6 else 1
