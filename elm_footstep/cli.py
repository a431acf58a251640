"""The `elm-footstep` command line: one entry point, one subcommand per job.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and ``run(args) -> int``;
this file only maps names to modules, so ``elm-footstep --help`` stays fast (heavy imports happen
inside ``run``). Benchmarks are grouped under ``elm-footstep bench NAME`` the same way.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from typing import Sequence

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("elm_footstep.commands.demo", "the main job: sim bridge + policy nodes, scripted drive, pushes, ball, bag, video, plots"),
    "fit-demo": ("elm_footstep.commands.fit_demo", "fit an OP-ELM on a built-in problem and print the table"),
    "table1": ("elm_footstep.commands.table1", "the simple task of Section III: time-optimal BVP, OP-ELM vs MDP, Table I, Fig. 1"),
    "evaluate": ("elm_footstep.commands.evaluate", "the paper's impulse protocol: failure rate, cost, Fig. 5"),
    "judge": ("elm_footstep.commands.judge", "a learned policy against the IP rule, the best rule and its null model (McNemar), and on undisturbed walking: one verdict"),
    "render": ("elm_footstep.commands.render", "render a disturbed rollout (push + ball) to MP4, PNG and plots"),
    "tune-base": ("elm_footstep.commands.tune_base", "search the base foothold rule (stance offsets, IP gains) over a population of pushes"),
    "tune-gain": ("elm_footstep.commands.tune_gain", "choose the gain of a correction model's outputs (its card's correction_gain) on pushes of a tuning seed"),
    "train": ("elm_footstep.commands.train", "offline trainer: disturbed trajectory optimisations -> bags -> OP-ELM foothold model"),
    "figures": ("elm_footstep.commands.figures", "the paper's Fig. 3 (training data, IP rule, learned map) and Fig. 2 (one push) for a campaign"),
}

# bench name -> (module, one-line help)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "opelm": ("elm_footstep.bench.opelm_bench", "OP-ELM training time and accuracy against hpelm"),
    "eval": ("elm_footstep.bench.eval_bench", "SLFN evaluation latency, throughput and model file sizes"),
    "trot": ("elm_footstep.bench.trot_bench", "undisturbed trotting of the simulated StarlETH: falls, tracking"),
    "latency": ("elm_footstep.bench.latency_bench", "state -> foothold round trip over DDS between the sim bridge and policy nodes"),
    "sim": ("elm_footstep.bench.sim_bench", "real-time factor of simulation + controller on one core"),
    "train": ("elm_footstep.bench.train_bench", "trainer throughput: rollouts/s/core, case optimisation time, fit time, paper estimate"),
    "optimise": ("elm_footstep.bench.optimise_bench", "optimisation quality: cost reduction, rescues, repeatability across optimiser seeds, neighbour consistency"),
    "faults": ("elm_footstep.bench.faults_bench", "faults injected into the nodes, fuzzed inputs and load: what survived"),
}


def _add_group(subparsers: argparse._SubParsersAction, table: dict[str, tuple[str, str]]) -> None:
    for name, (module_name, help_text) in table.items():
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:  # noqa: BLE001 - one broken command must not take the others down
            parser = subparsers.add_parser(name, help=f"{help_text} (UNAVAILABLE: {exc})")
            parser.set_defaults(_run=_unavailable(name, module_name, exc))
            continue
        parser = subparsers.add_parser(name, help=help_text, description=(module.__doc__ or help_text).strip())
        module.add_arguments(parser)
        parser.set_defaults(_run=module.run)


def _unavailable(name: str, module_name: str, exc: Exception):
    def run(_args: argparse.Namespace) -> int:
        print(f"elm-footstep {name}: unavailable, {module_name} failed to import: {exc!r}", file=sys.stderr)
        return 1
    return run


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="elm-footstep",
        description="Learned foothold control for the StarlETH quadruped (OP-ELM, after Hwangbo et al.).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at DEBUG level")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    _add_group(sub, COMMANDS)
    bench = sub.add_parser("bench", help="benchmarks; each prints its figures and writes --json PATH")
    bench_sub = bench.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    bench_sub.required = True
    _add_group(bench_sub, BENCHMARKS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    from sim_bridge.share import ShareFileNotFound

    try:
        return int(args._run(args) or 0)
    except ShareFileNotFound as exc:  # any command: one line, no traceback
        print(f"elm-footstep: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
