"""Judge a learned foothold policy the way this project judges one: on the same push cases against the IP
rule, the best rule-based policy and the null model of its corrections (the same-size random corrections
around the same base), with McNemar's exact test on the paired cases; and on undisturbed walking against
the IP rule (``bench trot``'s figures: standing still, speed tracking, eq. (9) cost). A policy that wins
pushes by walking worse is not better, so both halves are in one verdict.

What is run (``--seed``: use an evaluation seed, one nothing was chosen on; several seeds are judged as one
paired set of their cases, ``--impulses`` of each):

- ``--policy``: a model file, or a name whose last ``:`` part is one (``trim:0.1:MODEL``, ``offset:...:MODEL``);
- ``ip``: the IP rule;
- the best rule (``--best-rule``; default: the base rule of the robot's shipped model, the rule ``tune-base``
  found, e.g. StarlETH's ``ip-base:medium_tuned``), behind the judged policy's gate where it has one (the rule
  walks where undisturbed as the policy does) and, where that gate's quiet rule is another rule, also as it is
  (``best_alone``: the harder one to beat on pushes; both are judged);
- the model's own base (its card's ``base_rule``), where it is neither the best rule nor the IP rule;
- ``null:BASE:MODEL`` at that base (the IP rule for ``ip_correction``; not for a model of footholds,
  ``target: foothold``, which has no corrections to draw: the row says so).

``--disturbance ball`` (with ``--ball-speed``), ``--directions all`` and ``--physics`` are ``evaluate``'s; the
undisturbed half runs on the same physics.

A judged policy with the velocity trim (``trim:GAIN:MODEL``, as the node runs the shipped models) has every
other policy run with the same trim, so that the comparison is of the policies as they run; ``--trim GAIN``
is the same for a model file named alone. The verdict compares each figure
with its target (defaults: the project's, docs/results.md; ``--target-ip-ratio`` and ``--target-best-ratio``
for another robot's), prints the table and writes ``verdict.md`` and every policy's ``cases.csv`` to
``--out``; ``--json`` writes the figures (``verdict_<criterion>`` true / false, ``passed``, ``criteria``).
The exit status is 0 whatever the verdict (2 for unusable arguments).
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: McNemar's test's significance level of every "better than" criterion.
ALPHA = 0.01
#: Undisturbed walking bounds (``bench trot`` figures against the IP rule's).
MAX_DRIFT_M_PER_MIN = 0.1
SPEED_RATIO_RANGE = (0.95, 1.05)
MAX_COST_RATIO = 1.05


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", required=True,
                        help="the learned policy: a model file (.xml / .slfn) or a policy name whose last ':' part is "
                             "one, e.g. trim:0.1:config/models/starleth_footholds.slfn")
    parser.add_argument("--seed", type=int, nargs="+", required=True,
                        help="seed of the push cases: an evaluation seed, one nothing was tuned or chosen on; several "
                             "seeds judge --impulses cases of each, pooled (McNemar on all the paired cases, the "
                             "cases.csv files with a seed column)")
    parser.add_argument("--impulses", type=int, default=1000, help="push cases (of each seed; default 1000)")
    parser.add_argument("--impulse-scale", type=float, default=None,
                        help="impulse scale (default: the robot's calibrated one, robot.yaml's protocol; 3 on StarlETH)")
    parser.add_argument("--directions", choices=("half", "all"), default=None,
                        help="half: the paper's impulse directions; all: every horizontal direction (default half for "
                             "pushes, all for the ball)")
    parser.add_argument("--disturbance", choices=("push", "ball"), default="push",
                        help="push: the impulse protocol; ball: the 4 kg ball, as evaluate --disturbance (default push)")
    parser.add_argument("--ball-speed", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                        help="with --disturbance ball: the ball's speed range, m/s, as evaluate --ball-speed (default: "
                             "the protocol's, 4 7)")
    parser.add_argument("--physics", default="nominal",
                        help="physics set-up of the push cases and the undisturbed ones, as evaluate --physics takes "
                             "it (default nominal)")
    parser.add_argument("--best-rule", default=None,
                        help="the best rule-based policy (default: the base rule of the robot's shipped model)")
    parser.add_argument("--trim", type=float, default=None, metavar="GAIN",
                        help="run every policy with the velocity trim trim:GAIN: (the shipped models run with 0.1)")
    parser.add_argument("--target-ip-ratio", type=float, default=0.25,
                        help="failures at most this times the IP rule's (default 0.25; Go1's target: 0.65)")
    parser.add_argument("--target-best-ratio", type=float, default=0.65,
                        help="failures at most this times the best rule's (default 0.65)")
    parser.add_argument("--trot-duration", type=float, default=60.0,
                        help="simulated seconds of each undisturbed case (default 60)")
    parser.add_argument("--trot-settle", type=float, default=2.0, help="seconds not measured at their start (default 2)")
    parser.add_argument("--max-speed", type=float, default=0.8, choices=(0.8, 1.0),
                        help="the fastest undisturbed case, m/s (default 0.8; Go1's command range: 1.0)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument("--out", default="out/judge", help="directory for verdict.md and the cases.csv files")
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--robot", default=None,
                        help="the robot (default: the model's, from its card); a shipped robot's name or a robot folder")


@dataclass(frozen=True)
class Lineup:
    """The policies of one judgement, by name, and what the model behind the judged one is."""

    policy: str
    ip: str
    best: str
    base: str | None  # the model's own base rule, where it is not the best rule (None: it is, or the model has none)
    null: str | None  # the null model at the model's base (None: a model of footholds)
    model: Path
    target: str
    robot: str  # as given (a shipped robot's name or a folder), else the model card's
    # the best rule as tuned, without the judged policy's gate, where the gate's quiet rule is another rule
    # (None: no gate, or the gate hands over from the best rule itself, so ``best`` is that rule)
    best_alone: str | None = None


def model_part(name: str) -> Path:
    """The model file a policy name ends with; ValueError if it ends with none."""
    from elm_footstep.policies import model_file

    try:
        return model_file(name.strip().rsplit(":", 1)[-1], f"the last part of {name!r}")
    except ValueError as exc:
        raise ValueError(f"{exc}: judge compares a learned policy with the null model of its corrections, "
                         "so it needs the model") from None


def trim_prefix(name: str) -> str:
    """``trim:GAIN:...:`` when ``name`` is a model file with the velocity trim (``trim`` and numbers only
    before the model, or before a gate of the model: :func:`gate_prefix`), else ''."""
    parts = name.strip().split(":")
    if len(parts) < 3 or parts[0].lower() != "trim":
        return ""
    n = 1
    while n < len(parts) - 1 and _number(parts[n]):
        n += 1
    if n == 1 or (n < len(parts) - 1 and not gate_prefix(":".join(parts[n:]))):
        return ""  # a trim around another wrapper (an offset, ...): the other policies run as named
    return ":".join(parts[:n]) + ":"


def gate_prefix(name: str) -> str:
    """``gated:LOW:HIGH:`` or ``gated-stance:LOW:HIGH:<five numbers>:`` (with its ``hold:SECONDS:`` before it,
    if any) when ``name`` (after its trim, if any) is a model file behind a disturbance gate, else ''."""
    parts = name.strip().split(":")
    if parts and parts[0].lower() == "trim":
        t = trim_prefix(name)
        return gate_prefix(name.strip()[len(t):]) if t else ""
    if parts and parts[0].lower() == "hold":
        inner = gate_prefix(":".join(parts[2:])) if len(parts) > 2 and _number(parts[1]) else ""
        return ":".join(parts[:2]) + ":" + inner if inner else ""
    counts = {"gated": 2, "gated-stance": 7}
    n = counts.get(parts[0].lower()) if parts else None
    if n is None or len(parts) != n + 2 or not all(_number(v) for v in parts[1:n + 1]):
        return ""
    return ":".join(parts[:n + 1]) + ":"


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def lineup(policy: str, best_rule: str | None = None, trim: float | None = None, robot: str | None = None) -> Lineup:
    """The names :func:`run` evaluates for ``policy``; ValueError (ModelFileError included) saying what is wrong."""
    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.opelm import load_model
    from elm_footstep.policies import make_policy
    from sim_bridge.robots import load_robot_spec

    make_policy(policy)  # a bad name or file is named here
    path = model_part(policy)
    card = load_model(path).card
    target = str(card.get("target", "foothold"))
    trained = str(card.get("robot", "starleth"))
    robot = robot or trained
    robot_name = load_robot_spec(robot).name
    if robot_name != trained:
        raise ValueError(f"{path} was trained on {trained!r}, not on {robot_name!r} (--robot)")
    # the rule the model's outputs are added to (a map of footholds: none, and no null model)
    base = str(card["base_rule"]) if target == "base_correction" else ("ip" if target == "ip_correction" else None)
    if best_rule is None:
        shipped = shipped_model(robot_name)
        if shipped is None:
            raise ValueError(f"robot {robot_name!r} ships no model whose base rule is the best rule: name --best-rule")
        best_rule = str(load_model(shipped).card.get("base_rule") or "")
        if not best_rule:
            raise ValueError(f"{shipped}'s card names no base_rule: name --best-rule")
    make_policy(best_rule)
    prefix = trim_prefix(policy)
    if trim is not None:
        if prefix:
            raise ValueError(f"{policy!r} has a trim already ({prefix!r}): leave --trim out, the other policies get it")
        prefix, policy = f"trim:{trim!r}:", f"trim:{trim!r}:{policy}"
    # the judged policy's trim on every other policy, and its gate (a quiet rule where the robot is not
    # disturbed) on the rules it hands over to: the best rule, its own base and the null at that base
    gate = gate_prefix(policy)
    wrap = lambda n: prefix + gate + n  # noqa: E731
    null = None if base is None else wrap(f"null:{base}:{path}")
    if null is not None:
        make_policy(null)
    alone = None if not gate or _same_stance(gate, best_rule) else prefix + best_rule
    return Lineup(policy=policy, ip=prefix + "ip", best=wrap(best_rule),
                  base=None if base in (None, "ip", best_rule) else wrap(base), null=null, model=path, target=target,
                  robot=robot, best_alone=alone)


def _same_stance(gate: str, rule: str) -> bool:
    """Whether a ``gated-stance`` gate's quiet rule is ``rule`` (an ``ip-stance`` or ``ip-base`` name), so that the
    rule behind the gate walks as the rule alone (False for a ``gated`` gate, whose quiet rule is the IP rule,
    unless ``rule`` is the IP rule's numbers)."""
    import math

    from elm_footstep.policies import IP_STANCE, preset_base_name
    from elm_footstep.trainer.presets import load_preset

    parts = gate.rstrip(":").split(":")
    if parts[0].lower() == "hold":
        parts = parts[2:]
    quiet = [float(v) for v in parts[3:]] if parts[0].lower() == "gated-stance" else list(IP_STANCE)
    name = rule.strip()
    if name.split(":", 1)[0].lower() == "ip-base":
        name = preset_base_name(load_preset(name.split(":", 1)[1]))
    if name.lower() == "ip":
        numbers = list(IP_STANCE)
    elif name.split(":", 1)[0].lower() == "ip-stance":
        numbers = [float(v) for v in name.split(":")[1:]]
    else:
        return False
    return len(numbers) == len(quiet) and all(math.isclose(a, b, abs_tol=1e-12) for a, b in zip(numbers, quiet))


def _criterion(key: str, name: str, figure: str, target: str, ok: bool | None) -> tuple[str, str, str, str, str]:
    """A verdict row: its JSON key (``verdict_<key>``; '' for a row shown, not judged), what, figure, target, met."""
    return key, name, figure, target, "—" if ok is None else ("yes" if ok else "**no**")


def _paired(f: dict[str, Any], k: int) -> str:
    p = f"baseline{k}_"
    r = f[p + "failure_rate_ratio"]
    ratio = f"{r:.3f} ×" if r == r else "no ratio"  # NaN: the other policy failed in none
    return (f"{ratio} ({100 * f[p + 'failure_rate']:.1f} %; McNemar "
            f"{f[p + 'mcnemar_only_baseline_failed']} / {f[p + 'mcnemar_only_policy_failed']}, "
            f"p = {f[p + 'mcnemar_p']:.2g})")


def _better(f: dict[str, Any], k: int) -> bool:
    p = f"baseline{k}_"
    return f[p + "mcnemar_only_baseline_failed"] > f[p + "mcnemar_only_policy_failed"] and f[p + "mcnemar_p"] < ALPHA


def verdict(f: dict[str, Any], order: dict[str, int], walk: dict[str, Any], args: Any) -> list[tuple[str, ...]]:
    """The verdict's rows (:func:`_criterion`'s) from the push figures ``f`` (``evaluate --baselines``
    keys; ``order``: which baseline<k> each role is), and ``bench trot``'s figures ``walk``."""
    hit = "the ball" if getattr(args, "disturbance", "push") == "ball" else "pushes"
    rows = [_criterion("", f"failures under {hit}", f"{100 * f['failure_rate']:.1f} % of {f['n']}", "", None)]
    k = order["ip"]
    ratio = f[f"baseline{k}_failure_rate_ratio"]
    rows.append(_criterion("vs_ip", "failures vs the IP rule", _paired(f, k), f"≤ {args.target_ip_ratio:g} ×, p < {ALPHA:g}",
                           ratio <= args.target_ip_ratio and _better(f, k)))
    k = order["best"]
    ratio = f[f"baseline{k}_failure_rate_ratio"]
    rows.append(_criterion("vs_best", "failures vs the best rule", _paired(f, k), f"≤ {args.target_best_ratio:g} ×, p < {ALPHA:g}",
                           ratio <= args.target_best_ratio and _better(f, k)))
    if "best_alone" in order:  # the best rule as tuned walks dearer than behind the gate and is the harder to beat
        k = order["best_alone"]
        ratio = f[f"baseline{k}_failure_rate_ratio"]
        rows.append(_criterion("vs_best_alone", "failures vs the best rule without the gate", _paired(f, k),
                               f"≤ {args.target_best_ratio:g} ×, p < {ALPHA:g}",
                               ratio <= args.target_best_ratio and _better(f, k)))
    if "base" in order:
        rows.append(_criterion("", "failures vs its own base rule", _paired(f, order["base"]), "(shown)", None))
    if "null" in order:
        rows.append(_criterion("vs_null", "failures vs the null at its base", _paired(f, order["null"]),
                               f"fewer, p < {ALPHA:g}", _better(f, order["null"])))
    else:
        rows.append(_criterion("", "failures vs the null at its base", "not run: a map of footholds has no corrections "
                               "to draw", f"fewer, p < {ALPHA:g}", None))
    for role, what in (("ip", "the IP rule"), ("best", "the best rule"), ("best_alone", "the best rule without the gate")):
        if role not in order:
            continue
        k = order[role]
        rows.append(_criterion("", f"cost of successes vs {what}",
                               f"{f[f'baseline{k}_cost_ratio']:.2f} × (over the cases all survived: "
                               f"{f[f'baseline{k}_cost_ratio_all_survived']:.2f} ×)", "(shown)", None))
    lo, hi = SPEED_RATIO_RANGE
    rows += [
        _criterion("undisturbed_falls", "undisturbed falls", f"{walk['falls']} (IP rule {walk['ip_falls']})", "0", walk["falls"] == 0),
        _criterion("drift", "drift when told to stand", f"{walk['drift_in_place_m_per_min']:.2f} m/min (IP rule "
                   f"{walk['ip_drift_in_place_m_per_min']:.2f})", f"≤ {MAX_DRIFT_M_PER_MIN:g} m/min",
                   walk["drift_in_place_m_per_min"] <= MAX_DRIFT_M_PER_MIN),
        _criterion("speed_ratio", "speed ratio over the commands", f"{walk['speed_ratio_min']:.2f}–{walk['speed_ratio_max']:.2f} "
                   f"(IP rule {walk['ip_speed_ratio_min']:.2f}–{walk['ip_speed_ratio_max']:.2f})", f"{lo:g}–{hi:g}",
                   lo <= walk["speed_ratio_min"] and walk["speed_ratio_max"] <= hi),
        _criterion("cost_standing", "eq. (9) cost standing vs the IP rule", f"{walk['cost_ratio_standing']:.2f} ×",
                   f"≤ {MAX_COST_RATIO:g} ×", walk["cost_ratio_standing"] <= MAX_COST_RATIO),
        _criterion("cost_walking", "eq. (9) cost walking vs the IP rule", f"{walk['cost_ratio_walking']:.2f} ×",
                   f"≤ {MAX_COST_RATIO:g} ×", walk["cost_ratio_walking"] <= MAX_COST_RATIO),
    ]
    return rows


def _walking(policy: str, robot: str, args: Any) -> dict[str, Any]:
    """``bench trot``'s figures of ``policy`` with the IP rule's beside them (``ip_`` keys)."""
    from concurrent.futures import ProcessPoolExecutor

    from elm_footstep.bench.trot_bench import REFERENCE, beside_reference, policy_figures, run_policy

    jobs = [(args.trot_duration, args.trot_settle, p, robot, args.max_speed, args.physics) for p in (policy, REFERENCE)]
    with ProcessPoolExecutor(max_workers=min(2, args.workers or 2)) as pool:
        mine, ref = [policy_figures(rows, args.trot_duration, args.trot_settle) for rows in pool.map(run_policy, jobs)]
    return beside_reference(mine, ref)


def run(args: argparse.Namespace) -> int:
    import time

    from elm_footstep.evaluation import compare_baselines, evaluate, summarise, write_cases_csv
    from elm_footstep.protocol import calibrated_impulse_scale, protocol_for
    from elm_footstep.report import format_table, write_json
    from elm_footstep.robot_option import robot_sim_config
    from sim_bridge import PhysicsVariant

    if args.impulses < 1:
        print("judge: --impulses must be >= 1")
        return 2
    seeds = list(args.seed)
    if len(set(seeds)) != len(seeds):
        print(f"judge: --seed names a seed twice ({' '.join(map(str, seeds))}): its cases would be counted twice")
        return 2
    if not 0.0 <= args.trot_settle < args.trot_duration:
        print("judge: --trot-settle must lie in [0, --trot-duration)")
        return 2
    if args.trim is not None and not args.trim >= 0.0:
        print("judge: --trim must be >= 0")
        return 2
    try:
        team = lineup(args.policy, args.best_rule, args.trim, args.robot)
        config = robot_sim_config(team.robot)
        config.physics = PhysicsVariant.named(args.physics)
        config.physics.check_timestep(config.controller.control_period_s)
        scale = args.impulse_scale
        if scale is None:
            scale = calibrated_impulse_scale(team.robot)
        args.directions = args.directions or ("all" if args.disturbance == "ball" else "half")
        ball = {}
        if args.ball_speed is not None:
            if args.disturbance != "ball":
                raise ValueError("--ball-speed is for --disturbance ball")
            ball["ball_speed_range_mps"] = tuple(args.ball_speed)
        protocol = protocol_for(team.robot, impulse_scale=scale, directions=args.directions,
                                disturbance=args.disturbance, **ball)
    except (ValueError, OSError) as exc:  # ModelFileError, RobotSpecError
        print(f"judge: {exc}")
        return 2
    roles = [("ip", team.ip), ("best", team.best)] + [(r, n) for r, n in (("best_alone", team.best_alone),
                                                                         ("base", team.base), ("null", team.null))
                                                      if n is not None]
    t0 = time.perf_counter()
    out = Path(args.out)

    def cases_of(name: str) -> list[dict[str, Any]]:
        """The policy's rows on every seed's cases, one after the other (paired row for row with any other
        policy's; with several seeds each row says its seed)."""
        rows: list[dict[str, Any]] = []
        for seed in seeds:
            part = evaluate(name, args.impulses, seed, protocol, config=config, workers=args.workers).rows
            rows += [{"seed": seed, **r} for r in part] if len(seeds) > 1 else part
        return rows

    mine = cases_of(team.policy)
    write_cases_csv(mine, out / "cases.csv")
    runs, order = [], {}
    for k, (role, name) in enumerate(roles, start=1):
        rows = cases_of(name)
        write_cases_csv(rows, out / f"{role}_cases.csv")
        runs.append((name, rows))
        order[role] = k
    f: dict[str, Any] = {**protocol.figures(),  # the protocol's parameters, as evaluate writes them
                         "policy": team.policy, "robot": team.robot, "seed": seeds[0] if len(seeds) == 1 else " ".join(map(str, seeds)),
                         "physics": args.physics,
                         "impulse_scale": scale, "directions": args.directions, "disturbance": args.disturbance,
                         "model": str(team.model),
                         "target": team.target, **summarise(mine), **compare_baselines(mine, runs)}
    for role, k in order.items():
        f[f"role_{role}"] = f"baseline{k}"
    walk = _walking(team.policy, team.robot, args)
    f.update({f"walking_{k}": v for k, v in walk.items()})
    rows = verdict(f, order, walk, args)
    judged = [r for r in rows if r[0]]
    passed = sum(r[4] == "yes" for r in judged)
    for r in judged:
        f["verdict_" + r[0]] = r[4] == "yes"
    f["criteria"], f["passed"] = len(judged), passed
    f["wall_s"] = time.perf_counter() - t0
    names = [("the judged policy", team.policy)] + [(role, name) for role, name in roles]
    of = (f"seed {seeds[0]}" if len(seeds) == 1 else
          f"each of seeds {', '.join(map(str, seeds))} ({args.impulses * len(seeds)} in all, compared as one paired set)")
    what = (f"push cases of {of} ({team.robot}, impulses ×{scale:g}" if args.disturbance == "push" else
            f"ball cases of {of} ({team.robot}, the 4 kg ball at "
            f"{protocol.ball_speed_range_mps[0]:g}-{protocol.ball_speed_range_mps[1]:g} m/s")
    head = (f"# Verdict: {team.policy}\n\n{args.impulses} {what}, directions {args.directions}, physics "
            f"{args.physics}); undisturbed: `bench trot` "
            f"({args.trot_duration:g} s a case, up to {args.max_speed:g} m/s, the same physics). Policies:\n\n"
            + "\n".join(f"- {role}: `{name}`" for role, name in names) + "\n\n")
    table = format_table([r[1:] for r in rows], ("criterion", "figure", "target", "met"))
    text = head + table + f"\n\n{passed} of {len(judged)} criteria met.\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "verdict.md").write_text(text)
    print(text)
    print(f"wrote {out / 'verdict.md'} and the cases.csv files ({f['wall_s']:.0f} s)")
    write_json(args.json, f)
    return 0
