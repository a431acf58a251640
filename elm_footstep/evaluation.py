"""The paper's impulse benchmark (Hwangbo et al., Sec. IV-D): sample cases, run them, summarise.

A case: a command drawn uniformly from the training command range (default v_x in [0, 0.6] m/s,
omega_z in [-0.3, 0.3] rad/s), an impulse I_x ~ U(-20, 20), I_y ~ U(0, 15) kg m/s on the torso
(heading frame, sim_bridge.disturbances' one definition) at a uniformly random time within one gait
cycle after the warm-up, then 5 s of trotting. Cases come from ``numpy.random.default_rng(seed)``
in a fixed order, so the same seed gives the same cases and two policies can be compared case by
case. Cases run in parallel in a ``concurrent.futures`` process pool (any Executor works); each
worker builds its Simulation and policy once.

Calibration (``impulse_scale``): on the paper's protocol the simulated StarlETH under the IP rule
fails 1.4 % of 1,000 impulses (95 % CI 0.8-2.3 %; seed 0), against 29.3 % for the real robot's
model in the paper: it is markedly more robust. Checked causes: the impulse window (10 ms force at
the CoM delivers the full momentum; the ground cannot resist 2 kN), actuator limits (a 5 ms SEA
torque lag and a 12 rad/s torque-speed envelope were added, estimates; they change the failure rate
by about a percentage point) and the failure thresholds (failures are collapses: "low_height").
The remaining difference is sensing: the simulated controller feeds the true torso and hip
velocities into the IP rule, the real one fed its state estimator's. The IP rule on a delayed,
erroneous velocity estimate (``--policy ip-estimated:DELAY_MS:ERROR_MPS``,
:class:`sim_bridge.footholds.EstimatedStateIPPolicy`) on the paper's protocol (x1, 300 cases, seed 0):
exact 1.3 %, 20 ms late 1.7 %, 20 ms and 0.1 m/s error 6.0 %, 40 ms and 0.15 m/s 12.7 %
(9.4-16.9 %), 40 ms and 0.25 m/s 42.7 % (37.2-48.3 %) -- an estimator within these bounds alone
accounts for the paper's 29.3 %. Rather than degrade the controller's
sensing (whose real figures we do not know), the benchmark keeps the paper's distribution *shape*
and scales the impulses: x2.5 gives 18.4 % (16.1-20.9 %), x3 gives 28.0 % (25.3-30.9 %, the paper's
29.3 % inside) -- the calibrated protocol is ``impulse_scale=3``. Always report the x1 figure
alongside.
"""
from __future__ import annotations

import logging
import math
import os
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from sim_bridge import (Case, EstimatedStateIPPolicy, FootholdPolicy, Impulse, InvertedPendulumPolicy,
                        RandomCorrectionIPPolicy, SimConfig, Simulation, StanceOffsetPolicy,
                        stance_rule)
from sim_bridge.gait import GaitPattern
from sim_bridge.simulation import PhysicsVariant

logger = logging.getLogger(__name__)


def _ip_rule(gain: float, clamp_m: float) -> InvertedPendulumPolicy:
    if not (math.isfinite(gain) and math.isfinite(clamp_m) and clamp_m > 0):
        raise ValueError((gain, clamp_m))
    return InvertedPendulumPolicy(feedback_gain=gain, clamp_m=clamp_m)


#: The IP-rule family of policy names, ``NAME:NUMBER:...``: NAME -> (how many numbers it takes, usage,
#: the builder given those numbers).
_IP_SPECS: dict[str, tuple[tuple[int, ...], str, Any]] = {
    "ip": ((2,), "ip:GAIN:CLAMP_M, e.g. ip:1.1:0.25 (the default rule)", _ip_rule),
    "ip-random": ((1,), "ip-random:SIGMA_M, e.g. ip-random:0.03", lambda sigma: RandomCorrectionIPPolicy(sigma_m=sigma)),
    "ip-wide": ((1, 3), "ip-wide:OUTWARD_M or ip-wide:OUTWARD_M:GAIN:CLAMP_M, e.g. ip-wide:0.05",
                lambda outward, *rule: StanceOffsetPolicy(outward, base=_ip_rule(*rule) if rule else None)),
    "ip-stance": ((5,), "ip-stance:OUTWARD_M:FORWARD_FRONT_M:FORWARD_HIND_M:GAIN_X:GAIN_Y, e.g. "
                  "ip-stance:0.18:0.015:-0.025:0.9:0.85",
                  stance_rule),
    "ip-estimated": ((0, 2), "ip-estimated:DELAY_MS:ERROR_MPS, e.g. ip-estimated:40:0.15",
                     lambda delay_ms=20.0, error_mps=0.1: EstimatedStateIPPolicy(delay_s=delay_ms / 1000.0,
                                                                                 error_mps=error_mps)),
}


def make_policy(spec: str) -> FootholdPolicy:
    """The foothold policy named by ``spec``: ``"ip"`` = the IP rule (the controller's default),
    ``"ip:GAIN:CLAMP_M"`` = the IP rule with another feedback gain k_fb and clamp (a baseline study),
    ``"ip-random:SIGMA_M"`` = the IP rule plus a random correction per swing (the null model of a
    learned correction, :class:`sim_bridge.footholds.RandomCorrectionIPPolicy`), ``"ip-wide:OUTWARD_M[:GAIN:CLAMP_M]"`` =
    the IP rule with every foothold moved outward (a wider stance, :class:`~sim_bridge.footholds.StanceOffsetPolicy`),
    ``"ip-stance:OUTWARD_M:FORWARD_FRONT_M:FORWARD_HIND_M:GAIN_X:GAIN_Y"`` = the same with the fore and
    hind footholds also moved forward and the rule's forward / lateral feedback gains set (a tuned base),
    ``"ip-estimated:DELAY_MS:ERROR_MPS"`` = the IP rule on a delayed, erroneous velocity estimate
    (:class:`sim_bridge.footholds.EstimatedStateIPPolicy`; the calibration study), ``"ip-base:PRESET"``
    = the base policy a trainer preset's campaign optimises its corrections around (its gains and
    stance offsets, ``config/trainer.yaml``; :func:`elm_footstep.trainer.campaign.base_policy`), or the
    path of an SLFN model file (``.xml`` / ``.slfn``) = the learned policy.

    This is the one place a command-line policy name is resolved.
    """
    name = spec.strip()
    if name.lower() in ("ip", "inverted-pendulum", "inverted_pendulum"):
        return InvertedPendulumPolicy()
    head, *args = name.split(":")
    if head.lower() == "ip-base":
        if len(args) != 1 or not args[0]:
            raise ValueError(f"bad policy {spec!r}: use ip-base:PRESET, e.g. ip-base:medium_wide")
        from .trainer.campaign import base_policy
        from .trainer.presets import load_preset

        return base_policy(load_preset(args[0]))  # an unknown preset: ValueError naming the known ones
    family = _IP_SPECS.get(head.lower())
    if family is not None:
        counts, usage, build = family
        try:
            if len(args) not in counts:
                raise ValueError(args)
            return build(*(float(a) for a in args))  # the policies' own range checks raise ValueError too
        except ValueError:
            raise ValueError(f"bad policy {spec!r}: use {usage}") from None
    path = Path(name)
    if path.suffix.lower() in (".xml", ".slfn", ".bin") or path.exists():
        from .policy import load_policy

        return load_policy(path)  # ModelFileError names the file and the fault
    raise ValueError(f"unknown foothold policy {spec!r}: use 'ip' (the inverted-pendulum rule) or a model file path")


@dataclass(frozen=True)
class ProtocolParameters:
    """The impulse protocol; defaults are the paper's."""

    vx_range_mps: tuple[float, float] = (0.0, 0.6)
    wz_range_radps: tuple[float, float] = (-0.3, 0.3)
    ix_range_nsec: tuple[float, float] = (-20.0, 20.0)
    iy_range_nsec: tuple[float, float] = (0.0, 15.0)
    impulse_duration_s: float = 0.01
    #: Multiplies both impulse ranges: 1 = the paper's protocol; > 1 is the calibration used when the
    #: simulated robot is more robust than the real one was (see the evaluate command's report).
    impulse_scale: float = 1.0
    warmup_s: float = 2.0
    duration_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("vx_range_mps", "wz_range_radps", "ix_range_nsec", "iy_range_nsec"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be a finite (low, high) pair with low <= high, got {(lo, hi)}")
        if not (math.isfinite(self.impulse_scale) and self.impulse_scale >= 0.0):
            raise ValueError("impulse_scale must be finite and >= 0")


def sample_cases(n: int, seed: int, protocol: ProtocolParameters | None = None,
                 gait: GaitPattern | None = None) -> list[Case]:
    """``n`` impulse cases, deterministic in ``seed`` (case i does not depend on n)."""
    if n < 0:
        raise ValueError("n must be >= 0")
    p = protocol or ProtocolParameters()
    gait = gait or GaitPattern()
    rng = np.random.default_rng(seed)
    u = rng.random((n, 5))  # one row per case, drawn in a fixed order
    cases = []
    for row in u:
        vx = p.vx_range_mps[0] + row[0] * (p.vx_range_mps[1] - p.vx_range_mps[0])
        wz = p.wz_range_radps[0] + row[1] * (p.wz_range_radps[1] - p.wz_range_radps[0])
        ix = p.impulse_scale * (p.ix_range_nsec[0] + row[2] * (p.ix_range_nsec[1] - p.ix_range_nsec[0]))
        iy = p.impulse_scale * (p.iy_range_nsec[0] + row[3] * (p.iy_range_nsec[1] - p.iy_range_nsec[0]))
        t_imp = p.warmup_s + row[4] * gait.cycle_duration_s(vx)  # a random time in the gait cycle
        cases.append(Case(command=(float(vx), 0.0, float(wz)),
                          impulse=Impulse(float(ix), float(iy), float(t_imp), p.impulse_duration_s),
                          warmup_s=p.warmup_s, duration_s=p.duration_s))
    return cases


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
_WORKER: dict[str, Any] = {}


def _init_worker(policy_spec: str, config: SimConfig) -> None:
    _WORKER["sim"] = Simulation(config, make_policy(policy_spec))


def _run_one(item: tuple[int, Case]) -> dict[str, Any]:
    index, case = item
    sim: Simulation = _WORKER["sim"]
    res = sim.run(case)
    imp = case.impulse
    return {"index": index, "vx": case.command[0], "wz": case.command[2],
            "ix": imp.ix_nsec if imp else 0.0, "iy": imp.iy_nsec if imp else 0.0,
            "impulse_time_s": imp.time_s if imp else float("nan"),
            "impulse_phase": res.impulse_cycle_phase if res.impulse_cycle_phase is not None else float("nan"),
            "failed": res.failed, "failure_reason": res.failure_reason or "",
            "failure_time_s": res.failure_time_s if res.failure_time_s is not None else float("nan"),
            "cost": res.cost, "wall_s": res.wall_time_s, "sim_s": res.sim_time_s,
            **{f"cost_{k}": v for k, v in res.cost_terms.items()}}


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

    With ``executor`` given, its workers must be able to import this module; each task then builds
    its own Simulation (slower). Otherwise a local process pool of ``workers`` processes is used.
    """
    config = config or SimConfig()
    items = list(enumerate(cases))
    if executor is not None:
        rows = list(executor.map(_run_standalone, [(policy_spec, config, it) for it in items]))
    elif (workers or 0) == 1:
        _init_worker(policy_spec, config)
        rows = [_run_one(it) for it in items]
    else:
        n = workers or os.cpu_count() or 1
        chunk = max(1, len(items) // (n * 8))
        rows = []
        step = max(1, len(items) // 10)
        with ProcessPoolExecutor(max_workers=n, initializer=_init_worker, initargs=(policy_spec, config)) as pool:
            for row in pool.map(_run_one, items, chunksize=chunk):
                rows.append(row)
                if len(rows) % step == 0:
                    done = sum(r["failed"] for r in rows)
                    logger.info("%d / %d cases, %d failed so far", len(rows), len(items), done)
    return sorted(rows, key=lambda r: r["index"])


def _run_standalone(arg: tuple[str, SimConfig, tuple[int, Case]]) -> dict[str, Any]:
    policy_spec, config, item = arg
    if _WORKER.get("key") != (policy_spec, id(config)):
        _init_worker(policy_spec, config)
        _WORKER["key"] = (policy_spec, id(config))
    return _run_one(item)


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
    return out


def evaluate(policy_spec: str = "ip", n: int = 1000, seed: int = 0, protocol: ProtocolParameters | None = None,
             physics: str = "nominal", config: SimConfig | None = None, workers: int | None = None
             ) -> EvaluationResult:
    """Sample ``n`` cases with ``seed``, run them with the policy, summarise."""
    protocol = protocol or ProtocolParameters()
    config = config or SimConfig(physics=PhysicsVariant.named(physics))
    make_policy(policy_spec)  # fail early on a bad spec, before starting workers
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
                if k == "failed":
                    if v not in ("True", "False"):
                        raise ValueError(f"{path}: 'failed' must be True or False, got {v!r}")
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
    ax.set_xlabel("$I_x$ (heading) [kg m/s]")
    ax.set_ylabel("$I_y$ (lateral) [kg m/s]")
    rate = failed.mean() * 100 if len(failed) else float("nan")
    ax.set_title(title or f"impulse cases: failure rate {rate:.1f} %", fontsize=10)
    xmax = max(20.0, float(np.abs(ix).max()) if len(ix) else 20.0) * 1.05
    ymax = max(15.0, float(iy.max()) if len(iy) else 15.0) * 1.03
    ax.set_xlim(-xmax, xmax)
    ax.set_ylim(-0.03 * ymax, ymax)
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


def protocol_figures(protocol: ProtocolParameters) -> dict[str, Any]:
    """The protocol's parameters as flat figures (for the JSON)."""
    flat: dict[str, Any] = {}
    for k, v in asdict(protocol).items():
        if isinstance(v, tuple):
            flat[f"{k}_low"], flat[f"{k}_high"] = v
        else:
            flat[k] = v
    return flat
