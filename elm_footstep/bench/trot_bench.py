"""Undisturbed trotting of the simulated StarlETH under a foothold policy (default: the IP rule).

60 s of simulated time at each of v_x in {0, 0.2, 0.4, 0.6, 0.8} m/s and at omega_z = -+0.5 rad/s
with v_x = 0.3 m/s. Tracking error after 2 s of settling: e = (v_x - v_x*, v_y - v_y*,
r_hip (omega_z - omega_z*)) in the body frame, r_hip = 0.31 m. ``max_tracking_rms`` is the RMS of e
averaged over each gait cycle (what "following the command" means for a trot: the intra-stride
sway of a trot is not a tracking error); ``max_tracking_rms_instantaneous`` is the RMS of the raw
per-tick e, reported alongside. ``--policy`` takes what ``evaluate --policy`` takes (a learned model,
``ip-wide:0.12``, ...): a foothold policy must not cost undisturbed walking. Keys: falls,
max_tracking_rms, cases, mean_cost_per_5s (eq. (9) over the window, per 5 s), ...
"""
from __future__ import annotations

import argparse

CASES: tuple[tuple[float, float], ...] = ((0.0, 0.0), (0.2, 0.0), (0.4, 0.0), (0.6, 0.0), (0.8, 0.0),
                                          (0.3, -0.5), (0.3, 0.5))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from elm_footstep.policies import help_text

    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per case (default 60)")
    parser.add_argument("--settle", type=float, default=2.0, help="seconds excluded at the start (default 2)")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    parser.add_argument("--policy", default="ip", help=help_text() + " (default 'ip', the IP rule)")


def _run_case(args: tuple[float, float, float, float, str]) -> dict:
    import numpy as np

    from elm_footstep.policies import make_policy
    from sim_bridge import Case, Simulation

    vx, wz, duration, settle, policy = args
    sim = Simulation(policy=make_policy(policy))
    res = sim.run(Case(command=(vx, 0.0, wz), warmup_s=settle, duration_s=duration - settle), log_every_ticks=1)
    log = res.log
    t = log["time_s"]
    sel = t >= settle
    vb = log["base_linear_velocity_body"][sel]
    wb = log["base_angular_velocity_body"][sel]
    r_hip = sim.config.cost.hip_radius_m
    err = np.column_stack([vb[:, 0] - vx, vb[:, 1], r_hip * (wb[:, 2] - wz)])
    rms_inst = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))) if len(err) else float("nan")
    # cycle averages (cycle duration of the commanded speed)
    cycle = sim.controller.gait.cycle_duration_s(vx)
    n = max(1, int(round(cycle / sim.controller.dt)))
    k = len(err) // n
    cyc = err[:k * n].reshape(k, n, 3).mean(axis=1) if k else err
    rms_cycle = float(np.sqrt(np.mean(np.sum(cyc ** 2, axis=1)))) if len(cyc) else float("nan")
    pos = log["base_position"]
    dist = float(np.hypot(*(pos[-1, :2] - pos[np.argmax(sel), :2])))
    return {"vx": vx, "wz": wz, "fell": res.failed, "reason": res.failure_reason, "rms": rms_cycle,
            "rms_inst": rms_inst, "height": float(pos[sel, 2].mean()) if sel.any() else float("nan"),
            "distance": dist, "rtf": res.sim_time_s / res.wall_time_s, "events": res.events,
            "cost_per_5s": res.cost * 5.0 / max(duration - settle, 1e-9)}


def run(args: argparse.Namespace) -> int:
    import os
    from concurrent.futures import ProcessPoolExecutor

    from elm_footstep.policies import make_policy
    from elm_footstep.report import format_table, write_json

    try:
        make_policy(args.policy)  # a bad spec or model file is named before any worker starts
    except (ValueError, OSError) as exc:
        print(f"bench trot: --policy: {exc}")
        return 2
    jobs = [(vx, wz, args.duration, args.settle, args.policy) for vx, wz in CASES]
    workers = args.workers or os.cpu_count() or 1
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(_run_case, jobs))
    table = [(f"{r['vx']:.1f}", f"{r['wz']:+.1f}", "FELL " + str(r["reason"]) if r["fell"] else "ok",
              f"{r['rms']:.3f}", f"{r['rms_inst']:.3f}", f"{r['height']:.3f}", f"{r['distance']:.1f}",
              str(r["events"]["late_touchdown"]), str(r["events"]["slipping"]), f"{r['cost_per_5s']:.0f}")
             for r in rows]
    print(f"policy: {args.policy}")
    print(format_table(table, ("v_x m/s", "w_z rad/s", "result", "rms cycle m/s", "rms inst m/s", "height m",
                               "distance m", "late TD", "slips", "cost / 5 s")))
    falls = sum(r["fell"] for r in rows)
    figures = {
        "falls": falls,
        "max_tracking_rms": max(r["rms"] for r in rows),
        "max_tracking_rms_instantaneous": max(r["rms_inst"] for r in rows),
        "cases": len(rows),
        "duration_s": args.duration,
        "settle_s": args.settle,
        "min_mean_height_m": min(r["height"] for r in rows),
        "mean_cost_per_5s": sum(r["cost_per_5s"] for r in rows) / len(rows),
        "policy": args.policy,
    }
    for r in rows:
        tag = f"vx{r['vx']:.1f}_wz{r['wz']:+.1f}"
        figures[f"rms_{tag}"] = r["rms"]
        figures[f"rms_inst_{tag}"] = r["rms_inst"]
    write_json(args.json, figures)
    print(f"falls = {falls}, max_tracking_rms = {figures['max_tracking_rms']:.3f} m/s "
          f"(instantaneous {figures['max_tracking_rms_instantaneous']:.3f}), "
          f"mean cost {figures['mean_cost_per_5s']:.0f} per 5 s")
    return 0
