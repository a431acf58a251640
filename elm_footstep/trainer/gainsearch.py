"""The gain a correction model's outputs are applied with, chosen on push cases of a tuning seed.

A model of corrections (``target: base_correction`` / ``ip_correction``) regresses the per-case optima of a
campaign. Those optima are under-optimised (a few hundred rollouts from a warm start near no correction,
so each is pulled towards it) and they disagree between cases the 12 features cannot tell apart, so their
regression is too timid: its direction is learned, its size is not. One number, the card's
``correction_gain`` (:func:`elm_footstep.policy.card_correction_gain`), scales every output; it is chosen
here as any population-level setting is (the base rule by ``tune-base``): on cases of a tuning seed, never
on an evaluation seed.

Each candidate is a copy of the model whose card names its gain (and, with ``quiet_gate``, the gate that
hands over from a quiet rule, where the robot is not disturbed, to base plus gained corrections: the card's
``quiet_rule`` / ``quiet_gate_mps``; the quiet rule is the base rule unless another stance is named, e.g. a
narrower one that walks as cheaply as the IP rule), run as the policy node would run it
(:func:`elm_footstep.policies.shipped_policy_name`: the velocity trim, the gate), every candidate on the
same cases. The choice: the first gain (1 by default) unless others fail fewer of the cases than it at McNemar
p < 0.05; of those, the fewest failures, ties to the gain nearest 1 (the smallest departure from the fitted map),
then the lowest mean cost of all cases (failures included).
"""
from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence

from sim_bridge import SimConfig

from ..evaluation import compare, evaluate
from ..opelm import SLFN, save_model
from ..policies import IP_STANCE, shipped_policy_name, stance_name
from ..policy import MAX_CORRECTION_GAIN, card_correction_gain, card_quiet_gate
from ..protocol import ProtocolParameters

logger = logging.getLogger(__name__)

#: the gains scanned where none are named
DEFAULT_GAINS: tuple[float, ...] = (1.0, 1.5, 2.0, 2.5, 3.0)
#: a gain replaces the first one only if it fails fewer of the cases at this McNemar p
CHOICE_ALPHA = 0.05


@dataclass
class GainScan:
    """The candidates' figures (in the order scanned) and the chosen one."""

    rows: list[dict[str, Any]]
    chosen: dict[str, Any]
    models: dict[float, SLFN] = field(default_factory=dict)


def quiet_rule_of(card: dict) -> str:
    """The ``ip-stance`` name of the rule a correction model's outputs are added to (its card's base rule,
    or the IP rule's numbers for ``ip_correction``): the quiet rule of a gate in front of the model."""
    from ..policies import make_policy

    target = card.get("target", "foothold")
    if target == "ip_correction":
        return stance_name(IP_STANCE)
    if target != "base_correction":
        raise ValueError(f"the model outputs {target!r}, not corrections: it has no correction gain to choose")
    rule = str(card.get("base_rule") or "")
    if rule.split(":", 1)[0].lower() != "ip-stance":
        raise ValueError(f"a gate needs the card's base rule as an ip-stance rule, got {rule!r}")
    make_policy(rule)  # ValueError for a rule that does not read
    return rule


def candidate(model: SLFN, gain: float, quiet_gate: tuple[float, float] | None = None,
              quiet_rule: str | None = None) -> SLFN:
    """The model with a card naming ``gain`` (and, with ``quiet_gate``, the gate from ``quiet_rule``, an
    ``ip-stance`` name; default the model's base rule): the file's network, unscaled (the policy applies the
    card's gain)."""
    card = dict(model.card)
    target = card.get("target", "foothold")
    if target not in ("ip_correction", "base_correction"):
        raise ValueError(f"the model outputs {target!r}, not corrections: it has no correction gain to choose")
    card["correction_gain"] = repr(float(gain))
    if quiet_rule is not None and quiet_gate is None:
        raise ValueError("a quiet rule needs the gate it hands over through (--quiet-gate LOW HIGH)")
    if quiet_gate is not None:
        low, high = (float(v) for v in quiet_gate)
        if quiet_rule is None:
            card["quiet_rule"] = quiet_rule_of(card)
        else:
            quiet_rule_of(card)  # a model of footholds, or a base rule a gate cannot name, is refused all the same
            card["quiet_rule"] = quiet_rule.strip()
        card["quiet_gate_mps"] = f"{low!r} {high!r}"
        card_quiet_gate(card)  # ValueError for a gate or a quiet rule that does not read
    card_correction_gain(card)  # ValueError for a gain out of range, or a model of footholds
    return replace(model, card=card)


def check_gains(gains: Sequence[float]) -> list[float]:
    """The gains to scan, each once, in the order given; ValueError for none or one out of range."""
    out: list[float] = []
    for g in gains:
        g = float(g)
        if not (math.isfinite(g) and 0.0 < g <= MAX_CORRECTION_GAIN):
            raise ValueError(f"a gain must be in (0, {MAX_CORRECTION_GAIN:g}], got {g!r}")
        if g not in out:
            out.append(g)
    if not out:
        raise ValueError("no gains to scan")
    return out


def scan(model: SLFN, gains: Sequence[float], out_dir: str | os.PathLike[str], impulses: int, seed: int,
         protocol: ProtocolParameters, config: SimConfig | None = None, quiet_gate: tuple[float, float] | None = None,
         workers: int | None = None, progress: Callable[[dict[str, Any]], None] | None = None,
         quiet_rule: str | None = None) -> GainScan:
    """Every gain's candidate (:func:`candidate`) written to ``out_dir/gain_G.slfn`` and run on the same
    ``impulses`` cases of ``seed``; the rows (gain, policy, failures, rates, costs, McNemar against the first
    gain) and the choice."""
    gains = check_gains(gains)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    models: dict[float, SLFN] = {}
    first: list[dict[str, Any]] | None = None
    for g in gains:
        m = candidate(model, g, quiet_gate, quiet_rule)
        path = save_model(m, out / f"gain_{g:g}.slfn")
        spec = shipped_policy_name(path, m.card)
        result = evaluate(spec, impulses, seed, protocol, config=config, workers=workers)
        f = result.figures
        row = {"gain": g, "policy": spec, "failures": f["failures"], "failure_rate": f["failure_rate"],
               "mean_cost_success": f["mean_cost_success"], "mean_cost_all": f["mean_cost_all"]}
        if first is None:
            first = result.rows
        else:
            c = compare(result.rows, first)
            row.update({"only_first_failed": c["mcnemar_only_baseline_failed"],
                        "only_this_failed": c["mcnemar_only_policy_failed"], "mcnemar_p": c["mcnemar_p"]})
        rows.append(row)
        models[g] = m
        logger.info("gain %g: %d of %d failed (%s)", g, f["failures"], impulses, spec)
        if progress is not None:
            progress(row)
    return GainScan(rows=rows, chosen=choose(rows), models=models)


def choose(rows: Sequence[dict[str, Any]], alpha: float = CHOICE_ALPHA) -> dict[str, Any]:
    """The first row (the gain the scan starts from, 1 by default) unless another fails fewer of the cases than
    it with McNemar p < ``alpha``; among those, the fewest failures, ties to the gain nearest 1 (by ratio: the
    smallest departure from the fitted map), then the lowest mean cost of all cases."""
    first = rows[0]
    better = [r for r in rows[1:] if r["failures"] < first["failures"] and r.get("mcnemar_p", 1.0) < alpha]
    if not better:
        return first
    return min(better, key=lambda r: (r["failures"], abs(math.log(r["gain"])), r["mean_cost_all"]))


def tuning_note(rows: Sequence[dict[str, Any]], impulses: int, seed: int, impulse_scale: float,
                quiet_gate: tuple[float, float] | None, quiet_rule: str | None = None) -> str:
    """The card's ``correction_gain_tuning``: where the gain was chosen and what each candidate did."""
    scanned = ", ".join(f"{r['gain']:g}: {r['failures']}" for r in rows)
    gate = f", behind the gate {quiet_gate[0]:g}-{quiet_gate[1]:g} m/s" if quiet_gate else ""
    if quiet_gate and quiet_rule:
        gate += f" from the quiet rule {quiet_rule}"
    return (f"chosen by elm-footstep tune-gain on {impulses} pushes of tuning seed {seed} (impulses x{impulse_scale:g}"
            f"{gate}): the first gain unless others fail fewer at McNemar p < {CHOICE_ALPHA:g}, of those the fewest "
            f"failures (ties: the gain nearest 1); failures by gain: {scanned}")


def write_chosen(scan_result: GainScan, out_dir: str | os.PathLike[str], note: str, command: str = "") -> list[Path]:
    """The chosen candidate, its card with the ``correction_gain_tuning`` note (and ``tune_gain_command``, the
    command that chose it), as ``model.slfn`` and ``model.xml`` in ``out_dir``."""
    m = scan_result.models[scan_result.chosen["gain"]]
    m.card["correction_gain_tuning"] = note
    if command:
        m.card["tune_gain_command"] = command
    out = Path(out_dir)
    return [save_model(m, out / "model.slfn"), save_model(m, out / "model.xml")]
