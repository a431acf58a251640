"""What a worker process keeps between tasks: its Simulations and policies, in one object.

Rollout tasks (evaluation cases, trainer cases, base-rule candidates) run in executor worker processes.
Loading the MJCF and building a policy cost milliseconds, a rollout a fraction of a second, so a worker
builds them once and reuses them: a :class:`RolloutWorker` holds one :class:`~sim_bridge.Simulation`
per configuration (compared by value, so the pickled copy every task of a Dask executor brings finds
the worker's Simulation) and one policy per name.

A local process pool builds its worker in its initializer (:func:`init_worker`); an executor without
initializers (Dask's ``Client.get_executor()``) gets one built on the first task of each worker process
(:func:`current`). Either way there is one worker object per process, and nothing else is cached.
"""
from __future__ import annotations

from typing import Any

from sim_bridge import Case, FootholdPolicy, RolloutResult, SimConfig, Simulation
from sim_bridge.engine import RolloutEngine, UnsupportedPolicy, supports

#: Policies kept per worker (the base-rule search names a new rule in every generation).
MAX_POLICIES = 32
#: Simulations a worker's rollout engine steps together: a trainer task's round (CASES_PER_TASK cases x a
#: CMA-ES generation of up to 10 candidates) fits in one batch (elm-footstep bench train measures it).
BATCH_SIZE = 40


class RolloutWorker:
    """One process's Simulations (per configuration, with or without the ball) and policies (per name)."""

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config if config is not None else SimConfig()
        self._simulations: dict[bool, Simulation] = {}
        self._policies: dict[str, FootholdPolicy] = {}
        self._engine: RolloutEngine | None = None

    def engine(self) -> RolloutEngine:
        """This worker's batched rollout engine (:mod:`sim_bridge.engine`), built on first use."""
        if self._engine is None:
            self._engine = RolloutEngine(self.config, batch_size=BATCH_SIZE)
        return self._engine

    def simulation(self, with_ball: bool = False) -> Simulation:
        sim = self._simulations.get(with_ball)
        if sim is None:
            sim = self._simulations[with_ball] = Simulation(self.config, with_ball=with_ball)
        return sim

    def policy(self, name: str) -> FootholdPolicy:
        """The policy ``name`` names (:func:`elm_footstep.policies.make_policy`), built once per worker."""
        from .policies import make_policy

        pol = self._policies.get(name)
        if pol is None:
            if len(self._policies) >= MAX_POLICIES:
                self._policies.pop(next(iter(self._policies)))
            pol = self._policies[name] = make_policy(name)
        return pol

    def run(self, case: Case, policy: str | FootholdPolicy, **run_kw: Any) -> RolloutResult:
        """``case`` under ``policy`` (a name, or a policy object) on this worker's Simulation."""
        sim = self.simulation(case.ball is not None)
        sim.policy = self.policy(policy) if isinstance(policy, str) else policy
        return sim.run(case, **run_kw)

    def run_many(self, jobs: list[tuple[Case, str | FootholdPolicy]]) -> list[RolloutResult]:
        """The (case, policy) jobs, in order: on the rollout engine where it runs them (its rollouts equal
        the Simulation's bit for bit), the rest (ball cases, policies it cannot run) on the Simulation."""
        pols = [self.policy(p) if isinstance(p, str) else p for _, p in jobs]
        batched = [k for k, ((case, _), pol) in enumerate(zip(jobs, pols)) if case.ball is None and supports(pol)]
        results: list[RolloutResult | None] = [None] * len(jobs)
        if batched:
            try:
                for k, r in zip(batched, self.engine().run([(jobs[k][0], pols[k]) for k in batched])):
                    results[k] = r
            except UnsupportedPolicy:  # pragma: no cover - supports() said it could
                batched = []
        for k, ((case, _), pol) in enumerate(zip(jobs, pols)):
            if results[k] is None:
                results[k] = self.run(case, pol)
        return results  # type: ignore[return-value]


_worker: RolloutWorker | None = None  # this process's worker (see the module docstring)


def init_worker(config: SimConfig | None = None) -> None:
    """Process-pool initializer: build this process's worker for ``config``."""
    global _worker
    _worker = RolloutWorker(config)


def current(config: SimConfig | None = None) -> RolloutWorker:
    """This process's worker for ``config`` (None: the default SimConfig); built here when the executor has
    no initializer, and rebuilt when a task brings another configuration than the worker's (by value)."""
    global _worker
    config = config if config is not None else SimConfig()
    if _worker is None or _worker.config != config:
        _worker = RolloutWorker(config)
    return _worker
