"""Speed of the simulated robot (``--robot``, default StarlETH): real-time factor of MuJoCo + the 400 Hz trot controller on one
core, with the parts that make up a tick (bare MuJoCo step, controller, force-distribution QP) and
the QP solver comparison (quadprog vs OSQP vs Clarabel on the same problems).

The real-time factor is measured on one process trotting at 0.4 m/s under the IP rule (the
trainer's workload), after a 1 s warm-up, as simulated seconds per wall-clock second.
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated seconds to time (default 20)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats; the best is reported (default 3)")
    from elm_footstep.robot_option import add_robot_argument

    add_robot_argument(parser)


def run(args: argparse.Namespace) -> int:
    import time

    import mujoco
    import numpy as np

    from elm_footstep.report import format_table, write_json
    from sim_bridge import Case, Simulation
    from elm_footstep.bench.qp_solvers import compare_solvers
    from elm_footstep.robot_option import RobotSpecError, robot_sim_config

    try:
        config = robot_sim_config(args.robot)
    except RobotSpecError as exc:
        print(f"bench sim: --robot: {exc}")
        return 2
    sim = Simulation(config)
    case = Case(command=(0.4, 0.0, 0.0), warmup_s=1.0, duration_s=args.seconds)
    sim.run(Case(command=(0.4, 0.0, 0.0), warmup_s=0.5, duration_s=0.5))  # warm caches / imports
    rtfs = []
    for _ in range(args.repeats):
        res = sim.run(case)
        if res.failed:
            raise RuntimeError(f"the timing rollout failed ({res.failure_reason})")
        rtfs.append(res.sim_time_s / res.wall_time_s)
    rtf = max(rtfs)

    # parts of a tick, on a trotting state
    sim.reset((0.4, 0.0, 0.0))
    for _ in range(800):
        sim.step()
    m, d = sim.model, sim.robot.data
    n = 2000
    snapshot = (d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.time)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    bare_us = (time.perf_counter() - t0) / n * 1e6
    d.qpos[:], d.qvel[:], d.time = snapshot[0], snapshot[1], snapshot[3]
    mujoco.mj_forward(m, d)
    ctrl = sim.controller
    times = []
    for _ in range(n):
        mujoco.mj_step1(m, d)
        t0 = time.perf_counter()
        ctrl.update(d.time)
        times.append(time.perf_counter() - t0)
        mujoco.mj_step2(m, d)
    ctrl_us = float(np.median(times) * 1e6)
    tick_us = 1e6 * ctrl.dt / rtf
    solvers = compare_solvers(repeats=1000)

    figures = {
        "robot": config.robot,
        "real_time_factor": rtf,
        "tick_us": tick_us,
        "bare_mujoco_step_us": bare_us,
        "controller_update_us_median": ctrl_us,
        "physics_step_s": float(m.opt.timestep),
        "control_rate_hz": 1.0 / ctrl.dt,
        **{f"qp_{k}": v for k, v in solvers.items()},
    }
    rows = [(k, f"{v:.3g}" if isinstance(v, float) else str(v)) for k, v in figures.items()]
    print(format_table(rows, ("figure", "value")))
    write_json(args.json, figures)
    return 0
