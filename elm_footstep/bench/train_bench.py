"""Trainer throughput on one core: rollouts per second (the paper preset's optimisation window) of the
batched rollout engine beside today's serial path and bare MuJoCo (target: engine >= 0.6 x bare), the
median case optimisation (CMA-ES + final rollouts + bag) of a preset, with and without warm starts,
the OP-ELM fit time, and from these the time the ``paper`` preset needs.

Warm versus cold: the bench's cases are solved cold (from the IP rule), then each again warm-started
from the other cases' solutions (leave-one-out neighbours), with the same seeds; it reports the
median rollouts each needed (to stop, and to reach 95 % of the final improvement) and the costs.
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--preset", default="tiny", help="preset whose case optimisation is timed (default tiny)")
    parser.add_argument("--cases", type=int, default=4, help="cases optimised, cold and warm (default 4)")
    parser.add_argument("--rollouts", type=int, default=40,
                        help="rollouts timed for the engine's rate (default 40: one batch); the serial path and "
                             "bare MuJoCo are timed on the first 10")
    parser.add_argument("--fit-tuples", type=int, default=10000, help="tuples of the timed OP-ELM fit")
    parser.add_argument("--fit-pool", type=int, default=3000, help="sigmoid pool of the timed fit")
    parser.add_argument("--fit-kernels", type=int, default=300, help="kernels of the timed fit")
    parser.add_argument("--cores", type=int, default=2, help="cores of the paper-preset estimate (default 2: this "
                                                         "machine; the paper: 4)")
    parser.add_argument("--seed", type=int, default=1)


def run(args: argparse.Namespace) -> int:
    import logging
    import tempfile
    import time
    from dataclasses import replace

    import numpy as np

    from elm_footstep.report import write_json
    from elm_footstep.trainer import load_preset
    from elm_footstep.trainer.campaign import CaseTask, sample_campaign, solve_case, warm_start
    from elm_footstep.worker import current as current_worker

    log = logging.getLogger("elm_footstep.bench.train")
    if args.cases < 2:
        raise SystemExit("--cases must be >= 2 (warm starts need neighbours)")
    paper = load_preset("paper")
    preset = load_preset(args.preset)
    sim = current_worker().simulation()

    # 1. rollout rates on one core (one rollout = a paper-preset case: the warm-up and the 5 s window after
    # the push), the shipped model's policy: the rollout engine at the trainer's batch (a task's round: a
    # CMA-ES generation of the paper preset for each of CASES_PER_TASK cases), today's serial path (one
    # Simulation) and bare MuJoCo on the same model for the same simulated time with zero control, the
    # latter two on the first cases
    import mujoco

    from elm_footstep.nodes.policy import shipped_model
    from elm_footstep.policies import make_policy
    from sim_bridge import Simulation
    from sim_bridge.engine import RolloutEngine

    model_path = shipped_model()
    policy_name = str(model_path) if model_path is not None else "ip"
    cases = [replace(c.case, duration_s=paper.opt_duration_s)
             for c in sample_campaign(replace(paper, n_cases=args.rollouts, undisturbed_cases=0), args.seed)]
    from elm_footstep.trainer.campaign import CASES_PER_TASK

    batch = CASES_PER_TASK * paper.popsize
    engine = RolloutEngine(sim.config, batch_size=batch)
    policy = make_policy(policy_name)
    engine.run([(replace(cases[0], duration_s=0.1), policy)])  # compile / load the kernels
    t0 = time.perf_counter()
    results = engine.run([(c, policy) for c in cases])
    engine_wall = (time.perf_counter() - t0) / len(cases)
    sim_s = sum(r.sim_time_s for r in results) / len(cases)
    serial = Simulation(sim.config, policy=make_policy(policy_name))
    serial.run(replace(cases[0], duration_s=0.2))
    t0 = time.perf_counter()
    few = cases[:min(len(cases), 10)]
    serial_results = [serial.run(c) for c in few]
    serial_wall = (time.perf_counter() - t0) / len(few)
    same = all(a.cost == b.cost and a.failed == b.failed for a, b in zip(results, serial_results))
    bare_model = engine.model
    d = mujoco.MjData(bare_model)
    n_steps = int(round(sim_s / bare_model.opt.timestep))
    t0 = time.perf_counter()
    for _ in few:
        mujoco.mj_resetDataKeyframe(bare_model, d, bare_model.key("stand").id)
        for _ in range(n_steps):
            mujoco.mj_step(bare_model, d)
    bare_wall = (time.perf_counter() - t0) / len(few)
    rate, rate_serial, rate_bare = 1.0 / engine_wall, 1.0 / serial_wall, 1.0 / bare_wall
    log.info("rollouts of %.1f s: engine %.2f /s/core (batch %d), serial %.2f, bare MuJoCo %.2f; engine = serial: %s",
             sim_s, rate, batch, rate_serial, rate_bare, same)
    # the paper preset's own rollouts, what its campaign runs: candidates of CorrectedPolicy around its base
    # (corrections of the size its CMA-ES starts from), on the same cases and batch
    from sim_bridge import CorrectedPolicy

    from elm_footstep.trainer.campaign import base_policy

    rng = np.random.default_rng(args.seed)
    base = base_policy(paper)
    candidates = [(c, CorrectedPolicy(base, paper.sigma_cold_m * rng.standard_normal((paper.n_events, 2)),
                                      first_event=r.first_window_swing_event - paper.events_before_impact))
                  for c, r in zip(cases, results)]
    t0 = time.perf_counter()
    engine.run(candidates)
    rollout_wall = (time.perf_counter() - t0) / len(candidates)
    rate_paper = 1.0 / rollout_wall

    # 2. case optimisation, cold then warm (leave-one-out neighbours), on the preset's cases
    bench_cases = sample_campaign(replace(preset, n_cases=args.cases, undisturbed_cases=0), args.seed)
    cold, warm = [], []
    with tempfile.TemporaryDirectory(prefix="train_bench_") as tmp:
        for c in bench_cases:
            cold.append(solve_case(CaseTask(tmp, c.index, c.case, preset, args.seed, None)))
        keys = {c.index: c.key(preset) for c in bench_cases}
        for c in bench_cases:
            others = [(keys[r.index], r.solution()) for r in cold if r.index != c.index]
            x0 = warm_start(keys[c.index], others, preset.neighbours)
            warm.append(solve_case(CaseTask(tmp + "/warm", c.index, c.case, preset, args.seed, tuple(x0.tolist()),
                                            record_bag=False)))
    case_s = float(np.median([r.wall_s for r in cold]))
    record_s = float(np.median([r.wall_s - r.rollout_s for r in cold]))
    # per-rollout wall of the preset's own window (its optimisation rollouts are shorter than the paper's)

    # 3. OP-ELM fit on a smooth 12 -> 2 map of the requested size
    from elm_footstep.opelm import OPELM
    rng = np.random.default_rng(args.seed)
    X = rng.normal(size=(args.fit_tuples, 12))
    Y = np.c_[np.tanh(X[:, 0] + 0.5 * X[:, 1] * X[:, 11]), np.sin(X[:, 2]) * X[:, 9]] * 0.1
    t0 = time.perf_counter()
    est = OPELM(n_kernels=args.fit_kernels, n_sigmoid=args.fit_pool, random_state=0).fit(X, Y)
    fit_s = time.perf_counter() - t0
    mrsr_s = float(est.mrsr_.seconds)

    # 4. the paper preset: 880 cases x (rollouts per case) at the measured rate, + bags, + the fit
    evals_frac = float(np.median([r.evaluations / preset.max_evals for r in warm]))
    paper_evals_expected = max(paper.popsize, evals_frac * paper.max_evals)
    # a push case costs each candidate on robust_variants rollouts, an undisturbed case on one
    record_paper_s = record_s * paper.protocol.duration_s / preset.protocol.duration_s
    paper_case_s_max = paper.max_evals * paper.robust_variants * rollout_wall + record_paper_s
    paper_case_s = paper_evals_expected * paper.robust_variants * rollout_wall + record_paper_s
    quiet_s = paper.undisturbed_cases * (paper_evals_expected * rollout_wall + record_paper_s)
    quiet_s_max = paper.undisturbed_cases * (paper.max_evals * rollout_wall + record_paper_s)
    # MRSR scales with n x pool x kernels (one pass over H per few steps); the rest (pool, H, QR) with n x pool
    nm = (60000 / args.fit_tuples) * (30000 / args.fit_pool)
    paper_fit_s = mrsr_s * nm * (1000 / args.fit_kernels) + max(fit_s - mrsr_s, 0.0) * nm
    figures = {
        "rollouts_per_s_per_core": rate,
        "rollouts_per_s_per_core_serial": rate_serial,
        "bare_mujoco_rollouts_per_s_per_core": rate_bare,
        "engine_over_bare_mujoco": rate / rate_bare,
        "engine_over_serial": rate / rate_serial,
        "engine_equals_serial": same,
        "rollout_policy": policy_name,
        "rollout_batch_size": batch,
        "paper_rollouts_per_s_per_core": rate_paper,
        "paper_rollout_policy": f"CorrectedPolicy around {paper.name}'s base (the estimate's rate)",
        "rollout_simulated_s": sim_s,
        "rollout_window_s": paper.opt_duration_s,
        "case_optimisation_s": case_s,
        "case_optimisation_preset": preset.name,
        "case_record_and_overhead_s": record_s,
        "cold_rollouts_median": float(np.median([r.evaluations for r in cold])),
        "warm_rollouts_median": float(np.median([r.evaluations for r in warm])),
        "cold_rollouts_to_95_median": float(np.median([r.evals_to_95 for r in cold])),
        "warm_rollouts_to_95_median": float(np.median([r.evals_to_95 for r in warm])),
        "cold_cost_median": float(np.median([r.best_cost_opt for r in cold])),
        "warm_cost_median": float(np.median([r.best_cost_opt for r in warm])),
        "ip_cost_median": float(np.median([r.ip_cost_opt for r in cold])),
        "fit_s": fit_s,
        "fit_mrsr_s": mrsr_s,
        "fit_tuples": args.fit_tuples, "fit_pool": args.fit_pool, "fit_kernels": args.fit_kernels,
        "paper_case_s_expected": paper_case_s,
        "paper_case_s_max_evals": paper_case_s_max,
        "paper_fit_s_estimate": paper_fit_s,
        "paper_estimate_cores": args.cores,
        "paper_estimate_h": ((paper.n_cases * paper_case_s + quiet_s) / args.cores + paper_fit_s) / 3600.0,
        "paper_estimate_h_max_evals": ((paper.n_cases * paper_case_s_max + quiet_s_max) / args.cores
                                       + paper_fit_s) / 3600.0,
    }
    for k, v in figures.items():
        print(f"{k:32s} {v:.4g}" if isinstance(v, float) else f"{k:32s} {v}")
    print(f"paper preset ({paper.n_cases} cases + {paper.undisturbed_cases} undisturbed, <= {paper.max_evals} "
          f"candidates x {paper.robust_variants} rollouts of {paper.opt_duration_s:.0f} s each, "
          f"{args.cores} cores): about {figures['paper_estimate_h']:.1f} h expected "
          f"({figures['paper_estimate_h_max_evals']:.1f} h if every case uses its whole budget; target <= 2.5 h on 2 cores); "
          f"the paper: 3 days on 4 cores")
    print(f"rollouts per s per core: engine {rate:.2f} (batch {batch}), serial {rate_serial:.2f}, bare MuJoCo "
          f"{rate_bare:.2f}: engine / bare = {rate / rate_bare:.2f} (target >= 0.6), engine / serial = "
          f"{rate / rate_serial:.2f}; engine rollouts equal the serial ones: {same}; the paper preset's own rollouts "
          f"(the estimate's rate): {rate_paper:.2f}")
    write_json(args.json, figures)
    return 0
