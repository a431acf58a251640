"""Run the paper's impulse protocol on a foothold policy: failure rate (95 % Wilson CI), mean cost of
the successful runs, the case-by-case CSV and the paper's Fig. 5 (I_x vs I_y, failed vs survived).

Same ``--seed`` -> the same cases, so two policies can be compared case by case; ``--baseline ip``
does that in one run (:func:`elm_footstep.evaluation.compare`: ratios, two-proportion z-test,
McNemar's exact test on the paired cases, Fig. 5 side by side in ``fig5_compare.png``; keys
``baseline_<figure>`` and the comparison's keys unprefixed). ``--baselines A,B,...`` runs any number of
policies on the same cases (:func:`elm_footstep.evaluation.compare_baselines`: the k-th one's keys are
``baseline<k>_<figure>``, its name in ``baseline<k>_policy``; ``fig5_baseline<k>.png``,
``baseline<k>_cases.csv``). ``--directions all`` rotates every impulse to a random direction;
``--disturbance ball`` throws the 4 kg ball instead (:mod:`elm_footstep.protocol`). A ``null:...``
policy's correction pool is built (or read from its cache) before the runs and its size figures written
as ``null_pool_*`` (``baseline<k>_null_pool_*`` for a baseline).
"""
from __future__ import annotations

import argparse
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from elm_footstep.policies import help_text
    from elm_footstep.protocol import DIRECTIONS, DISTURBANCES, ProtocolParameters

    from elm_footstep.robot_option import add_robot_argument

    d = ProtocolParameters()  # the protocol's defaults (StarlETH's; another robot's: its robot.yaml's)
    parser.add_argument("--policy", default="ip", help=help_text())
    parser.add_argument("--baseline", default=None,
                        help="also run this policy (e.g. 'ip') on the same cases and compare: failure-rate and "
                             "cost ratios, two-proportion and McNemar tests, Fig. 5 side by side; a cases.csv of an "
                             "earlier run with the same seed and protocol is reused instead of re-running")
    parser.add_argument("--baselines", default=None, metavar="A,B,...",
                        help="also run these policies (comma-separated names, or cases.csv files of earlier runs of "
                             "the same seed and protocol) on the same cases and compare each with --policy: keys "
                             "baseline1_..., baseline2_... (baseline<k>_policy names it), fig5_baseline<k>.png")
    parser.add_argument("--impulses", type=int, default=1000, help="number of impulse cases (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the case sampler (default 0)")
    parser.add_argument("--json", help="write the summary figures to this JSON file")
    parser.add_argument("--out", default="out/evaluate", help="directory for fig5.png and cases.csv")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    for flag, name, unit, what in (("--vx-range", "vx_range_mps", "m/s", "command v_x"),
                                   ("--wz-range", "wz_range_radps", "rad/s", "command omega_z"),
                                   ("--ix-range", "ix_range_kgmps", "kg m/s", "impulse I_x"),
                                   ("--iy-range", "iy_range_kgmps", "kg m/s", "impulse I_y")):
        low, high = getattr(d, name)
        parser.add_argument(flag, type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                            help=f"{what} range, {unit} (default: the robot's protocol; StarlETH's {low:g} {high:g})")
    parser.add_argument("--impulse-scale", type=float, default=None,
                        help=f"multiply both impulse ranges (default: the robot's; StarlETH's {d.impulse_scale:g}, the "
                             "paper's protocol; 3 is the calibration for StarlETH's model, docs/calibration.md)")
    parser.add_argument("--impulse-duration", type=float, default=d.impulse_duration_s,
                        help=f"force window of an impulse, s (default {d.impulse_duration_s:g})")
    parser.add_argument("--duration", type=float, default=d.duration_s,
                        help=f"trotting after the impulse, s (default {d.duration_s:g})")
    parser.add_argument("--directions", choices=DIRECTIONS, default=None,
                        help="half: the paper's impulse directions (I_y >= 0; a ball only from the right); all: each "
                             "impulse's magnitude in a uniformly random horizontal direction (default: half for "
                             "pushes, all for the ball)")
    parser.add_argument("--disturbance", choices=DISTURBANCES, default=d.disturbance,
                        help="push: the impulse protocol; ball: the MJCF's 4 kg ball (its mass is fixed by the MJCF) "
                             "thrown at the torso at a random gait phase after the warm-up, the command drawn as for "
                             f"a push (default {d.disturbance})")
    low, high = d.ball_speed_range_mps
    parser.add_argument("--ball-speed", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help=f"with --disturbance ball: the ball's speed range, m/s (default: the robot's protocol; "
                             f"StarlETH's {low:g} {high:g})")
    add_robot_argument(parser)
    parser.add_argument("--physics", default="nominal",
                        help="physics set-up: nominal, perturbed (step 1.25 ms, friction 0.65, softer "
                             "contacts, +10 %% torso mass unknown to the controller), or one written out: KEY=VALUE,... "
                             "with keys timestep (s), friction (the feet's), contact_timeconst (s, the feet's contacts: "
                             "larger is softer), torso_mass (x nominal, unknown to the controller), after nominal or "
                             "perturbed if given first, e.g. perturbed,friction=0.4 (default nominal)")


def _check(flag: str, spec: str, impulses: int) -> tuple[Any, list[dict[str, Any]] | None]:
    """(the policy, None) for a policy name, (None, its rows) for a cases.csv of an earlier run; SystemExit
    saying what is wrong, before any long run."""
    from elm_footstep.evaluation import read_cases_csv
    from elm_footstep.policies import make_policy

    if flag != "--policy" and spec.endswith(".csv"):
        try:
            reused = read_cases_csv(spec)
        except (OSError, ValueError, KeyError) as exc:
            raise SystemExit(f"evaluate: {flag} {spec}: {exc}") from None
        if len(reused) != impulses:
            raise SystemExit(f"evaluate: {flag} {spec} holds {len(reused)} cases, this run has {impulses}: "
                             f"compare runs of the same seed, protocol and count")
        return None, reused
    try:
        return make_policy(spec), None
    except ValueError as exc:  # ModelFileError included
        raise SystemExit(f"evaluate: {flag}: {exc}") from None


def _short_name(spec: str) -> str:
    """A policy name for a figure title: every file path in it (a model, a cases.csv) by its file name."""
    from pathlib import Path

    return ":".join(Path(part).name if "/" in part else part for part in spec.split(":"))


def _null_pool_figures(policy: Any) -> dict[str, Any]:
    """A null model's pool size figures (``null_pool_*``), built here once before the workers need it."""
    from elm_footstep.null_model import NullModelPolicy

    if not isinstance(policy, NullModelPolicy):
        return {}
    return {f"null_pool_{k}": v for k, v in policy.pool_statistics().items()}


def run(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from elm_footstep.evaluation import (baseline_key, compare, compare_baselines, evaluate, plot_fig5,
                                         plot_fig5_pair, summarise, write_cases_csv)
    from elm_footstep.protocol import protocol_for
    from elm_footstep.report import format_table, write_json
    from elm_footstep.robot_option import robot_sim_config
    from sim_bridge import IMPULSE_METHOD, PhysicsVariant

    directions = args.directions or ("all" if args.disturbance == "ball" else "half")
    try:
        config = robot_sim_config(args.robot)
        config.physics = PhysicsVariant.named(args.physics)
        config.physics.check_timestep(config.controller.control_period_s)
        given = {name: tuple(value) if isinstance(value, list) else value for name, value in (
            ("vx_range_mps", args.vx_range), ("wz_range_radps", args.wz_range), ("ix_range_kgmps", args.ix_range),
            ("iy_range_kgmps", args.iy_range), ("impulse_scale", args.impulse_scale),
            ("ball_speed_range_mps", args.ball_speed)) if value is not None}
        if args.ball_speed is not None and args.disturbance != "ball":
            raise ValueError("--ball-speed is for --disturbance ball")
        protocol = protocol_for(args.robot, impulse_duration_s=args.impulse_duration, duration_s=args.duration,
                                directions=directions, disturbance=args.disturbance, **given)
    except ValueError as exc:  # RobotSpecError included
        raise SystemExit(f"evaluate: {exc}") from None

    listed = [b.strip() for b in args.baselines.split(",")] if args.baselines else []
    if any(not b for b in listed):
        raise SystemExit(f"evaluate: --baselines: an empty name in {args.baselines!r}")
    # every policy checked before the long runs
    policy, _ = _check("--policy", args.policy, args.impulses)
    reused = _check("--baseline", args.baseline, args.impulses)[1] if args.baseline else None
    checked = [_check("--baselines", b, args.impulses) for b in listed]
    null_figures = _null_pool_figures(policy)
    t0 = time.perf_counter()
    result = evaluate(args.policy, args.impulses, args.seed, protocol, config=config, workers=args.workers)
    out = Path(args.out)
    write_cases_csv(result.rows, out / "cases.csv")
    f = result.figures
    what = "balls" if args.disturbance == "ball" else "impulses"
    setup = f"{args.physics}, {what} x{protocol.impulse_scale:g}" if args.disturbance == "push" else f"{args.physics}, ball"
    label = f"{_short_name(args.policy)} ({setup})"
    plot_fig5(result.rows, out / "fig5.png",
              title=f"{label}: failure rate {100 * f['failure_rate']:.1f} % of {f['n']} {what}")
    figures = {"policy": args.policy, "robot": config.robot, "seed": args.seed, "physics": args.physics, **f,
               **null_figures,
               "impulse_method": IMPULSE_METHOD, **protocol.figures()}
    written = [out / "fig5.png", out / "cases.csv"]

    def baseline_rows(spec: str, rows: list[dict[str, Any]] | None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
        if rows is not None:
            return rows, summarise(rows)
        base = evaluate(spec, args.impulses, args.seed, protocol, config=config, workers=args.workers)
        return base.rows, base.figures

    def pair_figure(base_rows: list[dict[str, Any]], b: dict[str, Any], spec: str, path: Path) -> None:
        bname = base_rows[0].get("policy", spec)
        plot_fig5_pair(result.rows, base_rows, path,
                       (f"{_short_name(bname)} ({setup}): {100 * b['failure_rate']:.1f} % failed",
                        f"{label}: {100 * f['failure_rate']:.1f} % failed"))

    if args.baseline:
        base_rows, b = baseline_rows(args.baseline, reused)
        write_cases_csv(base_rows, out / "baseline_cases.csv")
        pair_figure(base_rows, b, args.baseline, out / "fig5_compare.png")
        figures["baseline"] = args.baseline
        figures.update({f"baseline_{k}": v for k, v in b.items()})
        try:
            figures.update(compare(result.rows, base_rows))
        except ValueError as exc:
            raise SystemExit(f"evaluate: --baseline {args.baseline}: {exc}") from None
        written += [out / "fig5_compare.png", out / "baseline_cases.csv"]
    if listed:
        runs = []
        for k, (spec, (pol, rows)) in enumerate(zip(listed, checked), start=1):
            prefix = baseline_key(k)
            figures.update({prefix + key: v for key, v in _null_pool_figures(pol).items()})
            base_rows, b = baseline_rows(spec, rows)
            write_cases_csv(base_rows, out / f"{prefix}cases.csv")
            pair_figure(base_rows, b, spec, out / f"fig5_{prefix.rstrip('_')}.png")
            written += [out / f"fig5_{prefix.rstrip('_')}.png", out / f"{prefix}cases.csv"]
            runs.append((str(base_rows[0].get("policy", spec)), base_rows))  # a cases.csv: the policy it holds
        try:
            figures.update(compare_baselines(result.rows, runs))
        except ValueError as exc:
            raise SystemExit(f"evaluate: --baselines: {exc}") from None
    wall = time.perf_counter() - t0
    figures["wall_s"] = wall
    protocol_keys = set(protocol.figures())
    rows = [(k, f"{v:.4g}" if isinstance(v, float) else str(v)) for k, v in figures.items()
            if k not in protocol_keys]
    print(format_table(rows, ("figure", "value")))
    print(f"wrote {', '.join(map(str, written))} ({wall:.0f} s)")
    write_json(args.json, figures)
    return 0
