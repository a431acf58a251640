"""Population-level search over the base foothold rule a campaign's corrections are optimised around.

A per-case trajectory optimisation tunes the footholds of the swings around one push; it cannot find
what is a property of the whole gait, before the push as well (the stance width, the IP rule's gains).
Those are searched here over a population of push cases: CMA-ES (the ``cma`` package) over the five
numbers of the ``ip-stance`` rule (:data:`elm_footstep.policies.FAMILIES`: every foothold moved
``outward_m`` outward and ``forward_front_m`` / ``forward_hind_m`` forward, on the IP rule with the
forward and lateral feedback gains ``gain_x`` / ``gain_y``), minimising the mean eq. (9) cost of the
cases, failures included (their failure cost), so a rule cannot look cheap by falling in the hard
cases. Every candidate runs the same cases (common random numbers), in a process pool whose workers run them on
their rollout engine (sim_bridge.engine).

The result's ``mean`` (CMA-ES's distribution mean) is the estimate to use: the best sample of a
generation is partly luck of the particular cases. The trainer presets take it as ``base_outward_m``,
``base_forward_m`` and ``base_gain`` (``config/trainer.yaml``); check it on cases of other seeds first
(``validate``).
"""
from __future__ import annotations

import logging
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from sim_bridge import Case, SimConfig
from sim_bridge.footholds import STANCE_RULE_PARAMETERS

from ..policies import stance_name
from ..protocol import sample_cases
from ..worker import BATCH_SIZE, current as current_worker, init_worker

logger = logging.getLogger(__name__)

PARAMETERS: tuple[str, ...] = STANCE_RULE_PARAMETERS
#: where the search starts: the IP rule with the 12 cm wider stance of the ``medium_wide`` preset
START: tuple[float, ...] = (0.12, 0.0, 0.0, 1.1, 1.1)
#: one unit of CMA-ES's normalised coordinates, per parameter (the initial step is ``sigma`` of these)
SCALE: tuple[float, ...] = (0.04, 0.04, 0.04, 0.3, 0.3)
LOWER: tuple[float, ...] = (0.0, -0.1, -0.1, 0.3, 0.3)
UPPER: tuple[float, ...] = (0.2, 0.1, 0.1, 2.0, 2.0)


def stance_spec(x: Sequence[float]) -> str:
    """The ``ip-stance:...`` policy name of parameter vector ``x`` (PARAMETERS order), rounded to 4
    significant digits: the rule that is scored is the one the name gives."""
    return stance_name(float(f"{float(v):.4g}") for v in x)


def preset_lines(x: Sequence[float]) -> str:
    """``x`` as the trainer preset's keys (``config/trainer.yaml``)."""
    out, front, hind, kx, ky = (float(f"{float(v):.4g}") for v in x)
    return (f"base_outward_m: {out}\nbase_forward_m: [{front}, {hind}]\nbase_gain: [{kx}, {ky}]")


@dataclass
class Score:
    """One rule on the search's cases."""

    x: tuple[float, ...]
    mean_cost: float  # all cases, failures included: the objective
    failure_rate: float
    mean_cost_success: float

    def as_dict(self) -> dict[str, Any]:
        return {"spec": stance_spec(self.x), **dict(zip(PARAMETERS, self.x)), "mean_cost": self.mean_cost,
                "failure_rate": self.failure_rate, "mean_cost_success": self.mean_cost_success}


def _run(arg: tuple[SimConfig, list[tuple[str, Case]]]) -> list[tuple[float, bool]]:
    """(cost, failed) of each (rule, case) job of a chunk, on the worker's rollout engine."""
    config, jobs = arg
    return [(float(r.cost), bool(r.failed)) for r in current_worker(config).run_many([(c, spec) for spec, c in jobs])]


class _Runner:
    """Runs rules on fixed cases, in a pool kept for the whole search (or in-process for one worker)."""

    def __init__(self, cases: Sequence[Case], workers: int, config: SimConfig) -> None:
        self.cases = list(cases)
        self.workers = workers
        self.config = config
        self.pool = None
        if workers > 1:
            self.pool = ProcessPoolExecutor(max_workers=workers, initializer=init_worker, initargs=(config,))

    def score(self, xs: Sequence[Sequence[float]]) -> list[Score]:
        jobs = [(stance_spec(x), c) for x in xs for c in self.cases]
        size = max(1, min(4 * BATCH_SIZE, -(-len(jobs) // (4 * self.workers))))
        chunks = [(self.config, jobs[s:s + size]) for s in range(0, len(jobs), size)]
        if self.pool is None:
            res = [r for ch in chunks for r in _run(ch)]
        else:
            res = [r for part in self.pool.map(_run, chunks) for r in part]
        n = len(self.cases)
        out = []
        for i, x in enumerate(xs):
            part = res[i * n:(i + 1) * n]
            cost = np.array([r[0] for r in part])
            failed = np.array([r[1] for r in part], dtype=bool)
            out.append(Score(tuple(float(v) for v in x), float(cost.mean()), float(failed.mean()),
                             float(cost[~failed].mean()) if (~failed).any() else float("nan")))
        return out

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def search(n_cases: int, seed: int, generations: int, popsize: int = 8, impulse_scale: float = 3.0,
           sigma: float = 0.5, start: Sequence[float] = START, workers: int = 0, cma_seed: int = 1,
           config: SimConfig | None = None,
           progress: Callable[[dict[str, Any]], None] | None = None, robot: str = "starleth") -> dict[str, Any]:
    """CMA-ES over the ``ip-stance`` rule on ``n_cases`` push cases of ``seed``; see the module docstring.

    Returns ``{"start": Score dict, "generations": [{"generation", "best", "mean"}...], "best": ...,
    "mean": ...}`` where each ``mean`` is CMA-ES's mean after that generation, scored on the same cases.
    """
    import cma

    if n_cases < 1 or generations < 1 or popsize < 2:
        raise ValueError("n_cases and generations must be >= 1, popsize >= 2")
    if not (math.isfinite(sigma) and sigma > 0):
        raise ValueError("sigma must be a positive number")
    start = np.asarray(start, dtype=float)
    lo, hi, scale = np.asarray(LOWER), np.asarray(UPPER), np.asarray(SCALE)
    if start.shape != (len(PARAMETERS),) or np.any(start < lo) or np.any(start > hi):
        raise ValueError(f"start must be {len(PARAMETERS)} numbers within {LOWER} .. {UPPER}")
    cases, runner = _cases_and_runner(n_cases, seed, impulse_scale, workers, config, robot)

    def to_x(z: Sequence[float]) -> np.ndarray:
        return start + scale * np.asarray(z, dtype=float)

    try:
        first = runner.score([start])[0]
        best = first
        history = []
        es = cma.CMAEvolutionStrategy([0.0] * len(PARAMETERS), sigma,
                                      {"popsize": popsize, "seed": int(cma_seed), "verbose": -9,
                                       "bounds": [((lo - start) / scale).tolist(), ((hi - start) / scale).tolist()]})
        for g in range(generations):
            zs = es.ask()
            scores = runner.score([to_x(z) for z in zs])
            es.tell(zs, [s.mean_cost for s in scores])
            gen_best = min(scores, key=lambda s: s.mean_cost)
            if gen_best.mean_cost < best.mean_cost:
                best = gen_best
            mean = runner.score([np.clip(to_x(es.mean), lo, hi)])[0]
            entry = {"generation": g + 1, "best": gen_best.as_dict(), "mean": mean.as_dict()}
            history.append(entry)
            logger.info("generation %d: best %.0f (%s), mean %.0f (%s)", g + 1, gen_best.mean_cost,
                        stance_spec(gen_best.x), mean.mean_cost, stance_spec(mean.x))
            if progress is not None:
                progress(entry)
    finally:
        runner.close()
    return {"cases": n_cases, "seed": seed, "impulse_scale": impulse_scale, "popsize": popsize,
            "start": first.as_dict(), "generations": history, "best": best.as_dict(),
            "mean": history[-1]["mean"]}


def _cases_and_runner(n_cases: int, seed: int, impulse_scale: float, workers: int, config: SimConfig | None,
                      robot: str) -> tuple[list[Case], "_Runner"]:
    """The push cases (the robot's protocol with its impulses x ``impulse_scale``) and their runner."""
    from sim_bridge.config import sim_config_for

    from ..protocol import protocol_for

    cases = sample_cases(n_cases, seed, protocol_for(robot, impulse_scale=impulse_scale))
    return cases, _Runner(cases, workers or os.cpu_count() or 1, config or sim_config_for(robot))


def validate(xs: Sequence[Sequence[float]], n_cases: int, seed: int, impulse_scale: float = 3.0,
             workers: int = 0, config: SimConfig | None = None, robot: str = "starleth") -> list[dict[str, Any]]:
    """Score rules on ``n_cases`` cases of another ``seed`` (the same cases for each)."""
    cases, runner = _cases_and_runner(n_cases, seed, impulse_scale, workers, config, robot)
    try:
        return [s.as_dict() for s in runner.score([tuple(float(v) for v in x) for x in xs])]
    finally:
        runner.close()
