"""Undisturbed trotting of the simulated robot (``--robot``, default StarlETH) under a foothold policy,
with the IP rule beside it.

Every case is run for ``--policy`` and, in the same run, for the IP rule (``ip``): ``--duration``
(default 60 s) of simulated time at each of v_x in {0, 0.2, 0.4, 0.6, 0.8} m/s (``--max-speed 1.0``
adds 1.0 m/s), at omega_z = -+0.5 rad/s with v_x = 0.3 m/s (tracking) and at omega_z = -+0.3 rad/s
with v_x = 0.3 m/s (speed ratios).
The first ``--settle`` seconds (default 2) are the warm-up: nothing is measured there.

Tracking error: e = (v_x - v_x*, v_y - v_y*, r_hip (omega_z - omega_z*)) in the body frame, r_hip the
cost's ``hip_radius_m`` (StarlETH: 0.31 m). ``max_tracking_rms`` is the RMS of e averaged over each gait cycle (what "following the
command" means for a trot: the intra-stride sway of a trot is not a tracking error);
``max_tracking_rms_instantaneous`` is the RMS of the raw per-tick e, reported alongside.

Nominal walking (a foothold policy must not cost undisturbed walking):
- ``drift_in_place_m_per_min``: zero command; horizontal distance of the torso from the end of the
  settling to the end of the run, per minute of measured time.
- ``speed_ratio_min`` / ``speed_ratio_max``: achieved / commanded over v_x in {0.2, 0.4, 0.6} m/s and
  omega_z = -+0.3 rad/s at v_x = 0.3 m/s. Achieved: the mean over the whole gait cycles after settling
  (cycle duration of the commanded speed; an unfinished last cycle is dropped) of the body-frame
  forward velocity v_x for the straight cases, of the body-frame yaw rate omega_z for the turning ones
  (whose ratio is of yaw rates). Per case: ``speed_ratio_vx0.2_wz+0.0``, ...
- ``cost_per_5s_standing`` / ``cost_per_5s_walking``: eq. (9) cost over the measured window, per 5 s,
  of the zero-command case / mean over all other cases; ``cost_ratio_standing`` /
  ``cost_ratio_walking``: the policy's divided by the IP rule's. ``cost_per_5s_walking_energy``, ...: the
  walking cost by eq. (9) term (:data:`sim_bridge.cost.TERMS`; printed beside the IP rule's), which says
  what a policy's extra cost is: energy, a limit cost, tracking.
- ``slips``: slip events of the controller (``slipping``) after settling, summed over all cases.
Every figure is written for the policy (plain key) and for the IP rule (``ip_`` + key); with
``--policy ip`` both are the same run. Other keys: falls (all cases), cases, mean_cost_per_5s,
min_mean_height_m, rms_vx0.2_wz+0.0, ... ``--policy`` takes what ``evaluate --policy`` takes.
"""
from __future__ import annotations

import argparse
from typing import Any

import numpy as np

#: (v_x m/s, omega_z rad/s) of every case run.
CASES: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.2, 0.0), (0.4, 0.0), (0.6, 0.0), (0.8, 0.0),
                                          (0.3, -0.5), (0.3, 0.5), (0.3, -0.3), (0.3, 0.3))
#: The cases of the speed ratios (a subset of CASES): straight ones by v_x, turning ones by omega_z.
SPEED_CASES: tuple[tuple[float, float], ...] = ((0.2, 0.0), (0.4, 0.0), (0.6, 0.0), (0.3, -0.3), (0.3, 0.3))
#: The reference the policy is compared with, run in the same call.
REFERENCE = "ip"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from elm_footstep.policies import help_text

    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per case (default 60)")
    parser.add_argument("--settle", type=float, default=2.0, help="seconds excluded at the start (default 2)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument("--policy", default="ip", help=help_text() + " (default 'ip', the IP rule; the IP rule "
                        "is always run beside it)")
    parser.add_argument("--max-speed", type=float, default=0.8, choices=(0.8, 1.0),
                        help="the fastest straight case, m/s (default 0.8; 1.0 adds a case at 1.0 m/s)")
    parser.add_argument("--physics", default="nominal",
                        help="physics set-up, as evaluate --physics takes it (default nominal)")
    from elm_footstep.robot_option import add_robot_argument

    add_robot_argument(parser)


def _tag(vx: float, wz: float) -> str:
    return f"vx{vx:.1f}_wz{wz:+.1f}"


def cases_up_to(max_speed: float) -> tuple[tuple[float, float], ...]:
    """:data:`CASES`, plus the straight case at 1.0 m/s when ``max_speed`` is 1.0."""
    return CASES + (((1.0, 0.0),) if max_speed >= 1.0 else ())


def run_policy(args: tuple) -> list[dict]:
    """Every case of :func:`cases_up_to` under one policy, on one rollout engine (a member per case):
    ``args`` = (duration, settle, policy, robot, max_speed, physics set-up name)."""
    from elm_footstep.policies import make_policy
    from elm_footstep.robot_option import robot_sim_config
    from sim_bridge import Case, PhysicsVariant, Simulation
    from sim_bridge.engine import RolloutEngine, supports

    duration, settle, policy, robot, max_speed, physics = args
    config = robot_sim_config(robot)
    config.physics = PhysicsVariant.named(physics)
    pol = make_policy(policy)
    speeds = cases_up_to(max_speed)
    cases = [Case(command=(vx, 0.0, wz), warmup_s=settle, duration_s=duration - settle) for vx, wz in speeds]
    if supports(pol):
        results = RolloutEngine(config, batch_size=len(cases)).run([(c, pol) for c in cases], log=True)
    else:  # a policy the engine cannot run: the serial path, which logs the same keys
        sim = Simulation(config, policy=pol)
        results = [sim.run(c, log_every_ticks=1) for c in cases]
        for r in results:  # the running slip count the engine logs
            r.log["slips"] = np.full(len(r.log["time_s"]), -1)
    return [_figures(vx, wz, duration, settle, policy, res, config) for (vx, wz), res in zip(speeds, results)]


def _figures(vx: float, wz: float, duration: float, settle: float, policy: str, res: Any, config: Any) -> dict:
    """One case's figures from its rollout's log (``config``: the robot's SimConfig)."""
    from sim_bridge.gait import GaitPattern

    dt = config.controller.control_period_s
    settle_tick = int(round(settle / dt))
    log = res.log
    t = log["time_s"]
    sel = t >= settle
    vb = log["base_linear_velocity_body"][sel]
    wb = log["base_angular_velocity_body"][sel]
    r_hip = config.cost.hip_radius_m
    err = np.column_stack([vb[:, 0] - vx, vb[:, 1], r_hip * (wb[:, 2] - wz)])
    rms_inst = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) if len(err) else float("nan")
    # cycle averages (cycle duration of the commanded speed); whole cycles only
    cycle = GaitPattern(config.controller.gait).cycle_duration_s(vx)
    n = max(1, int(round(cycle / dt)))
    k = len(err) // n
    cyc = err[:k * n].reshape(k, n, 3).mean(axis=1) if k else err
    rms_cycle = float(np.sqrt(np.mean(np.sum(cyc ** 2, axis=1)))) if len(cyc) else float("nan")
    whole = slice(0, k * n) if k else slice(None)
    achieved_vx = float(vb[whole, 0].mean()) if len(vb) else float("nan")
    achieved_wz = float(wb[whole, 2].mean()) if len(wb) else float("nan")
    pos = log["base_position"]
    dist = float(np.hypot(*(pos[-1, :2] - pos[np.argmax(sel), :2]))) if sel.any() else float("nan")
    measured_s = max(float(t[-1]) + dt - settle, 1e-9) if sel.any() else float("nan")
    slips_log = log["slips"]
    if len(slips_log) > settle_tick and slips_log[settle_tick] >= 0:
        slips = res.events["slipping"] - int(slips_log[settle_tick])
    else:  # fell before settling, or a serial run (no running count): from the start
        slips = res.events["slipping"] if len(slips_log) > settle_tick else 0
    return {"vx": vx, "wz": wz, "policy": policy, "fell": res.failed, "reason": res.failure_reason, "rms": rms_cycle,
            "rms_inst": rms_inst, "height": float(pos[sel, 2].mean()) if sel.any() else float("nan"),
            "distance": dist, "measured_s": measured_s, "achieved_vx": achieved_vx, "achieved_wz": achieved_wz,
            "whole_cycles": k, "slips": int(slips), "rtf": res.sim_time_s / max(res.wall_time_s, 1e-9),
            "events": res.events, "cost_per_5s": res.cost * 5.0 / max(duration - settle, 1e-9),
            "cost_terms_per_5s": {k: v * 5.0 / max(duration - settle, 1e-9) for k, v in res.cost_terms.items()}}


def speed_ratio(row: dict) -> float:
    """Achieved / commanded: forward velocities for a straight case, yaw rates for a turning one."""
    return row["achieved_wz"] / row["wz"] if row["wz"] != 0.0 else row["achieved_vx"] / row["vx"]


def policy_figures(rows: list[dict], duration_s: float, settle_s: float) -> dict[str, Any]:
    """The figures of one policy's rows (one per case of CASES), keys as the module docstring names them."""
    by_case = {(r["vx"], r["wz"]): r for r in rows}
    stand = by_case[(0.0, 0.0)]
    walking = [r for r in rows if (r["vx"], r["wz"]) != (0.0, 0.0)]
    ratios = {c: speed_ratio(by_case[c]) for c in SPEED_CASES}
    figures: dict[str, Any] = {
        "falls": sum(r["fell"] for r in rows),
        "max_tracking_rms": max(r["rms"] for r in rows),
        "max_tracking_rms_instantaneous": max(r["rms_inst"] for r in rows),
        "cases": len(rows),
        "duration_s": duration_s,
        "settle_s": settle_s,
        "min_mean_height_m": min(r["height"] for r in rows),
        "mean_cost_per_5s": sum(r["cost_per_5s"] for r in rows) / len(rows),
        "drift_in_place_m_per_min": stand["distance"] / stand["measured_s"] * 60.0,
        "speed_ratio_min": min(ratios.values()),
        "speed_ratio_max": max(ratios.values()),
        "cost_per_5s_standing": stand["cost_per_5s"],
        "cost_per_5s_walking": sum(r["cost_per_5s"] for r in walking) / len(walking),
        "slips": sum(r["slips"] for r in rows),
    }
    for term in walking[0]["cost_terms_per_5s"]:
        figures[f"cost_per_5s_walking_{term}"] = sum(r["cost_terms_per_5s"][term] for r in walking) / len(walking)
    for r in rows:
        tag = _tag(r["vx"], r["wz"])
        figures[f"rms_{tag}"] = r["rms"]
        figures[f"rms_inst_{tag}"] = r["rms_inst"]
        figures[f"slips_{tag}"] = r["slips"]
    for (vx, wz), ratio in ratios.items():
        figures[f"speed_ratio_{_tag(vx, wz)}"] = ratio
    return figures


def beside_reference(mine: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """A policy's :func:`policy_figures` with the IP rule's beside them (``ip_`` + key) and the cost ratios
    (``cost_ratio_standing`` / ``cost_ratio_walking``: the policy's over the IP rule's)."""
    figures = dict(mine)
    figures.update({f"ip_{k}": v for k, v in ref.items()})
    for what in ("standing", "walking"):
        base = ref[f"cost_per_5s_{what}"]
        figures[f"cost_ratio_{what}"] = mine[f"cost_per_5s_{what}"] / base if base > 0 else float("nan")
    return figures


def run(args: argparse.Namespace) -> int:
    import os
    from concurrent.futures import ProcessPoolExecutor

    from elm_footstep.policies import make_policy
    from elm_footstep.report import format_table, write_json
    from elm_footstep.robot_option import RobotSpecError, robot_sim_config

    try:
        config = robot_sim_config(args.robot)
    except RobotSpecError as exc:
        print(f"bench trot: --robot: {exc}")
        return 2
    try:
        make_policy(args.policy)  # a bad spec or model file is named before any worker starts
    except (ValueError, OSError) as exc:
        print(f"bench trot: --policy: {exc}")
        return 2
    if not 0.0 <= args.settle < args.duration:
        print("bench trot: --settle must lie in [0, --duration)")
        return 2
    from sim_bridge import PhysicsVariant

    try:
        PhysicsVariant.named(args.physics).check_timestep(config.controller.control_period_s)
    except ValueError as exc:
        print(f"bench trot: --physics: {exc}")
        return 2
    policies = [args.policy] if args.policy == REFERENCE else [args.policy, REFERENCE]
    workers = min(args.workers or os.cpu_count() or 1, len(policies))
    with ProcessPoolExecutor(max_workers=workers) as pool:  # one process (one rollout engine) per policy
        rows = [r for part in pool.map(run_policy, [(args.duration, args.settle, p, config.robot, args.max_speed,
                                                     args.physics) for p in policies]) for r in part]
    per_policy = {p: [r for r in rows if r["policy"] == p] for p in policies}
    for p, prow in per_policy.items():
        table = [(f"{r['vx']:.1f}", f"{r['wz']:+.1f}", "FELL " + str(r["reason"]) if r["fell"] else "ok",
                  f"{r['rms']:.3f}", f"{r['rms_inst']:.3f}", f"{r['height']:.3f}", f"{r['distance']:.2f}",
                  f"{speed_ratio(r):.3f}" if (r["vx"], r["wz"]) in SPEED_CASES else "",
                  str(r["events"]["late_touchdown"]), str(r["slips"]), f"{r['cost_per_5s']:.0f}")
                 for r in prow]
        print(f"policy: {p}")
        print(format_table(table, ("v_x m/s", "w_z rad/s", "result", "rms cycle m/s", "rms inst m/s", "height m",
                                   "distance m", "speed ratio", "late TD", "slips", "cost / 5 s")))
    mine = policy_figures(per_policy[args.policy], args.duration, args.settle)
    ref = policy_figures(per_policy[REFERENCE], args.duration, args.settle)
    figures = beside_reference(mine, ref)
    figures.update(policy=args.policy, robot=config.robot, physics=args.physics)
    summary = ("falls", "max_tracking_rms", "drift_in_place_m_per_min", "speed_ratio_min", "speed_ratio_max",
               "cost_per_5s_standing", "cost_per_5s_walking", "slips")
    side = [(k, f"{mine[k]:.3g}", f"{ref[k]:.3g}",
             f"{figures['cost_ratio_' + k[len('cost_per_5s_'):]]:.3f}" if k.startswith("cost_per_5s_") else "")
            for k in summary]
    print(format_table(side, ("figure", args.policy, "IP rule", "ratio")))
    if args.policy != REFERENCE:
        terms = [k[len("cost_per_5s_walking_"):] for k in mine if k.startswith("cost_per_5s_walking_")]
        print("walking cost by eq. (9) term (per 5 s, mean over the walking cases):")
        print(format_table([(t, f"{mine['cost_per_5s_walking_' + t]:.1f}", f"{ref['cost_per_5s_walking_' + t]:.1f}",
                             f"{mine['cost_per_5s_walking_' + t] - ref['cost_per_5s_walking_' + t]:+.1f}")
                            for t in terms], ("term", args.policy, "IP rule", "difference")))
    write_json(args.json, figures)
    print(f"falls = {mine['falls']}, max_tracking_rms = {mine['max_tracking_rms']:.3f} m/s "
          f"(instantaneous {mine['max_tracking_rms_instantaneous']:.3f}), drift in place "
          f"{mine['drift_in_place_m_per_min']:.2f} m/min (IP rule {ref['drift_in_place_m_per_min']:.2f}), cost ratio "
          f"standing {figures['cost_ratio_standing']:.2f}, walking {figures['cost_ratio_walking']:.2f}")
    return 0
