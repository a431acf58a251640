"""Search the base foothold rule over a population of push cases: CMA-ES over the ``ip-stance`` rule's
five numbers (stance offsets outward and forward for the fore and hind legs, the IP rule's forward and
lateral gains) on the mean eq. (9) cost of the cases, failures included; then, optionally, the start,
the best sample and CMA-ES's mean scored on cases of another seed. Prints the keys a trainer preset
takes (``base_outward_m``, ``base_forward_m``, ``base_gain``; :mod:`elm_footstep.trainer.basesearch`).
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--cases", type=int, default=128, help="push cases the rules are scored on (default 128)")
    parser.add_argument("--seed", type=int, default=21,
                        help="seed of those cases (default 21: a training seed, not an evaluation seed)")
    parser.add_argument("--generations", type=int, default=9, help="CMA-ES generations (default 9)")
    parser.add_argument("--popsize", type=int, default=8, help="rules per generation (default 8)")
    parser.add_argument("--sigma", type=float, default=0.5,
                        help="initial step in units of 4 cm (offsets) and 0.3 (gains) (default 0.5)")
    parser.add_argument("--cma-seed", type=int, default=1, help="CMA-ES's own seed (default 1)")
    parser.add_argument("--start", type=float, nargs=5, default=None,
                        metavar=("OUTWARD", "FORWARD_FORE", "FORWARD_HIND", "GAIN_X", "GAIN_Y"),
                        help="the rule CMA-ES starts from (default 0.12 0 0 1.1 1.1: StarlETH's scale)")
    parser.add_argument("--impulse-scale", type=float, default=None,
                        help="impulse scale of the cases (default: the robot's calibrated one, robot.yaml's protocol; "
                             "3 on StarlETH, docs/calibration.md)")
    from elm_footstep.robot_option import add_robot_argument

    add_robot_argument(parser)
    parser.add_argument("--validate-cases", type=int, default=0,
                        help="then score start, best and mean on this many cases of --validate-seed (default 0: no)")
    parser.add_argument("--validate-seed", type=int, default=22, help="seed of the validation cases (default 22)")
    parser.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    parser.add_argument("--json", help="write the search's history and result to this JSON file")


def run(args: argparse.Namespace) -> int:
    import sys
    import time

    from elm_footstep.report import format_table, write_json
    from elm_footstep.trainer.basesearch import PARAMETERS, preset_lines, search, validate

    from elm_footstep.robot_option import RobotSpecError, robot_sim_config
    from elm_footstep.protocol import calibrated_impulse_scale

    try:
        robot = robot_sim_config(args.robot).robot
        if args.impulse_scale is None:
            args.impulse_scale = calibrated_impulse_scale(robot)
    except RobotSpecError as exc:
        print(f"elm-footstep tune-base: --robot: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()

    def show(entry: dict) -> None:
        b, m = entry["best"], entry["mean"]
        print(f"generation {entry['generation']}/{args.generations}: best {b['mean_cost']:.0f} "
              f"({b['failure_rate']:.1%} fell) {b['spec']} | mean {m['mean_cost']:.0f} ({m['failure_rate']:.1%} fell) "
              f"{m['spec']} | {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)

    try:
        result = search(args.cases, args.seed, args.generations, popsize=args.popsize, impulse_scale=args.impulse_scale,
                        sigma=args.sigma, workers=args.workers, cma_seed=args.cma_seed, progress=show, robot=robot,
                        **({"start": tuple(args.start)} if args.start else {}))
    except ValueError as exc:
        print(f"elm-footstep tune-base: {exc}", file=sys.stderr)
        return 2
    header = ("rule", "policy", "mean cost (all cases)", "failures", "cost of successes")

    def table(scores: dict) -> str:
        return format_table([(name, r["spec"], f"{r['mean_cost']:.0f}", f"{r['failure_rate']:.1%}",
                              f"{r['mean_cost_success']:.0f}") for name, r in scores.items()], header)

    names = ("start", "best", "mean")
    figures = {"robot": robot, "cases": args.cases, "seed": args.seed, "generations": args.generations, "popsize": args.popsize,
               "impulse_scale": args.impulse_scale}
    print(f"{args.cases} cases of seed {args.seed} (impulses x{args.impulse_scale:g}), {args.generations} "
          f"generations of {args.popsize}:")
    print(table({name: result[name] for name in names}))
    for name in names:
        figures.update({f"{name}_{k}": v for k, v in result[name].items()})
    if args.validate_cases > 0:
        checked = validate([[result[name][k] for k in PARAMETERS] for name in names], args.validate_cases,
                           args.validate_seed, impulse_scale=args.impulse_scale, workers=args.workers, robot=robot)
        print(f"the same rules on {args.validate_cases} cases of seed {args.validate_seed}:")
        print(table(dict(zip(names, checked))))
        figures.update({"validation_cases": args.validate_cases, "validation_seed": args.validate_seed})
        for name, c in zip(names, checked):
            figures.update({f"validation_{name}_{k}": v for k, v in c.items() if k not in PARAMETERS})
    print("trainer preset keys (config/trainer.yaml) for CMA-ES's mean:")
    print(preset_lines([result["mean"][k] for k in PARAMETERS]))
    figures["wall_s"] = time.perf_counter() - t0
    write_json(args.json, figures)
    return 0
