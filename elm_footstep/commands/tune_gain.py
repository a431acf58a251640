"""Choose the gain a correction model's outputs are applied with (its card's ``correction_gain``) on push
cases of a tuning seed: every gain's copy of the model run as the policy node runs it (velocity trim; with
``--quiet-gate``, behind the gate from its base rule), on the same cases; the first gain stays unless others
fail fewer at McNemar p < 0.05, of those the fewest failures wins (:mod:`elm_footstep.trainer.gainsearch`). Writes OUT/model.slfn and OUT/model.xml (the chosen copy, its card
saying how it was chosen), OUT/gain_G.slfn for every gain, and prints the scan.
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from elm_footstep.trainer.gainsearch import DEFAULT_GAINS

    parser.add_argument("model", help="a model file of corrections (.slfn / .xml; card target base_correction or "
                                      "ip_correction), e.g. runs/tuned5/model.slfn")
    parser.add_argument("--out", required=True, help="folder for the candidates and the chosen model")
    parser.add_argument("--gains", type=float, nargs="+", default=list(DEFAULT_GAINS),
                        help=f"the gains to scan (default {' '.join(f'{g:g}' for g in DEFAULT_GAINS)})")
    parser.add_argument("--impulses", type=int, default=500, help="push cases each gain runs (default 500)")
    parser.add_argument("--seed", type=int, default=23,
                        help="seed of those cases (default 23: a tuning seed, not an evaluation seed)")
    parser.add_argument("--impulse-scale", type=float, default=None,
                        help="impulse scale of the cases (default: the model's robot's calibrated one, robot.yaml's "
                             "protocol; 3 on StarlETH)")
    parser.add_argument("--quiet-gate", type=float, nargs=2, default=None, metavar=("LOW_MPS", "HIGH_MPS"),
                        help="apply the gained corrections only where the robot is disturbed: the base rule alone "
                             "while the velocity error the IP rule feeds back is below LOW_MPS, the corrections "
                             "blended in up to HIGH_MPS (written to the card as quiet_rule and quiet_gate_mps; "
                             "undisturbed StarlETH trotting stays below 0.23 m/s). Default: the card's quiet rule and "
                             "gate as they are, if it names them")
    parser.add_argument("--quiet-rule", default=None, metavar="IP_STANCE_RULE",
                        help="with --quiet-gate: the rule the robot walks with while undisturbed, an ip-stance name "
                             "(written to the card as quiet_rule), e.g. ip-stance:0.14:0.01:-0.015:0.9:0.85, a "
                             "narrower stance than the base rule that walks inside the nominal bounds; default: the "
                             "card's base rule")
    parser.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    parser.add_argument("--json", help="write the scan and the choice to this JSON file")


def run(args: argparse.Namespace) -> int:
    import sys
    import time

    from elm_footstep.opelm import ModelFileError, load_model
    from elm_footstep.policies import shipped_policy_name
    from elm_footstep.policy import card_quiet_gate
    from elm_footstep.protocol import calibrated_impulse_scale, protocol_for
    from elm_footstep.report import format_table, write_json
    from elm_footstep.robot_option import RobotSpecError, robot_sim_config
    from elm_footstep.trainer.gainsearch import candidate, check_gains, scan, tuning_note, write_chosen

    def fail(message: str) -> int:
        print(f"elm-footstep tune-gain: {message}", file=sys.stderr)
        return 2

    if args.impulses < 1:
        return fail(f"--impulses must be >= 1, got {args.impulses}")
    try:
        model = load_model(args.model)
        new_gate = tuple(args.quiet_gate) if args.quiet_gate else None  # replaces the card's quiet rule and gate
        card_gate = card_quiet_gate(model.card)  # kept as they are without --quiet-gate
        gate = new_gate or (card_gate[0] if card_gate else None)
        gains = check_gains(args.gains)
        # a gate, quiet rule or card that does not read, before anything is written
        first = candidate(model, gains[0], new_gate, args.quiet_rule)
        quiet_rule = str(first.card["quiet_rule"]) if gate else None
        robot = str(model.card.get("robot", "starleth"))
        config = robot_sim_config(robot)
        scale = calibrated_impulse_scale(robot) if args.impulse_scale is None else args.impulse_scale
        protocol = protocol_for(robot, impulse_scale=scale)
    except (ModelFileError, RobotSpecError, ValueError) as exc:
        return fail(str(exc))
    t0 = time.perf_counter()

    def show(row: dict) -> None:
        print(f"gain {row['gain']:g}: {row['failures']} of {args.impulses} failed, cost of successes "
              f"{row['mean_cost_success']:.0f} | {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)

    try:
        result = scan(model, gains, args.out, args.impulses, args.seed, protocol, config=config, quiet_gate=new_gate,
                      workers=args.workers or None, progress=show, quiet_rule=args.quiet_rule)
    except ValueError as exc:
        return fail(str(exc))
    note = tuning_note(result.rows, args.impulses, args.seed, scale, gate, quiet_rule)
    command = (f"elm-footstep tune-gain {args.model} --out {args.out} --gains {' '.join(f'{g:g}' for g in gains)} "
               f"--impulses {args.impulses} --seed {args.seed} --impulse-scale {scale:g}"
               + (f" --quiet-gate {new_gate[0]:g} {new_gate[1]:g}" if new_gate else "")
               + (f" --quiet-rule {args.quiet_rule.strip()}" if args.quiet_rule else ""))
    written = write_chosen(result, args.out, note, command)
    first = result.rows[0]["gain"]
    header = ("gain", "failures", "failure rate", "cost of successes", "mean cost (all)", f"McNemar vs gain {first:g}")
    lines = [(f"{r['gain']:g}" + (" (chosen)" if r is result.chosen else ""), str(r["failures"]),
              f"{r['failure_rate']:.1%}", f"{r['mean_cost_success']:.0f}", f"{r['mean_cost_all']:.0f}",
              "—" if "mcnemar_p" not in r else
              f"{r['only_first_failed']} / {r['only_this_failed']} (p = {r['mcnemar_p']:.2g})") for r in result.rows]
    print(f"{args.model} on {args.impulses} pushes of seed {args.seed} (impulses x{scale:g}"
          + (f", behind the gate {gate[0]:g}-{gate[1]:g} m/s from {quiet_rule})" if gate else ")") + ":")
    print(format_table(lines, header))
    print(f"chosen: correction_gain {result.chosen['gain']:g}; wrote {', '.join(map(str, written))} "
          f"({time.perf_counter() - t0:.0f} s); the policy node runs it as {shipped_policy_name(written[0])}")
    figures = {"model": str(args.model), "seed": args.seed, "impulses": args.impulses, "impulse_scale": scale,
               "quiet_gate_low_mps": gate[0] if gate else None, "quiet_gate_high_mps": gate[1] if gate else None,
               "quiet_rule": quiet_rule,
               "chosen_gain": result.chosen["gain"], "wall_s": time.perf_counter() - t0}
    for r in result.rows:
        figures.update({f"gain_{r['gain']:g}_{k}": v for k, v in r.items() if k != "gain"})
    write_json(args.json, figures)
    return 0
