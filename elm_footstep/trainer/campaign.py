"""The optimisation campaign: impulse cases → CMA-ES on the IP footholds' corrections → one bag each.

Cases are drawn with :func:`elm_footstep.protocol.sample_cases` from the preset's protocol (the one
case definition; the campaign seed differs from the evaluation's), sorted by growing impulse magnitude and cut into
*waves* of ``wave_size`` cases. Every case of a wave is one task to a ``concurrent.futures.Executor``
(a local process pool, or Dask's ``Client.get_executor()``); a wave's cases warm-start from the
solutions of already solved cases (the ``neighbours`` nearest in (I_x, I_y, gait phase, command)),
so parallel workers get warm starts and the result does not depend on the number of workers.

A task (:func:`solve_cases`: a few cases of a wave, their rollouts sharing the worker's engine batches; run in
a worker process that never starts rclpy) runs, for each case, the IP rule once,
optimises ``n_events`` correction vectors of a :class:`~sim_bridge.footholds.CorrectedPolicy` from
the swing event ``events_before_impact`` before the first one inside the costed window, re-runs the
best solution over the full window, and writes ``results/case_NNNNN.json`` and the bag
``bags/case_NNNNN/`` (written under ``.work/``, renamed into place: a bag exists only once finished),
the result JSON being moved in right after the bag. A case is done exactly when its bag and result
exist, so a campaign killed at any moment resumes with the unfinished cases only; ``campaign.json``
(atomic) describes the campaign and its progress.

A preset's ``undisturbed_cases`` adds cases without a push (:func:`elm_footstep.protocol.sample_undisturbed_cases`:
trotting and standing across the command range) after its pushes, optimised the same way, so the dataset says what
to do when nothing happens. ``robust_variants`` makes each candidate's cost the mean over the case and
copies of it with the impulse scaled and moved a little (:func:`robust_variants`), and ``solution: mean``
returns CMA-ES's final mean instead of its best sample: both aim at optima that are a function of the
state (``elm-footstep bench optimise`` measures how far they are: its ``repeatability_ratio``).
"""
from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import shutil
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, wait, FIRST_COMPLETED
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Generator, Iterable, NamedTuple, Sequence

import numpy as np

from sim_bridge import Case, CorrectedPolicy, DisturbanceGatedPolicy, FootholdPolicy, Impulse, Simulation
from sim_bridge.gait import GaitPattern

from ..policies import make_policy, preset_base_name
from ..protocol import RENAMED_PROTOCOL_KEYS, sample_cases, sample_undisturbed_cases, upgrade_keys
from ..worker import current as current_worker
from .presets import TrainerPreset, campaign_part

logger = logging.getLogger(__name__)

MANIFEST = "campaign.json"
BAGS_DIR = "bags"
RESULTS_DIR = "results"
WORK_DIR = ".work"
#: Cases a worker optimises together (their CMA-ES generations share its rollout engine's batches).
CASES_PER_TASK = 4
FORMAT_VERSION = 2  # 2: the preset holds its protocol (ProtocolParameters) as one block


def case_name(index: int) -> str:
    return f"case_{index:05d}"


# ------------------------------------------------------------------ cases and waves
@dataclass(frozen=True)
class CampaignCase:
    """One campaign case: its index (in sampling order), the simulated case, and its warm-start key."""

    index: int
    case: Case

    @property
    def magnitude_kgmps(self) -> float:
        return self.case.impulse.magnitude_kgmps if self.case.impulse else 0.0

    def phase_proxy(self) -> float:
        """Gait-cycle phase of the impulse's onset after the warm-up (as sampled), 0..1."""
        imp = self.case.impulse
        cycle = GaitPattern().cycle_duration_s(self.case.command[0])
        return ((imp.time_s - self.case.warmup_s) / cycle) % 1.0 if imp else 0.0

    def key(self, preset: TrainerPreset) -> np.ndarray:
        """Normalised neighbour-search coordinates: impulse, phase on the unit circle, command."""
        imp = self.case.impulse or Impulse(0.0, 0.0, self.case.warmup_s)
        pr = preset.protocol
        ix_w = pr.impulse_scale * max(abs(v) for v in pr.ix_range_kgmps) or 1.0
        iy_w = pr.impulse_scale * max(abs(v) for v in pr.iy_range_kgmps) or 1.0
        vx_w = (pr.vx_range_mps[1] - pr.vx_range_mps[0]) or 1.0
        wz_w = (pr.wz_range_radps[1] - pr.wz_range_radps[0]) or 1.0
        ph = 2 * math.pi * self.phase_proxy()
        return np.array([imp.ix_kgmps / ix_w, imp.iy_kgmps / iy_w, 0.5 * math.cos(ph), 0.5 * math.sin(ph),
                         self.case.command[0] / vx_w, self.case.command[2] / wz_w])


def sample_campaign(preset: TrainerPreset, seed: int) -> list[CampaignCase]:
    """The preset's cases, deterministic in ``seed``, in sampling order (index = position): the ``n_cases``
    pushes of its protocol, then its ``undisturbed_cases``."""
    cases = (sample_cases(preset.n_cases, seed, preset.protocol)
             + sample_undisturbed_cases(preset.undisturbed_cases, seed, preset.protocol, first_index=preset.n_cases))
    return [CampaignCase(i, c) for i, c in enumerate(cases)]


def make_waves(cases: Sequence[CampaignCase], wave_size: int) -> list[list[CampaignCase]]:
    """Cases by growing impulse magnitude (ties by index), cut into waves of ``wave_size``."""
    order = sorted(cases, key=lambda c: (c.magnitude_kgmps, c.index))
    return [order[i:i + wave_size] for i in range(0, len(order), wave_size)]


def warm_start(key: np.ndarray, solved: Sequence[tuple[np.ndarray, np.ndarray]], k: int) -> np.ndarray | None:
    """Inverse-distance weighted mean of the ``k`` nearest solved solutions (None when none is solved)."""
    if not solved:
        return None
    keys = np.array([s[0] for s in solved])
    dist = np.linalg.norm(keys - key, axis=1)
    near = np.argsort(dist, kind="stable")[:k]
    w = 1.0 / (dist[near] + 1e-3)
    sols = np.array([solved[i][1] for i in near])
    return (w[:, None] * sols).sum(axis=0) / w.sum()


# ------------------------------------------------------------------ the worker's task
@dataclass(frozen=True)
class CaseTask:
    """Everything a worker needs for one case (picklable, small)."""

    campaign_dir: str
    index: int
    case: Case
    preset: TrainerPreset
    seed: int
    x0: tuple[float, ...] | None  # warm start (None: cold, from the IP rule)
    record_bag: bool = True


@dataclass
class CaseResult:
    """A solved case, as stored in ``results/case_NNNNN.json``."""

    index: int
    ix_kgmps: float
    iy_kgmps: float
    impulse_time_s: float
    vx_mps: float
    wz_radps: float
    impulse_cycle_phase: float
    warm: bool
    first_event: int
    corrections: list[list[float]]
    ip_cost_opt: float  # IP rule, optimisation window
    best_cost_opt: float  # optimised, optimisation window
    ip_cost: float  # IP rule, full window
    cost: float  # optimised, full window (what the bag carries)
    ip_failed: bool
    failed: bool
    failure_reason: str
    evaluations: int  # rollouts of the optimisation (IP rollout included)
    evals_to_95: int  # rollouts until 95 % of the final improvement was reached
    rollouts: int  # all rollouts of the task
    wall_s: float
    rollout_s: float  # wall time inside rollouts
    ticks_recorded: int = 0
    history: list[float] = field(default_factory=list)  # best-so-far cost after each evaluation
    restarts: int = 0  # CMA-ES searches started after a stall (preset restarts)

    def solution(self) -> np.ndarray:
        return np.asarray(self.corrections, dtype=float).ravel()


def base_policy(preset: TrainerPreset) -> FootholdPolicy:
    """The policy whose footholds a case's corrections are added to (:func:`elm_footstep.policies.preset_base_name`:
    the IP rule, a tuned stance rule, or the learned policy of ``preset.base_model`` -- a campaign around a
    learned policy, whose states are the ones that policy visits: one DAgger-style round), built once per
    worker process."""
    return preset_worker(preset).policy(preset_base_name(preset))


def behind_gate(preset: TrainerPreset) -> Callable[[FootholdPolicy], FootholdPolicy]:
    """What a rollout of the campaign runs for a policy: the policy itself, or with ``optimise_behind_gate``
    the policy behind the preset's quiet rule and gate (:class:`sim_bridge.DisturbanceGatedPolicy`, as
    :func:`elm_footstep.policies.shipped_policy_name` runs the model)."""
    if not preset.optimise_behind_gate:
        return lambda policy: policy
    low, high = preset.quiet_gate_mps
    quiet = make_policy(preset.quiet_rule)  # a stance rule: no state of its own, shared by the gates
    return lambda policy: DisturbanceGatedPolicy(policy, low, high, quiet=quiet)


def preset_worker(preset: TrainerPreset) -> Any:
    """This process's rollout worker for the preset's robot (:func:`elm_footstep.worker.current`)."""
    from sim_bridge.config import sim_config_for

    return current_worker(sim_config_for(preset.robot))


def evals_to_fraction(history: Sequence[float], fraction: float = 0.95) -> int:
    """Evaluations until the best-so-far cost achieved ``fraction`` of its final improvement."""
    if not history:
        return 0
    h = np.asarray(history, dtype=float)
    gain = h[0] - h[-1]
    if not (gain > 0 and math.isfinite(gain)):
        return 1
    target = h[0] - fraction * gain
    return int(np.argmax(h <= target + 1e-12)) + 1


def optimise(cost_of: Callable[[np.ndarray], float], x0: np.ndarray, sigma0: float, bound: float,
             popsize: int, max_evals: int, patience: int, min_improvement: float, seed: int,
             initial_cost: float, abort: Callable[[], bool] | None = None,
             costs_of: Callable[[list[np.ndarray]], list[float]] | None = None, restarts: int = 0,
             restart_popsize_factor: int = 2, restart_sigma: float | None = None) -> tuple[np.ndarray, float, list[float]]:
    """CMA-ES (``cma`` package) from ``x0`` within ±``bound``; returns (best x, best cost, best-so-far history).

    ``initial_cost`` is the cost of the IP rule (x = 0), counted as the first evaluation; when ``x0`` is
    a warm start it is evaluated too. A search stops after ``patience`` generations without a relative
    improvement of ``min_improvement`` (it stalls); up to ``restarts`` new searches then start from the best
    point so far, each with ``restart_popsize_factor`` times the previous population (IPOP) and step
    ``restart_sigma`` (default ``sigma0``), until ``max_evals`` rollouts are spent. ``costs_of`` (a
    generation's candidates at once: the rollout engine's batch) gives the same numbers as ``cost_of``
    candidate by candidate.
    """
    batch = costs_of if costs_of is not None else (lambda xs: [cost_of(x) for x in xs])
    search = _drive(_optimise_steps(x0, sigma0, bound, popsize, max_evals, patience, min_improvement, seed,
                                    initial_cost, abort, restarts=restarts,
                                    restart_popsize_factor=restart_popsize_factor, restart_sigma=restart_sigma),
                    batch)
    return search.x, search.f, search.history


def _drive(steps: Generator[list[np.ndarray], list[float], Any], costs_of: Callable[[list[np.ndarray]], list[float]]):
    """Run a step generator (yields candidates, is sent their costs) to its return value."""
    try:
        xs = next(steps)
        while True:
            xs = steps.send(costs_of(xs))
    except StopIteration as stop:
        return stop.value


class Search(NamedTuple):
    """What :func:`_optimise_steps` returns."""

    x: np.ndarray  # the solution
    f: float  # its cost
    history: list[float]  # best-so-far cost after each evaluation
    restarts: int  # searches started after a stall (0: the first search alone)


def _optimise_steps(x0: np.ndarray, sigma0: float, bound: float, popsize: int, max_evals: int, patience: int,
                    min_improvement: float, seed: int, initial_cost: float,
                    abort: Callable[[], bool] | None = None, min_sigma: float = 0.0,
                    solution: str = "best", restarts: int = 0, restart_popsize_factor: int = 2,
                    restart_sigma: float | None = None) -> Generator[list[np.ndarray], list[float], Search]:
    """:func:`optimise` as a generator: yields each batch of candidates (the warm start, then each
    generation), is sent their costs, returns the :class:`Search`.

    ``solution`` "best" returns the best sample; "mean" evaluates CMA-ES's final distribution mean (one
    more rollout) and returns it where it beats ``initial_cost`` (else x = 0): on a rugged cost the best
    sample is the luckiest dip, the mean the optimum of the cost smoothed at the search's scale, which
    ``min_sigma`` (cma's ``minstd``) keeps from shrinking below the ruggedness. With restarts, every
    search's final mean is evaluated and the best of them returned.

    Restarts (:func:`optimise`): a search that stalls -- ``patience`` generations without progress -- while
    at least one generation of the next search's population is left of ``max_evals`` is followed by a new
    search from the best sample so far, with the population multiplied by ``restart_popsize_factor`` (IPOP-
    CMA-ES, Auger & Hansen 2005), step ``restart_sigma`` (default ``sigma0``) and its own seed; at most
    ``restarts`` of them. A search that ends on the budget is not restarted."""
    import cma

    if solution not in ("best", "mean"):
        raise ValueError(f"solution must be 'best' or 'mean', got {solution!r}")
    if not (isinstance(restarts, int) and restarts >= 0):
        raise ValueError(f"restarts must be an integer >= 0, got {restarts!r}")
    if not (isinstance(restart_popsize_factor, int) and restart_popsize_factor >= 1):
        raise ValueError(f"restart_popsize_factor must be an integer >= 1, got {restart_popsize_factor!r}")
    dim = x0.size
    best_x, best_f = np.zeros(dim), float(initial_cost)
    history = [best_f]
    if np.any(x0 != 0):
        f0 = (yield [x0])[0]
        if f0 < best_f:
            best_x, best_f = x0.copy(), f0
        history.append(best_f)
    mean_x, mean_f = np.zeros(dim), float(initial_cost)  # solution "mean": the best final mean so far
    start, sigma, pop, run = np.asarray(x0, dtype=float), float(sigma0), int(popsize), 0
    while True:
        opts = {"popsize": pop, "seed": (int(seed) + 7919 * run) % (2**31 - 1) + 1, "verbose": -9,
                "bounds": [-bound, bound], "maxfevals": max_evals if run == 0 else max_evals - len(history),
                "CMA_diagonal": False}
        if min_sigma > 0:
            opts["minstd"] = min_sigma
        es = cma.CMAEvolutionStrategy(np.clip(start, -0.9 * bound, 0.9 * bound).tolist(), sigma, opts)
        # cma samples from numpy's global random state (seeded above): keep this search's own state, so that
        # searches run side by side (solve_cases) draw what each draws alone
        rng_state = np.random.get_state()
        stale, gen_best, stalled = 0, best_f, False
        while len(history) < max_evals:
            if abort is not None and abort():
                raise RuntimeError("the campaign process is gone: task abandoned")
            n = min(pop, max_evals - len(history))
            np.random.set_state(rng_state)
            xs = es.ask()
            rng_state = np.random.get_state()
            fs = []
            evaluated = yield [np.asarray(x) for x in xs[:n]]
            for i, x in enumerate(xs):
                if i < n:
                    f = evaluated[i]
                    if f < best_f:
                        best_x, best_f = np.asarray(x, dtype=float).copy(), f
                    history.append(best_f)
                else:  # budget exhausted mid-generation: the rest is not evaluated
                    f = float("inf")
                fs.append(f if math.isfinite(f) else 1e12)
            if n < pop:
                break
            np.random.set_state(rng_state)
            es.tell(xs, fs)
            rng_state = np.random.get_state()
            if best_f < gen_best - min_improvement * abs(gen_best):
                gen_best, stale = best_f, 0
            else:
                stale += 1
                if stale >= patience:
                    stalled = True
                    break
        next_pop = pop * restart_popsize_factor
        restart = stalled and run < restarts and max_evals - len(history) - (solution == "mean") >= next_pop
        if solution == "mean":
            mean = np.clip(np.asarray(es.result.xfavorite, dtype=float), -bound, bound)
            f_mean = (yield [mean])[0]
            if f_mean < mean_f:
                mean_x, mean_f = mean, f_mean
            if restart:
                history.append(best_f)  # (the last search's mean: the solution's cost, below)
        if not restart:
            break
        run += 1
        start, sigma, pop = best_x.copy(), float(sigma0 if restart_sigma is None else restart_sigma), next_pop
    if solution == "mean":
        best_x, best_f = mean_x, mean_f
        history.append(best_f)
    return Search(best_x, float(best_f), history, run)


def prune(cost_of: Callable[[np.ndarray], float], x: np.ndarray, f: float, tolerance: float,
          history: list[float] | None = None) -> tuple[np.ndarray, float]:
    """The simplest correction that costs (almost) as little as ``x``: CMA-ES's best sample carries its
    sampling noise in every coordinate, which a state → foothold model cannot learn (it is no function
    of the state). Each correction vector, last first, is set to zero, and then what remains is halved;
    a change is kept when its cost (penalty included) is within ``tolerance`` (relative) of the cost
    so far. One rollout per try; returns (x, its cost).
    """
    return _drive(_prune_steps(x, f, tolerance, history), lambda xs: [cost_of(v) for v in xs])


def _prune_steps(x: np.ndarray, f: float, tolerance: float,
                 history: list[float] | None = None) -> Generator[list[np.ndarray], list[float], tuple]:
    """:func:`prune` as a generator (one candidate per step)."""
    x = np.asarray(x, dtype=float).copy()
    n = x.size // 2
    tries = [("zero", k) for k in reversed(range(n))] + [("halve", -1)]
    for kind, k in tries:
        trial = x.copy()
        if kind == "zero":
            if not np.any(trial[2 * k:2 * k + 2]):
                continue
            trial[2 * k:2 * k + 2] = 0.0
        else:
            if not np.any(trial):
                break
            trial *= 0.5
        ft = (yield [trial])[0]
        if history is not None:
            history.append(min(history[-1], ft) if history else ft)
        if ft <= f + tolerance * abs(f):
            x, f = trial, ft
    return x, f


#: Where robust_variants puts the copies of a case: (impulse magnitude, onset) offsets in units of the
#: preset's robust_impulse_frac and robust_time_s (a fixed pattern, so the objective is deterministic).
VARIANT_OFFSETS = ((1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (0.5, 0.0), (-0.5, 0.0), (0.0, 0.5),
                   (0.0, -0.5))


def robust_variants(case: Case, preset: TrainerPreset) -> list[Case]:
    """``case`` and ``preset.robust_variants - 1`` copies with the impulse scaled and shifted
    (:data:`VARIANT_OFFSETS`); cases without an impulse have no copies (their mean is the case)."""
    k = preset.robust_variants
    if k > len(VARIANT_OFFSETS) + 1:
        raise ValueError(f"robust_variants must be <= {len(VARIANT_OFFSETS) + 1}, got {k}")
    out = [case]
    if case.impulse is None:
        return out
    for du, dt in VARIANT_OFFSETS[:k - 1]:
        f = 1.0 + du * preset.robust_impulse_frac
        imp = case.impulse
        out.append(replace(case, impulse=replace(imp, ix_kgmps=imp.ix_kgmps * f, iy_kgmps=imp.iy_kgmps * f,
                                                  time_s=imp.time_s + dt * preset.robust_time_s)))
    return out


def solve_case(task: CaseTask) -> CaseResult:
    """Optimise one case and write its result JSON and bag (the executor's task; never starts rclpy)."""
    return solve_cases([task])[0]


def solve_cases(tasks: Sequence[CaseTask]) -> list[CaseResult]:
    """Optimise cases together and write each one's result JSON and bag (an executor task; never starts
    rclpy): every step of every case's optimisation -- a CMA-ES generation, a pruning try, the final
    rollouts -- goes into one batch of the worker's rollout engine with the other cases' steps, so the
    batch holds several generations at once. Each case's numbers are those of solving it alone."""
    worker = preset_worker(tasks[0].preset)
    parent = os.getppid()
    steps = [_solve_steps(task, worker, parent) for task in tasks]
    results: list[CaseResult | None] = [None] * len(tasks)
    jobs: dict[int, list] = {}
    for k, g in enumerate(steps):
        try:
            jobs[k] = next(g)
        except StopIteration as stop:  # pragma: no cover - every case rolls out at least once
            results[k] = stop.value
    while jobs:
        if os.getppid() != parent:
            raise RuntimeError("the campaign process is gone: task abandoned")
        order = list(jobs)
        flat = [job for k in order for job in jobs[k]]
        done = worker.run_many(flat)
        pos = 0
        for k in order:
            part = done[pos:pos + len(jobs[k])]
            pos += len(jobs[k])
            try:
                jobs[k] = steps[k].send(part)
            except StopIteration as stop:
                results[k] = stop.value
                del jobs[k]
    return results  # type: ignore[return-value]


def _solve_steps(task: CaseTask, worker: Any, parent: int) -> Generator[list, list, CaseResult]:
    """One case's optimisation as a generator: yields (case, policy) rollout jobs, is sent their results,
    returns the CaseResult (after writing the bag, when the task records one)."""
    t0 = time.perf_counter()
    p = task.preset
    sim = worker.simulation()  # records the bag
    base_pol = base_policy(p)  # the IP rule unless the preset names another base
    gated = behind_gate(p)  # what the rollouts run (the policy, or the policy behind the quiet gate)
    case = task.case
    opt_case = replace(case, duration_s=p.opt_duration_s)
    rollouts = 0
    rollout_s = 0.0

    def counted(results: list) -> list:
        nonlocal rollouts, rollout_s
        rollouts += len(results)
        rollout_s += sum(r.wall_time_s for r in results)
        return results

    variants = robust_variants(opt_case, p)
    bases = counted((yield [(v, gated(base_pol)) for v in variants]))
    base = bases[0]
    base_cost = float(np.mean([r.cost for r in bases]))  # the objective at x = 0
    first_event = max(0, base.first_window_swing_event - p.events_before_impact)

    def costed(inner: Generator) -> Generator[list, list, Any]:
        """An optimiser's steps (candidates in, costs out) as rollout jobs: eq. (9) plus a small quadratic
        penalty, so that corrections that do not pay are driven back to zero and the dataset does not
        learn the optimiser's noise."""
        k = len(variants)
        try:
            xs = next(inner)
            while True:
                results = counted((yield [(v, gated(CorrectedPolicy(base_pol, x.reshape(-1, 2), first_event)))
                                          for x in xs for v in variants]))
                xs = inner.send([float(np.mean([r.cost for r in results[i * k:(i + 1) * k]]))
                                 + p.correction_penalty * float(x @ x) for i, x in enumerate(xs)])
        except StopIteration as stop:
            return stop.value

    x0 = np.zeros(p.dimension) if task.x0 is None else np.asarray(task.x0, dtype=float)
    if x0.size != p.dimension:
        raise ValueError(f"warm start has {x0.size} numbers, the preset optimises {p.dimension}")
    sigma = p.sigma_cold_m if task.x0 is None else p.sigma_warm_m
    best_x, best_f, history, restarts = yield from costed(_optimise_steps(
        x0, sigma, p.correction_bound_m, p.popsize, p.max_evals, p.patience_generations, p.min_improvement,
        task.seed * 100003 + task.index, base_cost, abort=lambda: os.getppid() != parent,
        min_sigma=p.min_sigma_m, solution=p.solution, restarts=p.restarts,
        restart_popsize_factor=p.restart_popsize_factor, restart_sigma=p.sigma_cold_m))
    if p.prune_tolerance > 0 and np.any(best_x != 0):
        best_x, best_f = yield from costed(_prune_steps(best_x, best_f, p.prune_tolerance, history))
    policy = CorrectedPolicy(base_pol, best_x.reshape(-1, 2), first_event)
    full_window = p.opt_duration_s < p.protocol.duration_s
    if full_window or np.any(best_x != 0):
        finals = counted((yield ([(case, gated(base_pol))] if full_window else []) + [(case, gated(policy))]))
        full_ip = finals[0] if full_window else base
        final = finals[-1]
    else:
        full_ip = final = base
    if final.cost > full_ip.cost and np.any(best_x != 0):
        # better over the optimisation window but worse over the full one: keep the IP footholds, so the
        # dataset never learns a correction that does not pay
        logger.info("case %d: the correction costs %.1f > IP %.1f over the full window; keeping the IP rule",
                    task.index, final.cost, full_ip.cost)
        best_x = np.zeros_like(best_x)
        policy = CorrectedPolicy(base_pol, best_x.reshape(-1, 2), first_event)
        final = full_ip
    imp = case.impulse or Impulse(0.0, 0.0, case.window_start_s)  # an undisturbed case: no impulse
    result = CaseResult(
        index=task.index, ix_kgmps=imp.ix_kgmps, iy_kgmps=imp.iy_kgmps, impulse_time_s=imp.time_s,
        vx_mps=case.command[0], wz_radps=case.command[2],
        impulse_cycle_phase=float(base.impulse_cycle_phase if base.impulse_cycle_phase is not None else float("nan")),
        warm=task.x0 is not None, first_event=first_event, corrections=best_x.reshape(-1, 2).tolist(),
        ip_cost_opt=base_cost, best_cost_opt=float(best_f), ip_cost=float(full_ip.cost), cost=float(final.cost),
        ip_failed=bool(full_ip.failed), failed=bool(final.failed), failure_reason=final.failure_reason or "",
        evaluations=len(history), evals_to_95=evals_to_fraction(history), rollouts=rollouts,
        wall_s=0.0, rollout_s=rollout_s, history=[float(h) for h in history], restarts=int(restarts))
    if task.record_bag:
        result.ticks_recorded = _write_case(task, result, sim, policy, t0, gated(policy))
    else:
        result.wall_s = time.perf_counter() - t0
    return result


def _write_case(task: CaseTask, result: CaseResult, sim: Simulation, policy: CorrectedPolicy,
                t_start: float, run_policy: FootholdPolicy | None = None) -> int:
    """The bag (written under .work/, renamed into bags/: the commit) and results/case.json: the rollout of
    ``run_policy`` (default ``policy``), the footholds ``policy``'s."""
    from elm_footstep.bags import BagWriter

    from .recording import ROBOT_KEY, record_rollout, write_solution

    root = Path(task.campaign_dir)
    name = case_name(task.index)
    final = root / BAGS_DIR / name
    work = root / WORK_DIR / f"{name}.{os.getpid()}"
    if work.exists():
        shutil.rmtree(work)
    with BagWriter(work, compression=task.preset.bag_compression,
                   custom_data={"elm_footstep.trainer.case": str(task.index),
                                ROBOT_KEY: sim.config.robot}) as bag:
        rec = record_rollout(sim, task.case, policy, bag, cmd_vel_rate_hz=task.preset.cmd_vel_rate_hz,
                             run_policy=run_policy)
        summary = {k: v for k, v in result.__dict__.items() if k not in ("corrections", "history")}
        summary["ticks_recorded"] = rec.ticks
        summary["window_start_s"] = task.case.window_start_s
        summary["campaign_seed"] = task.seed
        summary["preset"] = task.preset.name
        write_solution(bag, policy.corrections, policy.first_event, summary, int(round(rec.end_time_s * 1e9)))
    if rec.failure_reason != (result.failure_reason or None):
        logger.warning("%s: the recorded rollout ended with %s, the costed one with %s", name,
                       rec.failure_reason, result.failure_reason or None)
    result.ticks_recorded = rec.ticks
    # the result is staged next to its final name, the bag renamed into place (the commit point), then the
    # result moved in: a kill in between leaves a bag without a result, which a restart re-runs
    staged = root / RESULTS_DIR / f".{name}.{os.getpid()}.json"
    result.wall_s = time.perf_counter() - t_start  # the whole task: optimisation and bag
    atomic_write_json(staged, result.__dict__)
    final.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.rename(work, final)  # atomic; fails when another process finished this case first
    except OSError:
        staged.unlink(missing_ok=True)
        if (final / "metadata.yaml").is_file():
            logger.warning("%s was finished by another worker; discarding this copy", name)
            shutil.rmtree(work, ignore_errors=True)
            return rec.ticks
        raise
    os.replace(staged, root / RESULTS_DIR / f"{name}.json")
    return rec.ticks


def atomic_write_json(path: Path, obj: Any) -> None:
    """Write JSON to ``path`` through a temporary file and ``os.replace`` (never half-written)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=1, default=float)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


# ------------------------------------------------------------------ the campaign
@dataclass
class CampaignSummary:
    """What :func:`run_campaign` returns."""

    campaign_dir: Path
    n_cases: int
    solved_now: int
    resumed: int
    results: list[CaseResult]
    wall_s: float

    def figures(self) -> dict[str, float]:
        res = self.results
        warm = [r for r in res if r.warm]
        cold = [r for r in res if not r.warm]
        rollouts = sum(r.rollouts for r in res)
        rollout_s = sum(r.rollout_s for r in res)

        def med(values: Iterable[float]) -> float:
            v = list(values)
            return float(np.median(v)) if v else float("nan")
        return {
            "cases": float(len(res)),
            "solved_now": float(self.solved_now),
            "resumed": float(self.resumed),
            "wall_s": self.wall_s,
            "rollouts": float(rollouts),
            "rollouts_per_s_per_core": rollouts / rollout_s if rollout_s > 0 else float("nan"),
            "case_optimisation_s_median": med(r.wall_s for r in res),
            "evaluations_median_cold": med(r.evaluations for r in cold),
            "evaluations_median_warm": med(r.evaluations for r in warm),
            "evals_to_95_median_cold": med(r.evals_to_95 for r in cold),
            "evals_to_95_median_warm": med(r.evals_to_95 for r in warm),
            "ip_cost_mean": float(np.mean([r.ip_cost for r in res])) if res else float("nan"),
            "optimised_cost_mean": float(np.mean([r.cost for r in res])) if res else float("nan"),
            "ip_failures": float(sum(r.ip_failed for r in res)),
            "optimised_failures": float(sum(r.failed for r in res)),
            "restarts": float(sum(r.restarts for r in res)),
        }


#: CaseResult fields renamed on 2026-12-25 (old name -> new; impulses in kg m/s): results written before then load.
RENAMED_RESULT_KEYS = {"ix_nsec": "ix_kgmps", "iy_nsec": "iy_kgmps"}


def load_result(path: Path) -> CaseResult:
    return CaseResult(**upgrade_keys(json.loads(path.read_text()), RENAMED_RESULT_KEYS, str(path)))


def finished_cases(campaign_dir: Path) -> dict[int, CaseResult]:
    """Cases whose bag exists (the commit point), with their results; a bag without a result is re-run."""
    out: dict[int, CaseResult] = {}
    bags = campaign_dir / BAGS_DIR
    if not bags.is_dir():
        return out
    for bag in sorted(bags.iterdir()):
        if not bag.name.startswith("case_") or not (bag / "metadata.yaml").is_file():
            continue
        try:
            index = int(bag.name[5:])
            out[index] = load_result(campaign_dir / RESULTS_DIR / f"{bag.name}.json")
        except (ValueError, OSError, TypeError, json.JSONDecodeError) as exc:
            logger.warning("%s has no readable result (%s): re-running that case", bag, exc)
            shutil.rmtree(bag, ignore_errors=True)
    return out


def _check_manifest(campaign_dir: Path, preset: TrainerPreset, seed: int) -> None:
    path = campaign_dir / MANIFEST
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path} is not readable ({exc}); move the directory away to start afresh") from None
    # the dataset and fit fields may differ, and the preset's name: the same bags are refitted
    # (a field added since the manifest was written holds its default there)
    old_preset = dict(old.get("preset") or {})
    if isinstance(old_preset.get("protocol"), dict):  # a manifest from before the protocol's keys were renamed
        old_preset["protocol"] = upgrade_keys(old_preset["protocol"], RENAMED_PROTOCOL_KEYS, f"{path}: protocol")
    old_campaign = campaign_part({**TrainerPreset().as_dict(), **old_preset})
    if old_campaign != preset.campaign_dict() or old.get("seed") != seed:
        raise ValueError(f"{campaign_dir} holds another campaign (preset {old.get('preset', {}).get('name')!r}, "
                         f"seed {old.get('seed')}); choose another --out or the same preset and seed")
    digest = old.get("base_model_sha256")
    now = base_model_digest(preset) if digest and preset.base_model else digest
    if now != digest:
        raise ValueError(f"{campaign_dir} was optimised around another {preset.base_model} (sha256 {digest[:12]}..., "
                         f"the file now {now[:12]}...): its finished cases would not match "
                         "the rest; choose another --out, or put the campaign's base model back")


def base_model_digest(preset: TrainerPreset) -> str:
    """The sha256 of the preset's base model file ('' without one): a campaign's manifest records it, so that a
    campaign is not resumed around another model of the same name (a model file replaced since)."""
    if not preset.base_model:
        return ""
    path = Path(preset.base_model)
    if not path.is_file():
        raise FileNotFoundError(f"preset {preset.name!r}: base_model {preset.base_model!r} is no file "
                                f"(relative paths are read from the working directory, {os.getcwd()})")
    return hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class SchedulerTLS:
    """The PEM files a client needs for a Dask scheduler at a ``tls://`` address (distributed's mutual
    TLS: the scheduler and the workers must present certificates signed by the same CA, and so does
    this client). Empty fields fall back to Dask's configuration (``distributed.comm.tls.*``)."""

    ca_file: str = ""
    cert: str = ""
    key: str = ""  # '' when ``cert`` holds the private key too

    def given(self) -> bool:
        return bool(self.ca_file or self.cert or self.key)


def scheduler_security(scheduler: str, tls: SchedulerTLS | None = None) -> Any:
    """The ``distributed.security.Security`` for ``scheduler`` (None for a plain ``tcp://`` one); a
    ValueError that says what is missing when a ``tls://`` address has no certificates, a file is not
    there, or certificates come with an address that would not use them."""
    tls = tls or SchedulerTLS()
    protocol = scheduler.split("://", 1)[0] if "://" in scheduler else "tcp"
    if protocol != "tls":
        if tls.given():
            raise ValueError(f"TLS certificates were given but the scheduler address {scheduler!r} is not "
                             "tls://HOST:PORT: they would not be used")
        return None
    for what, path in (("CA file", tls.ca_file), ("certificate", tls.cert), ("key", tls.key)):
        if path and not Path(path).is_file():
            raise ValueError(f"the scheduler's TLS {what} {path!r} is not a file")
    try:
        from distributed.security import Security  # reads distributed.comm.tls.* for what is not given
    except ImportError as exc:
        raise ValueError(f"a tls:// scheduler needs dask distributed: {exc}") from None

    security = Security(tls_ca_file=tls.ca_file or None, tls_client_cert=tls.cert or None,
                        tls_client_key=tls.key or None, require_encryption=True)
    if not security.tls_ca_file or not security.tls_client_cert:
        raise ValueError(f"the scheduler address {scheduler!r} is TLS: it needs the CA file and this client's "
                         "certificate (--tls-ca-file, --tls-cert, --tls-key; the trainer node's tls_ca_file, "
                         "tls_cert, tls_key; or Dask's distributed.comm.tls configuration)")
    return security


def make_executor(workers: int, scheduler: str = "", mp_context: Any = None,
                  tls: SchedulerTLS | None = None) -> tuple[Executor, Callable[[], None]]:
    """(executor, close): a local process pool, or a Dask ``Client(scheduler).get_executor()``
    (``tls``: certificates for a ``tls://`` scheduler, :func:`scheduler_security`).

    Dask sends the tasks (:func:`solve_cases` and its :class:`CaseTask` arguments) and their results
    pickled: the scheduler and its workers must be on a trusted network, or reached by TLS.
    """
    if scheduler:
        try:
            from distributed import Client
        except ImportError as exc:
            raise RuntimeError(f"--scheduler needs dask distributed: {exc}") from None
        security = scheduler_security(scheduler, tls)
        client = Client(scheduler, timeout=20, security=security)
        executor = client.get_executor()

        def close() -> None:
            executor.shutdown(wait=True)
            client.close()
        return executor, close
    if tls is not None and tls.given():
        raise ValueError("TLS certificates were given without a tls:// scheduler address: they would not be used")
    n = workers if workers > 0 else (os.cpu_count() or 1)
    pool = ProcessPoolExecutor(max_workers=n, mp_context=mp_context)
    return pool, lambda: pool.shutdown(wait=True, cancel_futures=True)


def run_campaign(campaign_dir: str | os.PathLike[str], preset: TrainerPreset, seed: int,
                 executor: Executor, progress: Callable[[dict[str, Any]], None] | None = None,
                 command: str = "", cases_per_task: int = CASES_PER_TASK) -> CampaignSummary:
    """Run (or resume) the campaign in ``campaign_dir`` on ``executor``; see the module docstring.
    ``cases_per_task`` cases of a wave go to a worker together (:func:`solve_cases`: their rollouts share
    the worker's engine batches); the results do not depend on it."""
    if cases_per_task < 1:
        raise ValueError(f"cases_per_task must be >= 1, got {cases_per_task}")
    t0 = time.perf_counter()
    root = Path(campaign_dir)
    root.mkdir(parents=True, exist_ok=True)
    _check_manifest(root, preset, seed)
    work = root / WORK_DIR
    if work.exists():
        shutil.rmtree(work)  # bags of tasks that never finished
    for staged in (root / RESULTS_DIR).glob(".case_*.json") if (root / RESULTS_DIR).is_dir() else ():
        staged.unlink()  # results staged by tasks killed before their bag was renamed
    (root / BAGS_DIR).mkdir(exist_ok=True)
    cases = sample_campaign(preset, seed)
    waves = make_waves(cases, preset.wave_size)
    done = finished_cases(root)
    resumed = len(done)
    manifest = {"format": FORMAT_VERSION, "preset": preset.as_dict(), "seed": seed, "command": command,
                "n_cases": len(cases), "waves": [[c.index for c in w] for w in waves],
                "finished": sorted(done), "started_unix": time.time()}
    if preset.base_model:
        manifest["base_model_sha256"] = base_model_digest(preset)
    atomic_write_json(root / MANIFEST, manifest)
    if resumed:
        logger.info("resuming %s: %d of %d cases already finished", root, resumed, len(cases))
    keys = {c.index: c.key(preset) for c in cases}
    solved_now = 0
    for w, wave in enumerate(waves):
        solved = [(keys[i], r.solution()) for i, r in done.items()] if preset.warm_start else []
        pending: dict[Future, list[CampaignCase]] = {}
        todo = [c for c in wave if c.index not in done]
        tasks = []
        for c in todo:
            x0 = warm_start(keys[c.index], solved, preset.neighbours)
            tasks.append(CaseTask(str(root), c.index, c.case, preset, seed, None if x0 is None else tuple(x0.tolist())))
        for s in range(0, len(tasks), cases_per_task):  # cases one worker optimises together (one engine batch)
            pending[executor.submit(solve_cases, tasks[s:s + cases_per_task])] = todo[s:s + cases_per_task]
        while pending:
            finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
            for fut in finished:
                group = pending.pop(fut)
                for c, result in zip(group, fut.result()):  # a failing task fails the campaign (resumable)
                    done[c.index] = result
                    solved_now += 1
                    manifest["finished"] = sorted(done)
                    atomic_write_json(root / MANIFEST, manifest)
                    if progress is not None:
                        progress({"done": len(done), "total": len(cases), "wave": w + 1, "waves": len(waves),
                                  "case": c.index, "result": result, "elapsed_s": time.perf_counter() - t0,
                                  "solved_now": solved_now})
    manifest["finished_unix"] = time.time()
    atomic_write_json(root / MANIFEST, manifest)
    results = [done[c.index] for c in cases]
    return CampaignSummary(root, len(cases), solved_now, resumed, results, time.perf_counter() - t0)
