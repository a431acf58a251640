"""The learned foothold policy: an SLFN model behind the controller's foothold-policy interface.

``SLFNFootholdPolicy(model, base).foothold(state, leg)`` computes the paper's 12 features of ``leg`` from
the state (:meth:`sim_bridge.footholds.FootholdState.features`), mirrors the right legs onto the
left (``elm_footstep.features``), evaluates the SLFN and mirrors the foothold back. The same object
serves the simulated controller (evaluation, trainer) and the policy node (state from messages).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from sim_bridge.footholds import N_FEATURES, STANCE_RULE_PARAMETERS, FootholdPolicy, FootholdState

from .features import MIRROR_SIGN, mirror_action, mirror_features, mirror_rows
from .opelm import SLFN


#: What a foothold model outputs (its card's ``target``, written by the trainer) and what that means.
TARGETS = {
    "foothold": "the foothold itself (heading frame, relative to the hip, m; left-leg frame)",
    "ip_correction": "the correction added to the IP rule's foothold on the same state (heading frame, m; "
                     "left-leg frame)",
    "base_correction": "the correction added to the foothold of the card's base_rule (a tuned IP rule and "
                       "stance) on the same state (heading frame, m; left-leg frame)",
}


def name_numbers(args: Sequence[str], counts: Iterable[int]) -> list[float]:
    """The numbers of a policy name's arguments (``elm_footstep.policies`` reads its names with it);
    ValueError for another count of them, a word or a number that is not finite."""
    if len(args) not in tuple(counts):
        raise ValueError(f"{len(args)} arguments")
    values = [float(a) for a in args]  # ValueError for a word
    if not all(math.isfinite(v) for v in values):
        raise ValueError("not finite")
    return values


def card_quiet_gate(card: dict) -> tuple[tuple[float, float], list[float]] | None:
    """A model card's quiet rule and gate, ((low, high) m/s, the rule's five numbers), or None where the card
    names none: ``quiet_rule`` (an ``ip-stance`` name: the rule the robot walks with while undisturbed) and
    ``quiet_gate_mps`` ("LOW HIGH": the velocity error over which it hands over to the model). ValueError for
    a card whose entries cannot be read."""
    rule = str(card.get("quiet_rule") or "").strip()
    if not rule:
        return None
    head, *numbers = rule.split(":")
    gate = str(card.get("quiet_gate_mps") or "").split()
    try:
        if head.lower() != "ip-stance":
            raise ValueError(f"quiet_rule must be an ip-stance rule, got {rule!r}")
        values = name_numbers(numbers, (len(STANCE_RULE_PARAMETERS),))
        low, high = name_numbers(gate, (2,))
        if not 0.0 <= low < high:
            raise ValueError(f"quiet_gate_mps must be 'LOW HIGH' with 0 <= LOW < HIGH, got {card.get('quiet_gate_mps')!r}")
    except ValueError as exc:
        raise ValueError(f"the card's quiet rule: {exc}") from None
    return (low, high), values


#: The largest ``correction_gain`` a card may name (a gain that large multiplies a 10 cm correction to 1 m).
MAX_CORRECTION_GAIN = 10.0


def card_correction_gain(card: dict) -> float:
    """A model card's ``correction_gain``: the factor the policy multiplies the model's outputs by before
    adding them to its base (chosen on a tuning seed by ``elm-footstep tune-gain``); 1.0 where the card names
    none. ValueError for an entry that is not a number in (0, MAX_CORRECTION_GAIN], or one on a model of
    footholds (``target: foothold``: no correction to scale)."""
    text = str(card.get("correction_gain") or "").strip()
    if not text:
        return 1.0
    try:
        gain = float(text)
    except ValueError:
        raise ValueError(f"the card's correction_gain must be a number, got {text!r}") from None
    if not (math.isfinite(gain) and 0.0 < gain <= MAX_CORRECTION_GAIN):
        raise ValueError(f"the card's correction_gain must be in (0, {MAX_CORRECTION_GAIN:g}], got {text!r}")
    if card.get("target", "foothold") == "foothold" and gain != 1.0:
        raise ValueError("the card's correction_gain is for a model of corrections (target ip_correction or "
                         "base_correction); this one outputs footholds")
    return gain


class SLFNFootholdPolicy(FootholdPolicy):
    """Footholds from an SLFN of 12 inputs (the paper's features) and 2 outputs (heading frame, m).

    The model's card says what it outputs (``target``, written by the trainer): ``foothold`` (the
    paper's direct state → foothold mapping; the default for models without the entry) or
    ``ip_correction`` (the correction to the IP rule's foothold on the same state, which this policy
    computes exactly and adds) or ``base_correction`` (the same for the rule the card's ``base_rule``
    names). ``base`` is the policy the outputs are added to (None for ``foothold``);
    :func:`elm_footstep.policies.load_policy` reads a model file and its card's base. A correction model's
    card may name a ``correction_gain`` (:func:`card_correction_gain`): its outputs are multiplied by it.
    """

    #: The largest foothold component the training data can hold: the IP rule's clamp (0.25 m) plus the
    #: trainer's correction bound (``correction_bound_m``, 0.15 m). A tighter clamp would cut off the
    #: optimised footholds of the hardest pushes, which are what the policy is trained to reproduce.
    DEFAULT_CLAMP_M = 0.40

    def __init__(self, model: SLFN, base: FootholdPolicy | None = None, clamp_m: float = DEFAULT_CLAMP_M) -> None:
        if model.n_inputs != N_FEATURES or model.n_outputs != 2:
            raise ValueError(f"a foothold model maps {N_FEATURES} features to 2 outputs; this one maps "
                             f"{model.n_inputs} to {model.n_outputs}")
        target = model.card.get("target", "foothold")
        if target not in TARGETS:
            raise ValueError(f"the model's card names target {target!r}; this policy knows {', '.join(TARGETS)}")
        if (target == "foothold") != (base is None):
            raise ValueError(f"a model of target {target!r} needs " + ("no base policy" if target == "foothold" else
                             "the policy its outputs are added to (elm_footstep.policies.load_policy reads it from "
                             "the card)"))
        #: the factor the model's corrections are applied with (the card's ``correction_gain``; 1.0 without one)
        self.correction_gain = card_correction_gain(model.card)
        #: the network as the policy evaluates it: the file's, its outputs times the correction gain
        self.model = model if self.correction_gain == 1.0 else model.with_output_gain(self.correction_gain)
        self.target = target
        #: the robot the model was trained on (its card's ``robot``; cards before robot folders: StarlETH)
        self.robot = str(model.card.get("robot", "starleth"))
        self._base = base
        self.clamp_m = float(clamp_m)  # a learned foothold stays within what the training data can hold
        self._x = np.empty(N_FEATURES)
        self._X4 = np.empty((4, N_FEATURES))

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        x = mirror_features(state.features(leg, out=self._x), leg, state.right_legs)
        a = mirror_action(self.model.predict_one(x), leg, state.right_legs)
        if self._base is not None:
            a = a + self._base.foothold(state, leg)
        return np.clip(a, -self.clamp_m, self.clamp_m)

    def engine_stages(self) -> list[tuple]:
        """This policy as parts of the batched rollout engine's programs (``sim_bridge.engine``): its
        base's parts, then the learned map -- in the left legs' frame, the engine mirroring the right legs'
        features with the features' mirror signs and the y output back, as :meth:`foothold` does --
        added to them and clamped. The map evaluates each row as :meth:`SLFN.predict_one` does."""
        from sim_bridge.engine import stages_of
        from sim_bridge.footholds import InvertedPendulumPolicy

        base = stages_of(self._base) if self._base is not None else stages_of(InvertedPendulumPolicy())
        signs = MIRROR_SIGN
        return base + [("learned", self.model.predict_each, self._base is None, self.clamp_m, signs)]

    def footholds(self, state: FootholdState, out: np.ndarray | None = None) -> np.ndarray:
        """The four legs in one model evaluation (the policy node's path): the same footholds as
        ``foothold`` leg by leg."""
        X = self._X4
        state.features(0, out=X[0])  # the legs' features differ only in the swing phase
        X[1:] = X[0]
        X[:, N_FEATURES - 1] = state.swing_phase
        mirror_x, mirror_y = mirror_rows(state.right_legs)
        X *= mirror_x
        a = self.model.predict_rows(X)
        a[:, 1] *= mirror_y
        if self._base is not None:
            for leg in range(4):
                ax, ay = self._base.foothold_xy(state, leg)
                a[leg, 0] += ax
                a[leg, 1] += ay
        # np.clip's arithmetic (max, then min) without its Python wrapper (about 1 us of a state)
        a = np.maximum(a, -self.clamp_m, out=a)
        return np.minimum(a, self.clamp_m, out=a if out is None else out)
