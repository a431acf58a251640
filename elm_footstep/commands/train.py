"""Offline training: disturbed trajectory optimisations recorded as bags, then an OP-ELM foothold model.

Runs (or resumes: a killed campaign restarts where it stopped) the preset's campaign in --out,
builds the dataset from its bags and writes --out/model.xml and model.slfn, and summary.json.
"""
from __future__ import annotations

import argparse
import shlex
import sys
import time
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="tiny", help="campaign preset of config/trainer.yaml, e.g. tiny (tests), small, "
                        "medium_tuned, medium_tuned_dagger and medium_tuned_dagger2 (the shipped model's two rounds "
                        "around it), go1 (Go1's shipped model), medium_robust, paper, paper_tuned; "
                        "an unknown name is answered with the file's list")
    parser.add_argument("--out", required=True, help="campaign directory (created; an existing one is resumed)")
    parser.add_argument("--workers", type=int, default=0, help="local worker processes (default: all cores)")
    parser.add_argument("--scheduler", default="", help="Dask scheduler address tls://HOST:PORT (with the three --tls "
                        "options) or tcp://HOST:PORT (unencrypted, unauthenticated: tasks travel pickled, trusted "
                        "networks only); default: local pool")
    parser.add_argument("--tls-ca-file", default="", help="CA certificate (PEM) that signed the scheduler's and workers' "
                        "certificates (tls:// scheduler)")
    parser.add_argument("--tls-cert", default="", help="this client's certificate (PEM), signed by that CA")
    parser.add_argument("--tls-key", default="", help="this client's private key (PEM; omit if --tls-cert holds it)")
    parser.add_argument("--seed", type=int, default=1, help="campaign seed (evaluation uses 0 by default)")
    parser.add_argument("--config", default=None, help="presets file (default: config/trainer.yaml)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--with-bags", action="append", default=[], metavar="CAMPAIGN_DIR",
                        help="also fit on the bags of this earlier campaign (repeatable), e.g. the IP-rule "
                             "campaign that a campaign around its model (base_model) refines")


class ProgressBar:
    """A plain-text progress bar on stderr, one line per finished case."""

    def __init__(self, stream: Any = sys.stderr, width: int = 30) -> None:
        self.stream, self.width = stream, width

    def __call__(self, info: dict[str, Any]) -> None:
        done, total = info["done"], info["total"]
        r = info["result"]
        filled = int(self.width * done / max(total, 1))
        elapsed = info["elapsed_s"]
        rate = info["solved_now"] / elapsed if elapsed > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        self.stream.write(f"[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} cases, wave "
                          f"{info['wave']}/{info['waves']}, case {r.index:5d} |I|={abs(complex(r.ix_kgmps, r.iy_kgmps)):5.1f} "
                          f"cost {r.ip_cost:8.1f} -> {r.cost:8.1f} ({r.evaluations} rollouts{', warm' if r.warm else ''}), "
                          f"{elapsed:6.0f} s elapsed, eta {eta:6.0f} s\n")
        self.stream.flush()


def run(args: argparse.Namespace) -> int:
    from elm_footstep.policies import shipped_policy_name
    from elm_footstep.trainer import load_preset, train
    from elm_footstep.trainer.campaign import SchedulerTLS, scheduler_security

    try:
        preset = load_preset(args.preset, args.config)
    except (ValueError, FileNotFoundError) as exc:
        print(f"elm-footstep train: {exc}", file=sys.stderr)
        return 2
    if args.workers < 0:
        print("elm-footstep train: --workers must be >= 0", file=sys.stderr)
        return 2
    tls = SchedulerTLS(args.tls_ca_file, args.tls_cert, args.tls_key)
    try:
        scheduler_security(args.scheduler, tls)  # before any work: a tls:// address without certificates
    except ValueError as exc:
        print(f"elm-footstep train: {exc}", file=sys.stderr)
        return 2
    argv = sys.argv[1:]
    rest = argv[argv.index("train") + 1:] if "train" in argv else []
    command = "elm-footstep train " + " ".join(shlex.quote(a) for a in rest) if rest else \
        f"elm-footstep train --preset {args.preset} --out {shlex.quote(str(args.out))} --seed {args.seed}"
    t0 = time.perf_counter()
    try:
        s = train(preset, args.out, seed=args.seed, workers=args.workers, scheduler=args.scheduler, command=command,
                  progress=None if args.no_progress else ProgressBar(), extra_campaigns=args.with_bags,
                  tls=tls)
    except (ValueError, FileNotFoundError) as exc:
        print(f"elm-footstep train: {exc}", file=sys.stderr)
        return 2
    lines = [
        f"campaign  {s['campaign_cases']:.0f} cases ({s['campaign_solved_now']:.0f} solved now, "
        f"{s['campaign_resumed']:.0f} resumed) in {s['campaign_wall_s']:.1f} s; {s['campaign_rollouts']:.0f} rollouts, "
        f"{s['campaign_rollouts_per_s_per_core']:.2f} rollouts/s/core",
        f"          mean cost IP {s['campaign_ip_cost_mean']:.1f} -> optimised {s['campaign_optimised_cost_mean']:.1f}; "
        f"failures IP {s['campaign_ip_failures']:.0f} -> {s['campaign_optimised_failures']:.0f}",
        f"          rollouts per case median cold {s['campaign_evaluations_median_cold']:.0f}, warm "
        f"{s['campaign_evaluations_median_warm']:.0f} (to 95 % of the gain: {s['campaign_evals_to_95_median_cold']:.0f} / "
        f"{s['campaign_evals_to_95_median_warm']:.0f})",
        f"dataset   {s['dataset_train_tuples']:.0f} training tuples (of {s['dataset_raw_train_tuples']:.0f}, "
        f"threshold {s['dataset_sparsify_threshold']:.3g}) from {s['dataset_train_bags']:.0f} bags, "
        f"{s['dataset_test_tuples']:.0f} test tuples from {s['dataset_test_bags']:.0f} held-out bags, "
        f"{s['dataset_skipped_bags']:.0f} bags skipped, {s['dataset_damaged_bags']:.0f} damaged (used up to the damage)",
        f"model     {s['model_kernels']} kernels, test error {s['test_rmse_mm']:.2f} mm RMS "
        f"({s['test_mean_error_mm']:.2f} mm mean), fit {s['fit_s']:.1f} s -> {s['model_xml']} (+ .slfn)",
    ]
    if "eval_cases" in s:
        lines.append(f"evaluate  {s['eval_cases']:.0f} cases: failure rate IP {s['eval_ip_failure_rate']:.2f}, learned "
                     f"{s['eval_learned_failure_rate']:.2f}; mean cost of successes IP "
                     f"{s['eval_ip_mean_cost_success']:.1f}, learned {s['eval_learned_mean_cost_success']:.1f}")
    lines.append(f"total     {time.perf_counter() - t0:.1f} s; summary in {args.out}/summary.json")
    lines.append(f"judge it  elm-footstep judge --policy {shipped_policy_name(s['model_binary'])} --seed SEED"
                 " (as the policy node runs it; an evaluation seed: one no choice was made on)")
    print("\n".join(lines))
    return 0
