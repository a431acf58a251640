"""Optimisation quality: can a campaign teach anything? The trainer's per-case optimisation, measured.

Runs :func:`elm_footstep.trainer.campaign.solve_case` (CMA-ES on the base footholds' corrections,
prune, the full-window check; no bag) on ``--cases`` push cases of ``--seed`` drawn from the preset's
protocol (a preset's ``undisturbed_cases`` are left out), each case cold (from the base policy, no warm start: the optimiser alone is measured) and
``--optimiser-seeds`` times: the case stays fixed and only the optimiser's seed changes (the task's
``seed``; CMA-ES is seeded with ``seed * 100003 + index``, optimiser seeds 1..K).

Seeds: the campaigns use 1-9 and 21-23 (training and the base-rule grids), the evaluations 0 and 7;
the default 31 is none of them.

Figures, per setting (the first setting's keys plain, the others' as ``setting2_...``):
- ``median_cost_reduction``: median over all optimisations of (base cost - optimised cost) / base
  cost, eq. (9) over the full window (failure penalty included).
- ``median_objective_reduction``: the same for what the optimiser minimises: the objective over the
  optimisation window (eq. (9) on the robust copies, plus the correction penalty; after pruning).
- ``rescue_rate``: of the optimisations of cases the base policy fails, the fraction whose optimum
  survives (``base_failures``: those cases; NaN when there are none).
- ``repeatability_ratio``: sqrt(mean over cases and coordinates of the sample variance across the
  optimiser seeds) / sqrt(mean over all optima of the squared corrections): 0 = every seed finds the
  same correction, 1 = the spread across seeds is as large as the corrections (the optimum is noise).
  ``repeatability_ratio_vector1`` ...: the same for each correction vector alone (vector 1: the first
  corrected swing event).
- ``neighbour_consistency``: mean cosine similarity between a case's optimum and the optimum of its
  nearest neighbour (among the bench's cases, in the campaign's warm-start key space
  ``CampaignCase.key``), minus the mean cosine similarity over all pairs of cases, per optimiser seed
  and averaged over the seeds (optima that are all zero left out): > 0 when nearby cases want similar
  corrections, 0 when neighbours agree no better than random pairs. ``neighbour_cosine`` and
  ``random_pair_cosine`` are its two terms.
- ``rollouts_per_case``: mean rollouts of one optimisation (all of the task's rollouts).
- ``restarts_per_case``: mean CMA-ES restarts of one optimisation (preset ``restarts``: new searches
  after a stall).

Settings: ``--preset`` repeated (or a comma list), and ``--set KEY=VALUE`` (repeatable: one more
setting, the first preset with these values, e.g. ``--set max_evals=300``; ``protocol.KEY`` for the
protocol). The settings are printed side by side with the figures.
"""
from __future__ import annotations

import argparse
import math
from typing import Any, Sequence

#: Preset fields printed for every setting (any field that differs between settings is printed too).
SHOWN_FIELDS: tuple[str, ...] = (
    "n_events", "events_before_impact", "correction_bound_m", "correction_penalty", "prune_tolerance",
    "opt_duration_s", "popsize", "max_evals", "patience_generations", "min_improvement", "sigma_cold_m",
    "protocol.impulse_scale", "protocol.duration_s")
DEFAULT_SEED = 31


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", help="write the figures to this JSON file")
    parser.add_argument("--cases", type=int, default=30, help="cases optimised (default 30)")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED,
                        help=f"case seed (default {DEFAULT_SEED}; campaigns use 1-9 and 21-23, evaluations 0 and 7)")
    parser.add_argument("--preset", action="append", default=None,
                        help="preset of config/trainer.yaml (repeatable or a comma list; default medium_tuned)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                        help="one more setting: the first preset with KEY=VALUE (repeatable; protocol.KEY for the "
                             "protocol), e.g. max_evals=300")
    parser.add_argument("--optimiser-seeds", type=int, default=3, help="optimisations per case (default 3)")
    parser.add_argument("--workers", type=int, default=0, help="processes (default: all cores)")
    parser.add_argument("--config", default=None, help="presets file (default: config/trainer.yaml)")


def settings(names: Sequence[str], overrides: Sequence[str], config: str | None = None) -> list[Any]:
    """The presets named (comma lists split), plus the first one with ``overrides`` when there are any."""
    import yaml

    from elm_footstep.trainer import TrainerPreset, load_preset

    presets = [load_preset(n.strip(), config) for item in names for n in item.split(",") if n.strip()]
    if not presets:
        raise ValueError("no preset named")
    if overrides:
        flat = presets[0].flat()
        for item in overrides:
            key, sep, value = item.partition("=")
            if not sep or not key.strip():
                raise ValueError(f"--set wants KEY=VALUE, got {item!r}")
            if key.strip() not in flat:
                raise ValueError(f"--set: unknown key {key.strip()!r} (known: {', '.join(sorted(flat))})")
            flat[key.strip()] = yaml.safe_load(value)
        presets.append(TrainerPreset.from_mapping(f"{presets[0].name}+" + ",".join(overrides), flat))
    return presets


def _cosine_pairs(X: Any, pairs: Sequence[tuple[int, int]]) -> float:
    """Mean cosine similarity of the rows of ``X`` over ``pairs`` (pairs with a zero row left out)."""
    import numpy as np

    norms = np.linalg.norm(X, axis=1)
    sims = [float(X[i] @ X[j] / (norms[i] * norms[j])) for i, j in pairs if norms[i] > 0 and norms[j] > 0]
    return float(np.mean(sims)) if sims else float("nan")


def quality_figures(results: list[list[Any]], keys: Any) -> dict[str, float]:
    """The figures (module docstring) of ``results[case][optimiser seed]`` (CaseResult) and the cases' keys
    (an array, one row per case)."""
    import numpy as np

    runs = [r for per_case in results for r in per_case]
    reduction = [(r.ip_cost - r.cost) / r.ip_cost for r in runs if r.ip_cost > 0 and math.isfinite(r.ip_cost)]
    objective = [(r.ip_cost_opt - r.best_cost_opt) / r.ip_cost_opt for r in runs
                 if r.ip_cost_opt > 0 and math.isfinite(r.ip_cost_opt) and math.isfinite(r.best_cost_opt)]
    base_failed = [r for r in runs if r.ip_failed]
    optima = np.array([[np.asarray(r.corrections, dtype=float).ravel() for r in per_case] for per_case in results])
    n_cases, n_seeds, _dim = optima.shape
    rms = float(np.sqrt(np.mean(optima ** 2)))
    spread = float(np.sqrt(np.mean(optima.var(axis=1, ddof=1)))) if n_seeds > 1 else float("nan")
    nn_cos, rand_cos = [], []
    if n_cases > 1:
        dist = np.linalg.norm(keys[:, None, :] - keys[None, :, :], axis=2)
        np.fill_diagonal(dist, np.inf)
        nearest = [(i, int(np.argmin(dist[i]))) for i in range(n_cases)]
        every = [(i, j) for i in range(n_cases) for j in range(n_cases) if i != j]
        for s in range(n_seeds):
            nn_cos.append(_cosine_pairs(optima[:, s], nearest))
            rand_cos.append(_cosine_pairs(optima[:, s], every))
    nn = float(np.nanmean(nn_cos)) if nn_cos and not np.all(np.isnan(nn_cos)) else float("nan")
    rand = float(np.nanmean(rand_cos)) if rand_cos and not np.all(np.isnan(rand_cos)) else float("nan")
    # the same ratio per correction vector (swing event k after the first corrected one: 2 coordinates each)
    by_vector = {}
    if n_seeds > 1:
        var = optima.var(axis=1, ddof=1).reshape(n_cases, -1, 2)
        sq = (optima ** 2).reshape(n_cases, n_seeds, -1, 2)
        for k in range(var.shape[1]):
            denom = float(np.sqrt(np.mean(sq[:, :, k])))
            by_vector[f"repeatability_ratio_vector{k + 1}"] = (float(np.sqrt(np.mean(var[:, k]))) / denom
                                                              if denom > 0 else float("nan"))
    return {
        "median_cost_reduction": float(np.median(reduction)) if reduction else float("nan"),
        "median_objective_reduction": float(np.median(objective)) if objective else float("nan"),
        "median_base_cost": float(np.median([r.ip_cost for r in runs])),
        "median_optimised_cost": float(np.median([r.cost for r in runs])),
        "base_failures": float(sum(per_case[0].ip_failed for per_case in results)),
        "optimised_failures": float(sum(r.failed for r in runs)) / n_seeds,
        "rescue_rate": (sum(not r.failed for r in base_failed) / len(base_failed)) if base_failed else float("nan"),
        "repeatability_ratio": spread / rms if rms > 0 else float("nan"),
        **by_vector,
        "correction_rms_m": rms,
        "correction_spread_rms_m": spread,
        "zero_optima": float(sum(not np.any(o) for o in optima.reshape(-1, optima.shape[2]))) / len(runs),
        "neighbour_consistency": nn - rand,
        "neighbour_cosine": nn,
        "random_pair_cosine": rand,
        "rollouts_per_case": float(np.mean([r.rollouts for r in runs])),
        "restarts_per_case": float(np.mean([r.restarts for r in runs])),
        "evaluations_median": float(np.median([r.evaluations for r in runs])),
        "case_optimisation_s_median": float(np.median([r.wall_s for r in runs])),
    }


def _setting_value(preset: Any, key: str) -> str:
    from elm_footstep.policies import preset_base_name

    if key == "base":
        return preset_base_name(preset)
    v = preset.flat()[key]
    return f"{v:g}" if isinstance(v, float) else str(v)


def run(args: argparse.Namespace) -> int:
    import logging
    import os
    import tempfile
    from concurrent.futures import ProcessPoolExecutor
    from dataclasses import replace

    import numpy as np

    from elm_footstep.report import format_table, write_json
    from elm_footstep.trainer.campaign import CaseTask, sample_campaign, solve_case

    log = logging.getLogger("elm_footstep.bench.optimise")
    try:
        presets = settings(args.preset or ["medium_tuned"], args.overrides, args.config)
    except (ValueError, FileNotFoundError) as exc:
        print(f"bench optimise: {exc}")
        return 2
    if args.cases < 1 or args.optimiser_seeds < 1:
        print("bench optimise: --cases and --optimiser-seeds must be >= 1")
        return 2
    seeds = list(range(1, args.optimiser_seeds + 1))
    workers = args.workers or os.cpu_count() or 1
    all_figures: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="optimise_bench_") as tmp, \
            ProcessPoolExecutor(max_workers=workers) as pool:
        for preset in presets:
            cases = sample_campaign(replace(preset, n_cases=args.cases, undisturbed_cases=0), args.seed)
            tasks = [CaseTask(tmp, c.index, c.case, preset, s, None, record_bag=False) for c in cases for s in seeds]
            log.info("%s: %d cases x %d optimiser seeds = %d optimisations on %d workers", preset.name, len(cases),
                     len(seeds), len(tasks), workers)
            flat = list(pool.map(solve_case, tasks))
            results = [flat[i * len(seeds):(i + 1) * len(seeds)] for i in range(len(cases))]
            keys = np.array([c.key(preset) for c in cases])
            all_figures.append(quality_figures(results, keys))
    differing = [k for k in presets[0].flat() if len({_setting_value(p, k) for p in presets}) > 1]
    shown = ["base", *SHOWN_FIELDS, *[k for k in differing if k not in SHOWN_FIELDS]]
    rows = [(k, *(_setting_value(p, k) for p in presets)) for k in shown]
    figure_keys = list(dict.fromkeys(k for f in all_figures for k in f))  # settings may differ in n_events
    rows += [(k, *(f"{f.get(k, float('nan')):.4g}" for f in all_figures)) for k in figure_keys]
    print(f"{args.cases} cases of seed {args.seed}, {len(seeds)} optimiser seeds each, cold starts")
    print(format_table(rows, ("setting / figure", *(p.name for p in presets))))
    figures: dict[str, Any] = {"cases": args.cases, "seed": args.seed, "optimiser_seeds": len(seeds),
                               "settings": len(presets)}
    for n, (preset, fig) in enumerate(zip(presets, all_figures), start=1):
        prefix = "" if n == 1 else f"setting{n}_"
        figures[f"{prefix}preset"] = preset.name
        figures.update({f"{prefix}{k}": v for k, v in fig.items()})
        if n > 1:
            figures.update({f"{prefix}preset_{k}": presets[n - 1].flat()[k] for k in differing
                            if not isinstance(presets[n - 1].flat()[k], list)})
    write_json(args.json, figures)
    return 0
