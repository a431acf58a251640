"""Reproduce the paper's simple-task demonstration (Section III): Table I and Fig. 1.

Solves the time-optimal BVP of eq. (7) for the data set, fits an OP-ELM policy within the storage
budget, solves the n = 85 MDP by value iteration, runs all three controllers in closed loop and writes
DIR/table1.md, DIR/fig1.png, DIR/details.json, DIR/policy.xml and the flat JSON of Table I's figures.
"""
from __future__ import annotations

import argparse
import logging

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=("tiny", "full"), default="full",
                        help="full: the paper's sizes (≤ 10 min on 2 cores); tiny: the test's (< 1 min)")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory for table1.md, fig1.png, ...")
    parser.add_argument("--json", metavar="PATH", default=None, help="write Table I's figures as flat JSON here")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes for the BVP solves (default: all cores); results do not depend on it")


def run(args: argparse.Namespace) -> int:
    from elm_footstep.report import write_json
    from elm_footstep.timeopt.experiment import PRESETS, run_experiment

    result = run_experiment(PRESETS[args.preset], seed=args.seed, workers=args.workers, out_dir=args.out)
    write_json(args.json, result["figures"])
    with open(f"{args.out}/table1.md", encoding="utf-8") as fh:
        print(fh.read())  # the command's report on stdout (the library itself only logs)
    return 0
