"""Run the paper's impulse protocol on a foothold policy: failure rate (95 % Wilson CI), mean cost of
the successful runs, the case-by-case CSV and the paper's Fig. 5 (I_x vs I_y, failed vs survived).

Same ``--seed`` -> the same cases, so two policies can be compared case by case; ``--baseline ip``
does that in one run (:func:`elm_footstep.evaluation.compare`: ratios, two-proportion z-test,
McNemar's exact test on the paired cases, Fig. 5 side by side in ``fig5_compare.png``).
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from elm_footstep.policies import help_text
    from elm_footstep.protocol import ProtocolParameters

    d = ProtocolParameters()  # the protocol's defaults are the command's
    parser.add_argument("--policy", default="ip", help=help_text())
    parser.add_argument("--baseline", default=None,
                        help="also run this policy (e.g. 'ip') on the same cases and compare: failure-rate and "
                             "cost ratios, two-proportion and McNemar tests, Fig. 5 side by side; a cases.csv of an "
                             "earlier run with the same seed and protocol is reused instead of re-running")
    parser.add_argument("--impulses", type=int, default=1000, help="number of impulse cases (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the case sampler (default 0)")
    parser.add_argument("--json", help="write the summary figures to this JSON file")
    parser.add_argument("--out", default="out/evaluate", help="directory for fig5.png and cases.csv")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    for flag, name, unit, what in (("--vx-range", "vx_range_mps", "m/s", "command v_x"),
                                   ("--wz-range", "wz_range_radps", "rad/s", "command omega_z"),
                                   ("--ix-range", "ix_range_nsec", "kg m/s", "impulse I_x"),
                                   ("--iy-range", "iy_range_nsec", "kg m/s", "impulse I_y")):
        low, high = getattr(d, name)
        parser.add_argument(flag, type=float, nargs=2, default=(low, high), metavar=("LOW", "HIGH"),
                            help=f"{what} range, {unit} (default {low:g} {high:g})")
    parser.add_argument("--impulse-scale", type=float, default=d.impulse_scale,
                        help=f"multiply both impulse ranges (default {d.impulse_scale:g}: the paper's protocol; 3 is "
                             "the calibration for this model, docs/calibration.md)")
    parser.add_argument("--impulse-duration", type=float, default=d.impulse_duration_s,
                        help=f"force window of an impulse, s (default {d.impulse_duration_s:g})")
    parser.add_argument("--duration", type=float, default=d.duration_s,
                        help=f"trotting after the impulse, s (default {d.duration_s:g})")
    parser.add_argument("--physics", choices=("nominal", "perturbed"), default="nominal",
                        help="physics set-up: nominal, or perturbed (step 1.25 ms, friction 0.65, softer "
                             "contacts, +10 %% torso mass unknown to the controller)")


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from elm_footstep.evaluation import (compare, evaluate, plot_fig5, plot_fig5_pair, read_cases_csv, summarise,
                                         write_cases_csv)
    from elm_footstep.policies import make_policy
    from elm_footstep.protocol import ProtocolParameters
    from elm_footstep.report import format_table, write_json
    from sim_bridge import IMPULSE_METHOD

    try:
        protocol = ProtocolParameters(vx_range_mps=tuple(args.vx_range), wz_range_radps=tuple(args.wz_range),
                                      ix_range_nsec=tuple(args.ix_range), iy_range_nsec=tuple(args.iy_range),
                                      impulse_duration_s=args.impulse_duration, impulse_scale=args.impulse_scale,
                                      duration_s=args.duration)
    except ValueError as exc:
        raise SystemExit(f"evaluate: {exc}") from None

    for flag, spec in (("--policy", args.policy), ("--baseline", args.baseline)):
        if spec and not (flag == "--baseline" and spec.endswith(".csv")):
            try:
                make_policy(spec)  # both policies checked before the long runs
            except ValueError as exc:  # ModelFileError included
                raise SystemExit(f"evaluate: {flag}: {exc}") from None
    reused = None
    if args.baseline and args.baseline.endswith(".csv"):  # checked before the long run
        try:
            reused = read_cases_csv(args.baseline)
        except (OSError, ValueError, KeyError) as exc:
            raise SystemExit(f"evaluate: --baseline {args.baseline}: {exc}") from None
        if len(reused) != args.impulses:
            raise SystemExit(f"evaluate: --baseline {args.baseline} holds {len(reused)} cases, this run has "
                             f"{args.impulses}: compare runs of the same seed, protocol and count")
    t0 = time.perf_counter()
    result = evaluate(args.policy, args.impulses, args.seed, protocol, physics=args.physics, workers=args.workers)
    out = Path(args.out)
    write_cases_csv(result.rows, out / "cases.csv")
    f = result.figures
    label = f"{Path(args.policy).name} ({args.physics}, impulses x{args.impulse_scale:g})"
    plot_fig5(result.rows, out / "fig5.png",
              title=f"{label}: failure rate {100 * f['failure_rate']:.1f} % of {f['n']} impulses")
    figures = {"policy": args.policy, "seed": args.seed, "physics": args.physics, **f,
               "impulse_method": IMPULSE_METHOD, **protocol.figures()}
    written = [out / "fig5.png", out / "cases.csv"]
    if args.baseline:
        if reused is not None:
            base_rows, b = reused, summarise(reused)
        else:
            base = evaluate(args.baseline, args.impulses, args.seed, protocol, physics=args.physics,
                            workers=args.workers)
            base_rows, b = base.rows, base.figures
        write_cases_csv(base_rows, out / "baseline_cases.csv")
        bname = base_rows[0].get("policy", args.baseline)
        blabel = f"{Path(bname).name} ({args.physics}, impulses x{args.impulse_scale:g})"
        plot_fig5_pair(result.rows, base_rows, out / "fig5_compare.png",
                       (f"{blabel}: {100 * b['failure_rate']:.1f} % failed",
                        f"{label}: {100 * f['failure_rate']:.1f} % failed"))
        figures["baseline"] = args.baseline
        figures.update({f"baseline_{k}": v for k, v in b.items()})
        try:
            figures.update(compare(result.rows, base_rows))
        except ValueError as exc:
            raise SystemExit(f"evaluate: --baseline {args.baseline}: {exc}") from None
        written += [out / "fig5_compare.png", out / "baseline_cases.csv"]
    wall = time.perf_counter() - t0
    figures["wall_s"] = wall
    protocol_keys = set(protocol.figures())
    rows = [(k, f"{v:.4g}" if isinstance(v, float) else str(v)) for k, v in figures.items()
            if k not in protocol_keys]
    print(format_table(rows, ("figure", "value")))
    print(f"wrote {', '.join(map(str, written))} ({wall:.0f} s)")
    write_json(args.json, figures)
    return 0
