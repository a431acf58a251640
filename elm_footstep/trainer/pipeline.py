"""The whole offline trainer in one call: campaign → bags → dataset → OP-ELM → model files → summary.

:func:`train` is what ``elm-footstep train`` and the trainer node run. It writes, under the campaign
directory: ``campaign.json`` (the campaign and its progress), ``results/`` (one JSON per solved
case), ``bags/case_NNNNN/`` (rosbag2 MCAP bags), ``model.xml`` / ``model.slfn`` (with the card), the
paper's Fig. 3 and Fig. 2 (``fig3_training_data.png``, ``fig2_push_*.png``, :mod:`elm_footstep.figures`) and
``summary.json`` (every figure of the run, flat).
"""
from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from .campaign import (BAGS_DIR, MANIFEST, CampaignSummary, SchedulerTLS, atomic_write_json, make_executor,
                       run_campaign)
from .dataset import build_dataset
from .fit import fit_model
from .presets import TrainerPreset
from ..opelm import load_model
from ..policies import stance_name

logger = logging.getLogger(__name__)


def quick_evaluation(model_path: Path, n: int, seed: int = 0, protocol: Any = None,
                     robot: str = "starleth") -> dict[str, float]:
    """Both policies (IP rule, the model through ``SLFNFootholdPolicy``) on the same ``n`` cases of
    ``protocol`` (default: the robot's) on ``robot``."""
    from elm_footstep.evaluation import summarise
    from elm_footstep.policies import load_policy
    from elm_footstep.protocol import protocol_for, sample_cases
    from sim_bridge import InvertedPendulumPolicy, Simulation
    from sim_bridge.config import sim_config_for

    cases = sample_cases(n, seed, protocol if protocol is not None else protocol_for(robot))
    sim = Simulation(sim_config_for(robot))
    out: dict[str, float] = {}
    for name, policy in (("ip", InvertedPendulumPolicy()), ("learned", load_policy(model_path))):
        sim.policy = policy
        rows = []
        for c in cases:
            r = sim.run(c)
            rows.append({"failed": r.failed, "cost": r.cost, "failure_reason": r.failure_reason or ""})
        s = summarise(rows)
        out.update({f"eval_{name}_failure_rate": float(s["failure_rate"]),
                    f"eval_{name}_mean_cost_success": float(s["mean_cost_success"])})
    out["eval_cases"] = float(n)
    out["eval_seed"] = float(seed)
    return out


def base_description(preset: TrainerPreset) -> str:
    """The policy a campaign's corrections were optimised around, in words (the model card's ``base_policy``)."""
    if preset.base_model:
        what = f"the learned policy {preset.base_model}"
    elif preset.base_gain != TrainerPreset.base_gain:
        what = f"the IP rule with k_fb {preset.base_gain[0]:g} forward and {preset.base_gain[1]:g} lateral"
    else:
        what = "the IP rule"
    front, hind = preset.base_forward_m
    moves = []
    if preset.base_outward_m:
        moves.append(f"{preset.base_outward_m:g} m outward")
    if front or hind:
        moves.append(f"{front:g} m (fore legs) and {hind:g} m (hind legs) forward")
    if moves:
        what += " with every foothold " + " and ".join(moves)
    return what


def base_correction_rule(preset: TrainerPreset) -> str:
    """The rule a ``base_correction`` target is measured from (an ``ip-stance`` name): the preset's base
    rule, or around a learned policy (``base_model``) the rule that model's card names (``base_rule``):
    a campaign around a model of corrections to a rule then teaches its network the whole correction
    to the same rule (the base model's, scaled by its card's gain, plus the case's). ``ValueError`` when
    the base model's card names none."""
    if not preset.base_model:
        return stance_name(preset.base_rule_numbers())
    try:
        card = load_model(preset.base_model).card
    except (OSError, ValueError) as exc:
        raise ValueError(f"preset {preset.name!r}: target base_correction reads the base rule from base_model "
                         f"{preset.base_model!r}, which cannot be read: {exc}") from None
    rule = str(card.get("base_rule") or "")
    if card.get("target") != "base_correction" or not rule:
        raise ValueError(f"preset {preset.name!r}: target base_correction around base_model {preset.base_model!r} "
                         f"needs a model of corrections to a base rule (its card: target "
                         f"{card.get('target', 'foothold')!r}, base_rule {rule or 'none'!r})")
    return rule


def _campaign_preset(campaign_dir: Path) -> TrainerPreset | None:
    """An earlier campaign's preset, from its manifest (None when unreadable)."""
    try:
        values = json.loads((campaign_dir / MANIFEST).read_text())["preset"]
        return TrainerPreset.from_mapping(values.get("name", "custom"), {k: v for k, v in values.items() if k != "name"})
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _rounds_of_one_rule(preset: TrainerPreset, rule: str, other: TrainerPreset) -> str:
    """``rule`` (:func:`base_correction_rule` of ``preset``) when an earlier campaign ``other`` measures its
    ``base_correction`` targets from it too, both around learned policies ('' when not: another target, a base
    rule, an unreadable base model or another rule): their bags then teach, each, the whole correction its own
    policy applied plus its cases' -- DAgger-style rounds, whose bags are fitted together by design."""
    if not (preset.base_model and other.base_model and preset.target == other.target == "base_correction"):
        return ""
    try:
        return rule if base_correction_rule(other) == rule else ""
    except ValueError:
        return ""


def _write_figures(root: Path, model_path: Path) -> str:
    """The paper's Fig. 3 and Fig. 2 next to the model (:mod:`elm_footstep.figures`); a figure that cannot be
    made is logged, never fails the training run. Returns the written paths, '; '-joined."""
    from elm_footstep.figures import write_campaign_figures

    try:
        done = write_campaign_figures(root, model_path=model_path)
    except Exception as exc:  # noqa: BLE001 - the model is saved; the figures are extra
        logger.warning("the campaign figures were not written: %s", exc)
        return ""
    return "; ".join(p.name for p in done.paths)


def train(preset: TrainerPreset, out: str | os.PathLike[str], seed: int = 1, workers: int = 0,
          scheduler: str = "", command: str = "", progress: Callable[[dict[str, Any]], None] | None = None,
          mp_context: Any = None, extra_campaigns: Sequence[str | os.PathLike[str]] = (),
          tls: SchedulerTLS | None = None) -> dict[str, Any]:
    """Run or resume the campaign, build the dataset, fit and save the model; returns the flat summary.

    ``extra_campaigns``: directories of earlier campaigns whose bags join the dataset (their held-out
    split included), e.g. the IP-rule campaign a campaign around its model (``base_model``) refines.
    ``tls``: certificates for a ``tls://`` scheduler (:func:`~elm_footstep.trainer.campaign.scheduler_security`).
    """
    t0 = time.perf_counter()
    root = Path(out)
    # a base model whose card names no rule fails here, not after its campaign
    rule = base_correction_rule(preset) if preset.target == "base_correction" else ""
    executor, close = make_executor(workers, scheduler, mp_context, tls)
    try:
        camp: CampaignSummary = run_campaign(root, preset, seed, executor, progress=progress, command=command)
    finally:
        close()
    summary: dict[str, Any] = {"preset": preset.name, "seed": seed, "command": command,
                               "scheduler": scheduler or "local", "workers": workers or (os.cpu_count() or 1)}
    summary.update({f"campaign_{k}": v for k, v in camp.figures().items()})
    t_data = time.perf_counter()
    base = base_description(preset)
    for d in map(Path, extra_campaigns):
        other = _campaign_preset(d)
        other_base = None if other is None else base_description(other)
        if other_base is None or other_base == base:
            continue
        if _rounds_of_one_rule(preset, rule, other):
            logger.info("%s was optimised around %s, this campaign around %s: both bags' targets are the whole "
                        "correction to %s their policies applied (DAgger-style rounds, fitted together)",
                        d, other_base, base, rule)
        else:
            logger.warning("%s was optimised around %s, this campaign around %s: the swings the corrections "
                           "did not touch follow different footholds in the two", d, other_base, base)
    bags = []
    for d in (root, *map(Path, extra_campaigns)):
        if not (d / BAGS_DIR).is_dir():
            raise FileNotFoundError(f"{d} holds no campaign bags ({d / BAGS_DIR} is missing)")
        bags += sorted(p for p in (d / BAGS_DIR).iterdir() if p.is_dir() and p.name.startswith("case_"))
    data = build_dataset(bags, preset.sparsify_threshold, preset.test_fraction, seed, preset.use_failed_cases,
                         preset.target, rule,
                         workers=workers or (os.cpu_count() or 1), mp_context=mp_context,
                         average_targets=preset.sparsify_average)
    summary["dataset_s"] = time.perf_counter() - t_data
    summary.update({f"dataset_{k}": v for k, v in data.figures().items()})
    summary["dataset_skipped"] = "; ".join(f"{p.name}: {why}" for p, why in data.skipped)
    # this campaign's bags by name, an earlier campaign's (--with-bags) by path: names repeat across campaigns
    summary["dataset_test_bag_names"] = "; ".join(p.name if p.parent.parent == root else str(p)
                                                  for p in data.test_bags)
    summary["dataset_damaged"] = "; ".join(f"{p.name}: {why}" for p, why in data.damaged)
    # the directories as the command named them (the card travels with the model, the machine does not)
    card = {"campaign": f"{root} (preset {preset.name}, seed {seed}, {camp.n_cases} cases)"
                        + "".join(f" + bags of {Path(d)}" for d in extra_campaigns),
            "command": command, "pool_linear_sigmoid": f"12 linear + {preset.n_sigmoid} sigmoid",
            "base_policy": base, "robot": preset.robot, **preset.quiet_card()}
    fit = fit_model(data, preset, root, seed, card_extra=card)
    summary.update({"fit_s": fit.fit_s, "test_rmse_mm": fit.test_rmse_mm, "test_mean_error_mm": fit.test_mean_error_mm,
                    "train_rmse_mm": fit.train_rmse_mm, "model_kernels": fit.n_kernels,
                    "model_xml": str(fit.xml_path), "model_binary": str(fit.binary_path),
                    "model_xml_bytes": fit.xml_path.stat().st_size})
    summary["figures"] = _write_figures(root, fit.binary_path)
    if preset.eval_cases > 0:
        summary.update(quick_evaluation(fit.xml_path, preset.eval_cases, protocol=preset.protocol, robot=preset.robot))
    summary["total_wall_s"] = time.perf_counter() - t0
    atomic_write_json(root / "summary.json", {k: (float(v) if isinstance(v, np.floating) else v)
                                              for k, v in summary.items()})
    return summary
