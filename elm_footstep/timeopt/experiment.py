"""The simple-task demonstration of Section III end to end: optimal trajectories → OP-ELM policy →
closed loop against π*_MDP and the optimum → Table I (markdown) and Fig. 1 (PNG).

Steps of :func:`run_experiment` (every random draw comes from ``seed``):

1. starts: training x0 ~ U(−2, 2)², test x0 ~ U(−2, 2)², closed-loop starts ~ U(−1.5, 1.5)² (a few for
   the figure, more for the statistics);
2. eq. (7) solved from every training/test start on ``workers`` processes (trajectory i seeded with
   (seed, i)); failures are counted and reported, and their starts contribute no pairs;
3. state–action pairs at stratified random times along each trajectory;
4. OP-ELM on the training pairs, kernels chosen by MRSR within the storage budget;
5. π*_MDP by value iteration on the n × n grid;
6. closed loop of π_ELM and π_MDP from the closed-loop starts (sampled at ``sim_dt_s``), and the optimal
   trajectory from the same starts, solved one after another in this process (its wall time is the
   optimum's "time to compute"); every run stops at ‖x‖ < 0.01 or t > 5 s. For reference also: the
   ELM with the kernel cap alone (the paper's 300 kernels, over the storage budget), and the ELM with
   the other action projection.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .closedloop import ClosedLoopResult, simulate
from .mdp import MDPPolicy, build_mdp, value_iteration
from .problem import OptimalTrajectory, project_to_disk, sample_pairs, solve_many, solve_time_optimal, time_to_reach

log = logging.getLogger(__name__)

#: Table I of the paper (Section III)
PAPER = {
    "elm_numbers_stored": 906, "mdp_numbers_stored": 14_450,
    "elm_avg_time_s": 1.047, "mdp_avg_time_s": 5.0, "optimal_avg_time_s": 0.990,
    "elm_compute_s": 0.005, "optimal_compute_s": 0.52, "elm_test_error": 0.08,
}

TEST_ERROR_DEFINITION = (
    "elm_test_error = RMS over the test pairs and both action components of (a_ELM(x) − u*(x)), "
    "u* the unit-norm optimal action of eq. (8), a_ELM the raw SLFN output (before projection onto U); "
    "the test pairs come from trajectories not used in training"
)


_PROJECTION_WORDS = {"unit": "normalised onto the circle ‖u‖ = 1 (where every optimal action lies)",
                     "clip": "clipped into the disk ‖u‖ ≤ 1"}


@dataclass(frozen=True)
class Preset:
    """Sizes of one run. ``full`` is the paper's; ``tiny`` is the end-to-end test's."""

    n_train_traj: int
    n_test_traj: int
    pairs_per_traj: int
    n_sigmoid: int
    n_gaussian: int
    n_kernels: int  # MRSR's kernel cap (the paper's 300) ...
    numbers_budget: int  # ... and the storage target that may stop it earlier (the paper's 906)
    sigmoid_gain: float  # std of the sigmoid pre-activation on z-scored inputs
    gaussian_percentiles: tuple[float, float]  # Gaussian widths ~ U(P_lo, P_hi) of pairwise distances
    mdp_n: int
    n_figure_starts: int
    n_stat_starts: int
    sim_dt_s: float = 1e-3
    t_max_s: float = 5.0
    goal_radius: float = 0.01
    train_bound: float = 2.0
    start_bound: float = 1.5
    projection: str = "unit"


# Pool shape, chosen on a validation split of the *training* trajectories (pairs of trajectories
# 900–999 held out, 179-kernel budget; RMS action error): sigmoid_gain 1 → 0.167 (on this 2-D input the
# smooth kernels are nearly collinear, MRSR drops most of them and exhausts a 2,500 pool), 4 → 0.123,
# 8 → 0.105; with gain 8, Gaussian widths from P0.5–P5 instead of P20–P60 of the pairwise distances
# → 0.089. The sharp feature to resolve is the optimal action's rotation around the origin.
PRESETS: dict[str, Preset] = {
    "full": Preset(n_train_traj=1000, n_test_traj=100, pairs_per_traj=10, n_sigmoid=15_000, n_gaussian=4_998,
                   n_kernels=300, numbers_budget=906, sigmoid_gain=8.0,
                   gaussian_percentiles=(0.5, 5.0), mdp_n=85,
                   n_figure_starts=5, n_stat_starts=200),
    "tiny": Preset(n_train_traj=80, n_test_traj=20, pairs_per_traj=10, n_sigmoid=1_500, n_gaussian=498,
                   n_kernels=60, numbers_budget=906, sigmoid_gain=8.0,
                   gaussian_percentiles=(0.5, 5.0), mdp_n=25,
                   n_figure_starts=5, n_stat_starts=20),
}


def _solve_serial_timed(starts: np.ndarray, seed: int, first_index: int) -> list[OptimalTrajectory]:
    """Solve eq. (7) one start after another in this process, so each solve's wall time is clean."""
    return [solve_time_optimal(x0, seed=(seed, first_index + i)) for i, x0 in enumerate(starts)]


def _pairs(trajs: list[OptimalTrajectory], per: int, seed: int, first_index: int) -> tuple[np.ndarray, np.ndarray]:
    xs, us = [], []
    for i, tr in enumerate(trajs):
        if not tr.converged:
            continue
        x, u = sample_pairs(tr, per, np.random.default_rng((seed, 1, first_index + i)))
        xs.append(x)
        us.append(u)
    return np.concatenate(xs), np.concatenate(us)


def fit_elm(X: np.ndarray, Y: np.ndarray, preset: Preset, seed: int, *, capped: bool = True) -> Any:
    """OP-ELM on (X, Y): MRSR ranks the pool and stops at ``n_kernels`` or, when ``capped``, as soon as the
    next kernel would exceed the storage budget (float32 parameters: 4 bytes a number; the byte count is
    an upper bound on the numbers, so n_numbers ≤ numbers_budget). ``capped=False`` keeps all
    ``n_kernels`` (the paper's 300), whatever they cost."""
    from elm_footstep.opelm import OPELM

    est = OPELM(n_kernels=preset.n_kernels, memory_bytes=4 * preset.numbers_budget if capped else None,
                n_sigmoid=preset.n_sigmoid, n_gaussian=preset.n_gaussian, linear=True,
                sigmoid_gain=preset.sigmoid_gain, gaussian_percentiles=preset.gaussian_percentiles,
                selection="budget", dtype="float32", random_state=seed,
                input_names=["x1", "x2"], output_names=["u1", "u2"])
    est.fit(X, Y)
    if capped and est.model_.n_numbers > preset.numbers_budget:
        raise RuntimeError(f"the model stores {est.model_.n_numbers} numbers, over the budget {preset.numbers_budget}")
    return est


def time_per_action(model: Any, states: np.ndarray, repeats: int = 3) -> float:
    """Median over ``repeats`` of the mean wall time of one ``predict_one`` call over ``states``."""
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for x in states:
            model.predict_one(x)
        runs.append((time.perf_counter() - t0) / len(states))
    return float(np.median(runs))


def run_experiment(preset: Preset, *, seed: int = 0, workers: int | None = None,
                   out_dir: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Run the whole demonstration; return the figures (flat dict). Writes table1.md, fig1.png,
    details.json and the model (policy.xml) to ``out_dir`` when given."""
    workers = int(workers or os.cpu_count() or 1)
    t_run = time.perf_counter()
    rng = np.random.default_rng(seed)
    n_tt = preset.n_train_traj + preset.n_test_traj
    data_starts = rng.uniform(-preset.train_bound, preset.train_bound, size=(n_tt, 2))
    cl_starts = rng.uniform(-preset.start_bound, preset.start_bound,
                            size=(preset.n_figure_starts + preset.n_stat_starts, 2))

    # 2. optimal trajectories for the data set
    t0 = time.perf_counter()
    trajs = solve_many(data_starts, seed=seed, workers=workers)
    data_s = time.perf_counter() - t0
    failed = [i for i, tr in enumerate(trajs) if not tr.converged]
    retried = sum(tr.tries > 1 for tr in trajs)
    log.info("data set: %d BVP solves in %.1f s on %d workers, %d needed retries, %d failed",
             n_tt, data_s, workers, retried, len(failed))
    train, test = trajs[:preset.n_train_traj], trajs[preset.n_train_traj:]

    # 3. pairs
    X, Y = _pairs(train, preset.pairs_per_traj, seed, 0)
    Xt, Yt = _pairs(test, preset.pairs_per_traj, seed, preset.n_train_traj)

    # 4. OP-ELM
    t0 = time.perf_counter()
    est = fit_elm(X, Y, preset, seed)
    fit_s = time.perf_counter() - t0
    model = est.model_
    err = model.predict(Xt) - Yt
    test_rmse = float(np.sqrt(np.mean(err**2)))
    test_nmse = float(np.mean((err / Y.std(axis=0)) ** 2))
    angle = np.degrees(np.abs(np.angle(
        (Yt[:, 0] + 1j * Yt[:, 1]) * np.conj(model.predict(Xt) @ np.array([1.0, 1j])))))
    log.info("OP-ELM: %d pairs, %d kernels, %d numbers, test RMSE %.4f, fitted in %.1f s",
             len(X), model.n_kernels, model.n_numbers, test_rmse, fit_s)

    # 5. MDP
    mdp = build_mdp(preset.mdp_n, bound=preset.train_bound)
    mdp_sol = value_iteration(mdp)
    pi_mdp = MDPPolicy(mdp, mdp_sol, projection=preset.projection)

    # 6. closed loop
    def pi_elm(x: np.ndarray) -> np.ndarray:
        return project_to_disk(model.predict(x), preset.projection)

    sim = dict(dt_s=preset.sim_dt_s, t_max_s=preset.t_max_s, goal_radius=preset.goal_radius)
    nf = preset.n_figure_starts
    fig_starts, stat_starts = cl_starts[:nf], cl_starts[nf:]
    t0 = time.perf_counter()
    elm_fig, elm_stat = simulate(pi_elm, fig_starts, record=True, **sim), simulate(pi_elm, stat_starts, **sim)
    mdp_fig, mdp_stat = simulate(pi_mdp, fig_starts, record=True, **sim), simulate(pi_mdp, stat_starts, record=True, **sim)
    sim_s = time.perf_counter() - t0
    # the same ELM when its output is only clipped into the disk instead of put on the circle
    other = "clip" if preset.projection == "unit" else "unit"
    elm_other = simulate(lambda x: project_to_disk(model.predict(x), other), stat_starts, **sim)
    # the paper's kernel count without the storage cap, for reference (same pool, same seed)
    ref = model if model.n_kernels >= preset.n_kernels else fit_elm(X, Y, preset, seed, capped=False).model_
    ref_err = float(np.sqrt(np.mean((ref.predict(Xt) - Yt) ** 2)))
    ref_stat = simulate(lambda x: project_to_disk(ref.predict(x), preset.projection), stat_starts, **sim)
    opt = _solve_serial_timed(cl_starts, seed, n_tt)
    opt_failed = [i for i, tr in enumerate(opt) if not tr.converged]
    if opt_failed:
        log.warning("%d closed-loop starts have no optimal trajectory; they count as %.1f s", len(opt_failed),
                    preset.t_max_s)
    opt_times = np.array([time_to_reach(tr, preset.sim_dt_s, preset.goal_radius, preset.t_max_s)
                          if tr.converged else preset.t_max_s for tr in opt])
    opt_stat = opt[nf:]
    elm_compute_s = time_per_action(model, stat_starts)
    optimal_compute_s = float(np.mean([tr.solve_time_s for tr in opt_stat]))

    figures: dict[str, Any] = {
        "elm_test_error": test_rmse,
        "elm_numbers_stored": model.n_numbers,
        "elm_avg_time_s": float(np.mean(elm_stat.times_s)),
        "optimal_avg_time_s": float(np.mean(opt_times[nf:])),
        "mdp_avg_time_s": float(np.mean(mdp_stat.times_s)),
        "mdp_numbers_stored": pi_mdp.n_numbers,
        "mdp_reached": mdp_stat.n_reached,
        "elm_compute_s": elm_compute_s,
        "optimal_compute_s": optimal_compute_s,
        "n_starts": int(len(stat_starts)),
    }
    details: dict[str, Any] = {
        **{f"preset_{k}": (v if not isinstance(v, tuple) else ",".join(map(str, v)))
           for k, v in asdict(preset).items()},
        "seed": seed, "workers": workers,
        "test_error_definition": TEST_ERROR_DEFINITION,
        "elm_test_nmse_z": test_nmse,
        "elm_test_angle_err_mean_deg": float(np.mean(angle)),
        "elm_test_angle_err_p95_deg": float(np.percentile(angle, 95)),
        "elm_train_rmse": float(np.sqrt(est.train_mse_)),
        "elm_kernels": model.n_kernels,
        "elm_kernel_mix": model.card.get("pool", ""),
        "elm_selected_linear": int(model.kernels.n_linear),
        "elm_selected_sigmoid": int(model.kernels.n_sigmoid),
        "elm_selected_gaussian": int(model.kernels.n_gaussian),
        "elm_fit_s": fit_s,
        "elm_reached": elm_stat.n_reached,
        "elm_time_ratio_to_optimal": float(np.mean(elm_stat.times_s) / np.mean(opt_times[nf:])),
        "elm_time_excess_max_s": float(np.max(elm_stat.times_s - opt_times[nf:])),
        "elm_other_projection": other, "elm_other_projection_avg_time_s": float(np.mean(elm_other.times_s)),
        "elm_other_projection_reached": elm_other.n_reached,
        "elm_uncapped_kernels": ref.n_kernels, "elm_uncapped_numbers": ref.n_numbers,
        "elm_uncapped_test_error": ref_err, "elm_uncapped_avg_time_s": float(np.mean(ref_stat.times_s)),
        "elm_uncapped_reached": ref_stat.n_reached,
        "optimal_reached": int(np.sum(opt_times[nf:] < preset.t_max_s)),
        "optimal_mean_T_s": float(np.nanmean([tr.T for tr in opt_stat])),
        "compute_speedup": optimal_compute_s / elm_compute_s,
        "n_train_pairs": int(len(X)), "n_test_pairs": int(len(Xt)),
        "bvp_data_solves": n_tt, "bvp_data_failed": len(failed), "bvp_data_retried": int(retried),
        "bvp_data_wall_s": data_s, "bvp_data_mean_solve_s": float(np.mean([t.solve_time_s for t in trajs])),
        "bvp_closed_loop_failed": len(opt_failed),
        "mdp_reached_figure_starts": mdp_fig.n_reached,
        "mdp_n": preset.mdp_n, "mdp_dt_s": mdp.dt_s, "mdp_states": mdp.n_states, "mdp_actions": mdp.n_actions,
        "mdp_build_s": mdp.build_time_s, "mdp_solve_s": mdp_sol.solve_time_s,
        "mdp_vi_sweeps": mdp_sol.iterations, "mdp_unreachable_states": mdp_sol.n_unreachable,
        "mdp_final_distance_mean": float(np.mean(np.linalg.norm(mdp_stat.final_states, axis=1))),
        "mdp_first_action_share": float(np.mean(mdp_sol.policy_index == 0)),
        "simulation_s": sim_s,
        "wall_s": time.perf_counter() - t_run,
    }
    # closest approach of the MDP runs to the origin over the whole run, not only at its end
    mdp_min = np.nanmin(np.linalg.norm(mdp_stat.paths, axis=2), axis=0)
    details["mdp_closest_approach_min"] = float(np.min(mdp_min))
    details["mdp_closest_approach_median"] = float(np.median(mdp_min))
    details["wall_s"] = time.perf_counter() - t_run
    if out_dir is not None:
        _write_outputs(Path(out_dir), figures, details, model, fig_starts,
                       elm_fig, mdp_fig, opt[:nf], preset)
    return {"figures": figures, "details": details}


def table_markdown(figures: dict[str, Any], details: dict[str, Any]) -> str:
    """Table I, ours next to the paper's."""
    f, d, p = figures, details, PAPER

    def s(v: float) -> str:
        return f"{v:.3f} s"

    def us(v: float) -> str:
        return f"{v * 1e6:.1f} µs" if v < 1e-3 else f"{v * 1e3:.2f} ms" if v < 1 else f"{v:.2f} s"

    rows = [
        ("Our method (π_ELM)", f"{f['elm_numbers_stored']:,}", f"{p['elm_numbers_stored']:,}",
         s(f["elm_avg_time_s"]), s(p["elm_avg_time_s"]), us(f["elm_compute_s"]) + " / action",
         f"{p['elm_compute_s']} s"),
        (f"π_ELM, {d['elm_uncapped_kernels']} kernels (no cap)", f"{d['elm_uncapped_numbers']:,}", "—",
         s(d["elm_uncapped_avg_time_s"]), "—", "", ""),
        ("MDP + VI (π*_MDP)", f"{f['mdp_numbers_stored']:,}", f"{p['mdp_numbers_stored']:,}",
         s(f["mdp_avg_time_s"]), s(p["mdp_avg_time_s"]), "N/A", "N/A"),
        ("Optimal (BVP, eq. 7)", "N/A", "N/A", s(f["optimal_avg_time_s"]), s(p["optimal_avg_time_s"]),
         us(f["optimal_compute_s"]) + " / solve", f"{p['optimal_compute_s']} s"),
    ]
    from elm_footstep.report import format_table
    table = format_table(rows, ("", "N. to store", "(paper)", "Avg. time taken", "(paper)",
                                "Avg. time to compute", "(paper)"))
    n = f["n_starts"]
    lines = [
        "# Table I — quality of trajectories (simple task, Section III)",
        "",
        table,
        "",
        f"Averages over {n} closed-loop starts x0 ~ U(−{d['preset_start_bound']}, {d['preset_start_bound']})² "
        f"(the paper: 5); a run stops at ‖x‖ < {d['preset_goal_radius']} or t > {d['preset_t_max_s']} s "
        f"(its time is then {d['preset_t_max_s']} s); policies sampled every {d['preset_sim_dt_s'] * 1e3:g} ms, "
        f"actions {_PROJECTION_WORDS[d['preset_projection']]}.",
        "",
        f"- π_ELM: {d['elm_kernels']} kernels ({d['elm_selected_linear']} linear, {d['elm_selected_sigmoid']} "
        f"sigmoid, {d['elm_selected_gaussian']} Gaussian) chosen by MRSR from a pool of {d['elm_kernel_mix']}; "
        f"reached the goal {d['elm_reached']}/{n}; average time {100 * (d['elm_time_ratio_to_optimal'] - 1):+.2f} % "
        f"vs. the optimum (paper: +5.8 %); worst excess {d['elm_time_excess_max_s']:.3f} s. With the "
        f"action {_PROJECTION_WORDS[d['elm_other_projection']]} instead: {d['elm_other_projection_avg_time_s']:.3f} s "
        f"({100 * (d['elm_other_projection_avg_time_s'] / f['optimal_avg_time_s'] - 1):+.2f} %), reached "
        f"{d['elm_other_projection_reached']}/{n}.",
        f"- Test error {f['elm_test_error']:.4f} (paper: {p['elm_test_error']}) on {d['n_test_pairs']} pairs "
        f"from {d['preset_n_test_traj']} unseen trajectories. {d['test_error_definition']}. "
        f"Also: MSE in z-scored output units {d['elm_test_nmse_z']:.4f}; action direction error mean "
        f"{d['elm_test_angle_err_mean_deg']:.2f}°, 95th percentile {d['elm_test_angle_err_p95_deg']:.2f}°; "
        f"training RMSE {d['elm_train_rmse']:.4f} on {d['n_train_pairs']} pairs.",
        f"- π_ELM with {d['elm_uncapped_kernels']} kernels (the preset's kernel cap; the paper's 300 in full) "
        f"and no storage cap (same pool): "
        f"{d['elm_uncapped_numbers']:,} numbers (each sigmoid or Gaussian kernel stores d + 1 = 3 hidden "
        f"parameters and p = 2 output weights), test error {d['elm_uncapped_test_error']:.4f}, reached "
        f"{d['elm_uncapped_reached']}/{n}. The paper's 906 for 300 kernels must count fewer numbers per kernel.",
        f"- Time to compute: one π_ELM action (`SLFN.predict_one`) vs. one solve of eq. (7) with "
        f"`scipy.integrate.solve_bvp` from the same start: {d['compute_speedup']:,.0f}× faster.",
        f"- π*_MDP: n = {d['mdp_n']} ({d['mdp_states']:,} states × {d['mdp_actions']:,} actions), dt = "
        f"{d['mdp_dt_s']:.4f} s; transition table built in {d['mdp_build_s']:.1f} s, value iteration "
        f"{d['mdp_vi_sweeps']} sweeps in {d['mdp_solve_s']:.1f} s; reached the goal {f['mdp_reached']}/{n} "
        f"(figure starts: {d['mdp_reached_figure_starts']}/{d['preset_n_figure_starts']}); "
        f"closest approach to the origin: median {d['mdp_closest_approach_median']:.4f}, "
        f"min {d['mdp_closest_approach_min']:.4f}; {100 * d['mdp_first_action_share']:.1f} % of states pick "
        f"the first action of the table (ties broken by order).",
        f"- Optimal: the BVP solution from each start; mean final time T = {d['optimal_mean_T_s']:.3f} s, "
        f"reached {d['optimal_reached']}/{n} (the time taken is the first sample with ‖x‖ < "
        f"{d['preset_goal_radius']}).",
        f"- Data set: {d['bvp_data_solves']} BVP solves ({d['preset_n_train_traj']} training + "
        f"{d['preset_n_test_traj']} test trajectories, x0 ~ U(−{d['preset_train_bound']}, "
        f"{d['preset_train_bound']})²): {d['bvp_data_retried']} needed a retry, {d['bvp_data_failed']} did not "
        f"converge (counted, no pairs); {d['bvp_data_wall_s']:.1f} s on {d['workers']} workers. "
        f"Closed-loop starts without an optimum: {d['bvp_closed_loop_failed']}.",
        f"- Seed {d['seed']}; whole run {d['wall_s']:.1f} s.",
        "",
    ]
    return "\n".join(lines)


def _write_outputs(out: Path, figures: dict[str, Any], details: dict[str, Any], model: Any,
                   starts: np.ndarray, elm: ClosedLoopResult, mdp: ClosedLoopResult,
                   opt: list[OptimalTrajectory], preset: Preset) -> None:
    from elm_footstep.opelm import save_model
    from elm_footstep.report import write_json

    out.mkdir(parents=True, exist_ok=True)
    (out / "table1.md").write_text(table_markdown(figures, details))
    write_json(out / "details.json", {**figures, **details})
    save_model(model, out / "policy.xml")
    plot_figure1(out / "fig1.png", starts, elm, mdp, opt, preset)
    log.info("wrote %s/{table1.md, details.json, policy.xml, fig1.png}", out)


def plot_figure1(path: Path, starts: np.ndarray, elm: ClosedLoopResult, mdp: ClosedLoopResult,
                 opt: list[OptimalTrajectory], preset: Preset) -> None:
    """Fig. 1: trajectories of π_ELM, π*_MDP and the optimum from the same starts (phase plane), and
    their distance to the origin over time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 5.4), gridspec_kw={"width_ratios": [1.15, 1]})
    colors = plt.get_cmap("tab10").colors
    t_grid = np.arange(elm.paths.shape[0]) * preset.sim_dt_s
    for k, x0 in enumerate(starts):
        c = colors[k % 10]
        ax.plot(elm.paths[:, k, 0], elm.paths[:, k, 1], "-", color=c, lw=1.8)
        ax.plot(mdp.paths[:, k, 0], mdp.paths[:, k, 1], "--", color=c, lw=1.2)
        ax2.semilogy(t_grid, np.linalg.norm(elm.paths[:, k], axis=1), "-", color=c, lw=1.5)
        ax2.semilogy(t_grid, np.linalg.norm(mdp.paths[:, k], axis=1), "--", color=c, lw=1.0)
        if opt[k].converged:
            t = np.linspace(0.0, opt[k].T, 400)
            xo = opt[k].state(t)
            ax.plot(xo[:, 0], xo[:, 1], ":", color="k", lw=1.6)
            ax2.semilogy(t, np.maximum(np.linalg.norm(xo, axis=1), 1e-4), ":", color="k", lw=1.3)
        ax.plot(*x0, "o", color=c, ms=6)
    ax.plot(0, 0, "k*", ms=10)
    ax.plot([], [], "-", color="gray", label="ELM (π_ELM)")
    ax.plot([], [], "--", color="gray", label="MDP + VI (π*_MDP)")
    ax.plot([], [], ":", color="k", label="Opt (PMP, eq. 7)")
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_title("Fig. 1: trajectories from the same starts")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    ax2.axhline(preset.goal_radius, color="r", lw=0.8)
    ax2.text(0.02, preset.goal_radius * 1.15, f"stop: ‖x‖ < {preset.goal_radius}", color="r", fontsize=8,
             transform=ax2.get_yaxis_transform())
    ax2.set_xlim(0, preset.t_max_s)
    ax2.set_ylim(1e-3, 5)
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("‖x(t)‖")
    ax2.set_title("distance to the origin (solid ELM, dashed MDP, dotted Opt)")
    ax2.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
