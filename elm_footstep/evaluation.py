"""The paper's impulse benchmark (Hwangbo et al., Sec. IV-D): run the protocol's cases, summarise, compare.

The cases are :mod:`elm_footstep.protocol`'s (same seed, same cases, so two policies are compared case
by case); policies are named as :mod:`elm_footstep.policies` reads them. Cases run in parallel in a
``concurrent.futures`` process pool (any Executor works), each worker process keeping one
:class:`elm_footstep.worker.RolloutWorker`. The calibrated protocol (impulses x3) and why:
``docs/calibration.md``; always report the x1 figure alongside.

Ball cases (``ProtocolParameters(disturbance="ball")``) give rows with the ball's horizontal momentum at
the throw as ``ix`` / ``iy`` (heading frame, kg m/s: what Fig. 5 plots and :func:`compare` pairs cases
by) and ``ball_*`` keys: speed, direction, whether it hit and the momentum it delivered
(:class:`sim_bridge.disturbances.BallImpactMeter`); :func:`summarise` adds the hit rate and the
delivered momentum's median / mean over the hits.
"""
from __future__ import annotations

import logging
import math
import os
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from sim_bridge import Case, RolloutResult, SimConfig
from sim_bridge.gait import GaitPattern
from sim_bridge.simulation import PhysicsVariant

from .null_model import NullModelPolicy
from .policies import make_policy
from .protocol import ProtocolParameters, sample_cases
from .worker import BATCH_SIZE, current as current_worker, init_worker

logger = logging.getLogger(__name__)


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval (95 % by default) of a binomial proportion k/n."""
    if n <= 0:
        return (float("nan"), float("nan"))
    phat = k / n
    denom = 1.0 + z * z / n
    centre = (phat + z * z / (2 * n)) / denom
    half = z * math.sqrt(phat * (1.0 - phat) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


# ------------------------------------------------------------------ workers
def _run_chunk(item: tuple[str, SimConfig | None, list[tuple[int, Case]]]) -> list[dict[str, Any]]:
    """Cases under one policy (an executor task: the worker's rollout engine runs them together), as
    cases.csv rows."""
    policy_spec, config, cases = item
    results = current_worker(config).run_many([(case, policy_spec) for _, case in cases])
    return [_row(index, case, res) for (index, case), res in zip(cases, results)]


def _row(index: int, case: Case, res: RolloutResult) -> dict[str, Any]:
    """One case's cases.csv row."""
    imp = case.impulse
    row = {"index": index, "vx": case.command[0], "wz": case.command[2],
           "ix": imp.ix_kgmps if imp else 0.0, "iy": imp.iy_kgmps if imp else 0.0,
           "impulse_time_s": imp.time_s if imp else float("nan"),
           "impulse_phase": res.impulse_cycle_phase if res.impulse_cycle_phase is not None else float("nan"),
           "failed": res.failed, "failure_reason": res.failure_reason or "",
           "failure_time_s": res.failure_time_s if res.failure_time_s is not None else float("nan"),
           "cost": res.cost, "wall_s": res.wall_time_s, "sim_s": res.sim_time_s,
           **{f"cost_{k}": v for k, v in res.cost_terms.items()}}
    if case.ball is not None:
        row.update(_ball_keys(case, res))
    return row


def _ball_keys(case: Case, res: RolloutResult) -> dict[str, Any]:
    """A ball case's row: its momentum at the throw as ix / iy, the throw, and what it delivered."""
    (px, py), (dx, dy) = res.ball_incoming_kgmps, res.ball_delivered_kgmps
    return {"ix": px, "iy": py, "impulse_time_s": case.ball.time_s, "ball_speed_mps": case.ball.speed_mps,
            "ball_direction_rad": case.ball.direction_rad, "ball_hit": bool(res.ball_hit),
            "ball_delivered_kgmps": math.hypot(dx, dy), "ball_delivered_x_kgmps": dx, "ball_delivered_y_kgmps": dy}


@dataclass
class EvaluationResult:
    """Per-case rows (in case order) and the summary figures."""

    rows: list[dict[str, Any]]
    policy: str
    seed: int
    protocol: ProtocolParameters
    physics: str = "nominal"
    figures: dict[str, Any] = field(default_factory=dict)


def run_cases(cases: Sequence[Case], policy_spec: str = "ip", config: SimConfig | None = None,
              workers: int | None = None, executor: Executor | None = None) -> list[dict[str, Any]]:
    """Run cases (in parallel) and return one row per case, in case order.

    With ``executor`` given, its workers must be able to import this module; each worker process builds
    its Simulation on its first task (:func:`elm_footstep.worker.current`). Otherwise a local process
    pool of ``workers`` processes is used (1: in this process).
    """
    config = config or SimConfig()
    n = 1 if executor is None and (workers or 0) == 1 else (workers or os.cpu_count() or 1)
    # chunks a worker's rollout engine runs together: a few per worker (so the pool stays balanced),
    # each at least an engine batch where there are enough cases
    size = max(1, min(4 * BATCH_SIZE, -(-len(cases) // (4 * n))))
    indexed = list(enumerate(cases))
    items = [(policy_spec, config, indexed[s:s + size]) for s in range(0, len(indexed), size)]
    rows: list[dict[str, Any]] = []
    if executor is not None:
        for part in executor.map(_run_chunk, items):
            rows += part
    elif n == 1:
        for item in items:
            rows += _run_chunk(item)
    else:
        with ProcessPoolExecutor(max_workers=n, initializer=init_worker, initargs=(config,)) as pool:
            for part in pool.map(_run_chunk, items):
                rows += part
                done = sum(r["failed"] for r in rows)
                logger.info("%d / %d cases, %d failed so far", len(rows), len(cases), done)
    return sorted(rows, key=lambda r: r["index"])


def summarise(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Failure rate with its 95 % Wilson interval, mean cost of the successful runs, failure reasons."""
    rows = list(rows)
    n = len(rows)
    k = sum(bool(r["failed"]) for r in rows)
    lo, hi = wilson_interval(k, n)
    ok_costs = [r["cost"] for r in rows if not r["failed"]]
    out: dict[str, Any] = {
        "n": n,
        "failures": k,
        "failure_rate": k / n if n else float("nan"),
        "failure_ci_low": lo,
        "failure_ci_high": hi,
        "mean_cost_success": float(np.mean(ok_costs)) if ok_costs else float("nan"),
        "mean_cost_all": float(np.mean([r["cost"] for r in rows])) if rows else float("nan"),
    }
    reasons: dict[str, int] = {}
    for r in rows:
        if r["failed"]:
            reasons[r["failure_reason"]] = reasons.get(r["failure_reason"], 0) + 1
    for reason, count in sorted(reasons.items()):
        out[f"failures_{reason}"] = count
    if rows and "ball_hit" in rows[0]:
        hits = [r for r in rows if r["ball_hit"]]
        delivered = [r["ball_delivered_kgmps"] for r in hits]
        out["ball_hits"] = len(hits)
        out["ball_hit_rate"] = len(hits) / n
        out["ball_delivered_median_kgmps"] = float(np.median(delivered)) if hits else float("nan")
        out["ball_delivered_mean_kgmps"] = float(np.mean(delivered)) if hits else float("nan")
        out["ball_incoming_mean_kgmps"] = float(np.mean([math.hypot(r["ix"], r["iy"]) for r in rows]))
    return out


def evaluate(policy_spec: str = "ip", n: int = 1000, seed: int = 0, protocol: ProtocolParameters | None = None,
             physics: str = "nominal", config: SimConfig | None = None, workers: int | None = None
             ) -> EvaluationResult:
    """Sample ``n`` cases with ``seed``, run them with the policy, summarise."""
    protocol = protocol or ProtocolParameters()
    config = config or SimConfig(physics=PhysicsVariant.named(physics))
    policy = make_policy(policy_spec)  # fail early on a bad spec, before starting workers
    if isinstance(policy, NullModelPolicy):
        policy.pool()  # built (and cached) once here: the workers read it instead of each building it
    cases = sample_cases(n, seed, protocol, GaitPattern(config.controller.gait))
    rows = run_cases(cases, policy_spec, config, workers)
    for r in rows:
        r["policy"] = policy_spec  # kept in cases.csv, so a reused baseline names itself
    return EvaluationResult(rows=rows, policy=policy_spec, seed=seed, protocol=protocol,
                            physics=config.physics.name, figures=summarise(rows))


def compare(rows: Sequence[dict[str, Any]], baseline_rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A policy against a baseline on the same cases (same seed and protocol; row i = case i in both).

    Figures: the failure-rate and cost ratios (policy / baseline), the two-proportion z-test of the
    failure rates (pooled, two-sided; what the issue's target names) and, because the cases are
    paired, McNemar's exact test on the discordant cases (``b``: only the baseline failed, ``c``: only
    the policy failed). A ratio or p-value that cannot be formed is NaN.
    """
    from scipy import stats

    rows, baseline_rows = list(rows), list(baseline_rows)
    if len(rows) != len(baseline_rows) or any(a["index"] != b["index"] or a["ix"] != b["ix"] or a["iy"] != b["iy"]
                                              for a, b in zip(rows, baseline_rows)):
        raise ValueError("compare() needs the same cases for both policies (same seed, protocol and count)")
    n = len(rows)
    f1 = np.array([bool(r["failed"]) for r in rows])
    f0 = np.array([bool(r["failed"]) for r in baseline_rows])
    k1, k0 = int(f1.sum()), int(f0.sum())
    out: dict[str, Any] = {"paired_cases": n}
    p1, p0 = (k1 / n, k0 / n) if n else (float("nan"), float("nan"))
    pooled = (k1 + k0) / (2 * n) if n else float("nan")
    se = math.sqrt(pooled * (1 - pooled) * 2 / n) if n and 0 < pooled < 1 else float("nan")
    z = (p1 - p0) / se if se == se and se > 0 else float("nan")
    out["failure_rate_ratio"] = p1 / p0 if p0 > 0 else float("nan")
    out["two_proportion_z"] = z
    out["two_proportion_p"] = float(math.erfc(abs(z) / math.sqrt(2))) if z == z else float("nan")
    b = int((f0 & ~f1).sum())
    c = int((f1 & ~f0).sum())
    out["mcnemar_only_baseline_failed"] = b
    out["mcnemar_only_policy_failed"] = c
    out["mcnemar_p"] = float(stats.binomtest(b, b + c, 0.5).pvalue) if b + c else 1.0
    both_ok = ~f0 & ~f1
    c1 = [r["cost"] for r, ok in zip(rows, both_ok) if ok]
    c0 = [r["cost"] for r, ok in zip(baseline_rows, both_ok) if ok]
    m1 = float(np.mean([r["cost"] for r in rows if not r["failed"]])) if (~f1).any() else float("nan")
    m0 = float(np.mean([r["cost"] for r in baseline_rows if not r["failed"]])) if (~f0).any() else float("nan")
    out["cost_ratio"] = m1 / m0 if m0 == m0 and m0 > 0 else float("nan")
    out["cost_ratio_both_survived"] = float(np.mean(c1) / np.mean(c0)) if c0 else float("nan")
    return out


def baseline_key(k: int) -> str:
    """The key prefix of the ``k``-th (1-based) policy of ``evaluate --baselines``: ``baseline{k}_``."""
    return f"baseline{k}_"


def compare_baselines(rows: Sequence[dict[str, Any]],
                      baselines: Sequence[tuple[str, Sequence[dict[str, Any]]]]) -> dict[str, Any]:
    """The policy (``rows``) against any number of baselines ``(name, rows)`` on the same cases: one flat
    block of keys per baseline, prefixed :func:`baseline_key` (``baseline1_policy``, ``baseline1_failure_rate``,
    ``baseline1_mcnemar_p``, ``baseline1_cost_ratio``, ...: its :func:`summarise` figures and its
    :func:`compare` figures against the policy), plus the cost over the cases every policy survived:
    ``all_survived_cases``, ``mean_cost_all_survived`` (the policy's) and per baseline
    ``<prefix>mean_cost_all_survived`` and ``<prefix>cost_ratio_all_survived`` (policy / baseline).
    ``ValueError`` when a baseline's cases are not the policy's."""
    out: dict[str, Any] = {"baselines": len(baselines)}
    ok = np.array([not r["failed"] for r in rows], dtype=bool)
    for name, brows in baselines:
        if len(brows) != len(rows):
            raise ValueError(f"{name}: {len(brows)} cases, the policy has {len(rows)}")
        ok &= np.array([not r["failed"] for r in brows], dtype=bool)

    def mean_ok(rs: Sequence[dict[str, Any]]) -> float:
        costs = [r["cost"] for r, keep in zip(rs, ok) if keep]
        return float(np.mean(costs)) if costs else float("nan")

    mine = mean_ok(rows)
    out["all_survived_cases"] = int(ok.sum())
    out["mean_cost_all_survived"] = mine
    for k, (name, brows) in enumerate(baselines, start=1):
        try:
            paired = compare(rows, brows)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
        theirs = mean_ok(brows)
        block = {"policy": name, **summarise(brows), **paired, "mean_cost_all_survived": theirs,
                 "cost_ratio_all_survived": mine / theirs if theirs == theirs and theirs > 0 else float("nan")}
        out.update({baseline_key(k) + key: v for key, v in block.items()})
    return out


def plot_fig5_pair(rows: Sequence[dict[str, Any]], baseline_rows: Sequence[dict[str, Any]],
                   path: str | os.PathLike[str], titles: tuple[str, str]) -> None:
    """Fig. 5 side by side: the baseline (left) and the policy (right) on the same cases."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.6), dpi=120, sharey=True)
    for ax, rs, title in zip(axes, (baseline_rows, rows), titles):
        _fig5_axes(ax, rs, title)
    _save_figure(fig, path)


def write_cases_csv(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str]) -> None:
    """One line per case (the case-by-case record two policies are compared on)."""
    import csv

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not rows:
        path.write_text("")
        return
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        writer.writeheader()
        writer.writerows(rows)


def read_cases_csv(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Rows written by :func:`write_cases_csv` (numbers as floats, ``index`` as int, ``failed`` as bool)."""
    import csv

    rows = []
    with Path(path).open(newline="") as fh:
        for rec in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in rec.items():
                if k in ("failed", "ball_hit"):
                    if v not in ("True", "False"):
                        raise ValueError(f"{path}: {k!r} must be True or False, got {v!r}")
                    row[k] = v == "True"
                elif k == "index":
                    row[k] = int(v)
                elif k in ("failure_reason", "policy"):
                    row[k] = v
                else:
                    row[k] = float(v)
            rows.append(row)
    if not rows or "index" not in rows[0]:
        raise ValueError(f"{path}: no case rows (expected the cases.csv of an evaluate run)")
    return rows


def _save_figure(fig: Any, path: str | os.PathLike[str]) -> None:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def _fig5_axes(ax: Any, rows: Sequence[dict[str, Any]], title: str) -> None:
    ix = np.array([r["ix"] for r in rows])
    iy = np.array([r["iy"] for r in rows])
    failed = np.array([bool(r["failed"]) for r in rows], dtype=bool)
    ax.scatter(ix[~failed], iy[~failed], s=10, c="tab:blue", marker="o", label=f"survived ({(~failed).sum()})")
    ax.scatter(ix[failed], iy[failed], s=16, c="tab:red", marker="x", label=f"failed ({failed.sum()})")
    ball = bool(rows) and "ball_hit" in rows[0]
    what = "ball momentum $p" if ball else "$I"
    ax.set_xlabel(f"{what}_x$ (heading) [kg m/s]")
    ax.set_ylabel(f"{what}_y$ (lateral) [kg m/s]")
    rate = failed.mean() * 100 if len(failed) else float("nan")
    ax.set_title(title or f"{'ball' if ball else 'impulse'} cases: failure rate {rate:.1f} %", fontsize=10)
    xmax = max(20.0, float(np.abs(ix).max()) if len(ix) else 20.0) * 1.05
    ymax = max(15.0, float(np.abs(iy).max()) if len(iy) else 15.0) * 1.03
    ax.set_xlim(-xmax, xmax)
    ax.set_ylim(-ymax if len(iy) and iy.min() < 0 else -0.03 * ymax, ymax)  # every direction: both halves
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, ncol=2, frameon=False)
    ax.grid(alpha=0.3)


def plot_fig5(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str], title: str = "") -> None:
    """The paper's Fig. 5: impulse I_x vs I_y, failed (red x) vs survived (blue o)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.6), dpi=120)
    _fig5_axes(ax, rows, title)
    _save_figure(fig, path)
