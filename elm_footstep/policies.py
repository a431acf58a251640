"""Foothold policy names: the one reader (:func:`make_policy`) and the one writer of them.

Every place that takes a policy -- ``evaluate``, ``bench trot``, ``render``, ``demo``, ``tune-base``,
the trainer's base policy, the policy node's ``model`` parameter, a model card's ``base_rule`` --
resolves its name here, and every place that writes a name (a preset's base, a tuned rule, a card)
writes it with :func:`stance_name` or :func:`preset_base_name`. The grammar is :data:`FAMILIES`; the
command-line help is generated from it (:func:`help_text`).

A name is ``FAMILY`` or ``FAMILY:ARG:ARG...`` (numbers, or for ``ip-base`` a preset name, for
``offset`` three numbers and then any other policy name, for ``null`` any other policy name and then a
model file: the model file is the last ``:``-separated part, so a model path cannot contain ``:``), or the
path of an SLFN model file (``.xml`` / ``.slfn``). Unknown or malformed names raise ``ValueError`` saying
how to write them.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from sim_bridge.footholds import (STANCE_RULE_PARAMETERS, DisturbanceGatedPolicy, EstimatedStateIPPolicy,
                                  FootholdPolicy, InvertedPendulumPolicy, RandomCorrectionIPPolicy,
                                  StanceOffsetPolicy, VelocityTrimPolicy, stance_rule)

from .opelm import ModelFileError, load_model
from .policy import SLFNFootholdPolicy, card_quiet_gate, name_numbers

#: File suffixes of SLFN model files (``elm_footstep.opelm.modelfile``).
MODEL_SUFFIXES = (".xml", ".slfn", ".bin")
#: The numbers of the IP rule itself as a stance rule: no offsets, k_fb 1.1 forward and lateral.
IP_STANCE: tuple[float, ...] = (0.0, 0.0, 0.0, InvertedPendulumPolicy.feedback_gain,
                                InvertedPendulumPolicy.feedback_gain)


@dataclass(frozen=True)
class Family:
    """One family of policy names: ``name[:ARGS]``."""

    name: str
    usage: str  # the name with its arguments, e.g. "ip-random:SIGMA_M"
    example: str
    meaning: str
    build: Callable[[list[str]], FootholdPolicy]  # from the arguments after the family name


_numbers = name_numbers  # one reader of a name's numbers, beside the card's


def _ip(args: list[str]) -> FootholdPolicy:
    if not args:
        return InvertedPendulumPolicy()
    gain, clamp = _numbers(args, (2,))
    if not clamp > 0:
        raise ValueError("clamp must be > 0")
    return InvertedPendulumPolicy(feedback_gain=gain, clamp_m=clamp)


def _wide(args: list[str]) -> FootholdPolicy:
    # shorthand of other names: ip-wide:O = ip-stance:O:0:0:1.1:1.1, ip-wide:O:G:C = offset:O:0:0:ip:G:C
    if len(args) == 1:
        return make_policy(stance_name((_numbers(args, (1,))[0], *IP_STANCE[1:])))
    if len(args) == 3:
        _numbers(args, (3,))
        return make_policy(f"offset:{args[0]}:0:0:ip:{args[1]}:{args[2]}")
    raise ValueError(f"{len(args)} arguments")


def _offset(args: list[str]) -> FootholdPolicy:
    if len(args) < 4:
        raise ValueError(f"{len(args)} arguments")
    outward, front, hind = _numbers(args[:3], (3,))
    base = ":".join(args[3:])
    if base.split(":", 1)[0].lower() == "offset":
        raise ValueError("an offset of an offset: add the offsets instead")
    return StanceOffsetPolicy(outward, base=make_policy(base), forward_front_m=front, forward_hind_m=hind)


#: The families whose policy is a DisturbanceGatedPolicy (``hold`` wraps one of them).
_GATE_FAMILIES = ("gated", "gated-stance")


def _gated(args: list[str]) -> FootholdPolicy:
    if len(args) < 3:
        raise ValueError(f"{len(args)} arguments")
    low, high = _numbers(args[:2], (2,))
    if not 0 <= low < high:
        raise ValueError("0 <= LOW_MPS < HIGH_MPS")
    inner = ":".join(args[2:])
    if inner.split(":", 1)[0].lower() in _GATE_FAMILIES + ("hold",):
        raise ValueError("a gate around a gate")
    return DisturbanceGatedPolicy(make_policy(inner), low, high)


def _gated_stance(args: list[str]) -> FootholdPolicy:
    # gated-stance:LOW:HIGH:OUTWARD:FRONT:HIND:GAIN_X:GAIN_Y:POLICY -- the quiet rule's five numbers, then POLICY
    if len(args) < 8:
        raise ValueError(f"{len(args)} arguments")
    quiet = stance_rule(*_numbers(args[2:7], (5,)))
    gate = _gated(args[:2] + args[7:])
    return DisturbanceGatedPolicy(gate.base, gate.low_mps, gate.high_mps, quiet=quiet)


def _hold(args: list[str]) -> FootholdPolicy:
    # hold:SECONDS:GATE -- GATE a gated or gated-stance name, its gate kept open SECONDS after it was fully open
    if len(args) < 2:
        raise ValueError(f"{len(args)} arguments")
    (hold,) = _numbers(args[:1], (1,))
    if not hold >= 0.0:
        raise ValueError("SECONDS >= 0")
    inner = ":".join(args[1:])
    if inner.split(":", 1)[0].lower() not in _GATE_FAMILIES:
        raise ValueError("POLICY must be a gated or gated-stance name")
    gate = make_policy(inner)
    return DisturbanceGatedPolicy(gate.base, gate.low_mps, gate.high_mps, quiet=gate.quiet, hold_s=hold)


def _trim(args: list[str]) -> FootholdPolicy:
    # trim:GAIN[:LATERAL_GAIN[:ERROR_LIMIT_MPS:LIMIT_M]]:POLICY -- the leading numbers, then POLICY's name
    n = 0
    while n < min(len(args) - 1, 4) and _is_number(args[n]):
        n += 1
    if n not in (1, 2, 4):
        raise ValueError(f"{n} numbers before the policy")
    numbers = _numbers(args[:n], (n,))
    inner = ":".join(args[n:])
    if inner.split(":", 1)[0].lower() == "trim":
        raise ValueError("a trim around a trim")
    return VelocityTrimPolicy(make_policy(inner), *numbers)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _estimated(args: list[str]) -> FootholdPolicy:
    delay_ms, error_mps = _numbers(args, (0, 2)) or (20.0, 0.1)
    return EstimatedStateIPPolicy(delay_s=delay_ms / 1000.0, error_mps=error_mps)


def model_file(text: str, what: str = "the name") -> Path:
    """The path of the model file ``text`` names: as given, else the package's copy (``config/models/...`` from
    any directory); ValueError naming ``what`` when ``text`` is no model file name."""
    model = Path(text)
    if model.suffix.lower() not in MODEL_SUFFIXES:
        raise ValueError(f"{what} must be a model file ({' / '.join(MODEL_SUFFIXES)}), got {text!r}")
    if not model.exists() and not model.is_absolute():
        from sim_bridge.share import share_file

        model = share_file(text) or model
    return model


def _null(args: list[str]) -> FootholdPolicy:
    # null:BASE:MODEL -- MODEL is the last part (a model file), BASE everything between (any policy name)
    if len(args) < 2 or not args[-1] or not all(args[:-1]):
        raise ValueError("a base policy and a model file")
    model = model_file(args[-1], "the last part")
    from .null_model import NullModelPolicy

    if open_model(model)[1] is None:  # ModelFileError names a bad file
        raise ValueError(f"{model} outputs footholds, not corrections (its card's target): no corrections to draw")
    return NullModelPolicy(make_policy(":".join(args[:-1])), model, open_model)


def _base(args: list[str]) -> FootholdPolicy:
    if len(args) != 1 or not args[0]:
        raise ValueError("one preset name")
    from .trainer.presets import load_preset  # the presets file is read only for this family

    return make_policy(preset_base_name(load_preset(args[0])))  # unknown preset: ValueError naming the known ones


FAMILIES: tuple[Family, ...] = (
    Family("ip", "ip or ip:GAIN:CLAMP_M", "ip:1.1:0.25", "the inverted-pendulum rule of the onboard controller "
           "(k_fb 1.1, clamp 0.25 m), or with another feedback gain k_fb and clamp", _ip),
    Family("ip-stance", "ip-stance:OUTWARD_M:FORWARD_FRONT_M:FORWARD_HIND_M:GAIN_X:GAIN_Y",
           "ip-stance:0.18:0.015:-0.025:0.9:0.85", "the IP rule with forward / lateral gains GAIN_X / GAIN_Y and "
           "every foothold moved OUTWARD_M outward and FORWARD_FRONT_M / FORWARD_HIND_M forward (fore / hind legs): "
           "the family base rules are tuned in", lambda a: stance_rule(*_numbers(a, (5,)))),
    Family("ip-wide", "ip-wide:OUTWARD_M or ip-wide:OUTWARD_M:GAIN:CLAMP_M", "ip-wide:0.12",
           "shorthand: a wider stance, ip-stance:OUTWARD_M:0:0:1.1:1.1, or offset:OUTWARD_M:0:0:ip:GAIN:CLAMP_M", _wide),
    Family("offset", "offset:OUTWARD_M:FORWARD_FRONT_M:FORWARD_HIND_M:POLICY", "offset:0.05:0:0:ip-base:medium_tuned",
           "any other policy with every foothold moved outward and forward (fore / hind legs)", _offset),
    Family("ip-base", "ip-base:PRESET", "ip-base:medium_tuned",
           "the base policy a trainer preset optimises its corrections around (config/trainer.yaml)", _base),
    Family("ip-random", "ip-random:SIGMA_M", "ip-random:0.03",
           "the IP rule plus a random N(0, SIGMA_M^2) correction per swing: a null model of a learned correction",
           lambda a: RandomCorrectionIPPolicy(sigma_m=_numbers(a, (1,))[0])),
    Family("null", "null:BASE_POLICY:MODEL_FILE", "null:ip-base:medium_tuned:config/models/starleth_footholds.slfn",
           "a null model of a learned correction model: BASE_POLICY (any policy name) plus, per swing, a correction "
           "drawn at random from the corrections the model applies on the states it visits (its touch-down "
           "corrections on 16 cases of a seed used for nothing else; elm_footstep/null_model.py), deterministic per "
           "case and swing", _null),
    Family("gated", "gated:LOW_MPS:HIGH_MPS:POLICY", "gated:0.3:0.6:ip-base:medium_tuned",
           "any other policy where the robot is disturbed and the IP rule where it is not: the footholds blend from "
           "the IP rule's to POLICY's as the velocity error the IP rule feeds back grows from LOW_MPS to HIGH_MPS "
           "(sim_bridge.DisturbanceGatedPolicy; undisturbed trotting stays below 0.23 m/s over bench trot's "
           "commands)", _gated),
    Family("gated-stance", "gated-stance:LOW_MPS:HIGH_MPS:OUTWARD_M:FORWARD_FRONT_M:FORWARD_HIND_M:GAIN_X:GAIN_Y:POLICY",
           "gated-stance:0.35:0.7:0.1:0:0:0.8:0.79:config/models/go1_footholds.slfn",
           "as gated, with the ip-stance rule of those five numbers instead of the IP rule where the robot is not "
           "disturbed: e.g. a learned policy that steps with its base rule's fore / hind offsets only when pushed",
           _gated_stance),
    Family("hold", "hold:SECONDS:POLICY", "hold:1:gated:0.3:0.6:ip-base:medium_tuned",
           "a gated or gated-stance POLICY whose gate stays fully open for SECONDS after a foothold at which it "
           "was: a recovery goes on with the disturbed rule instead of blending back to the quiet one as the "
           "velocity error falls (DisturbanceGatedPolicy.hold_s)", _hold),
    Family("trim", "trim:GAIN:POLICY or trim:GAIN:LATERAL_GAIN:POLICY or "
           "trim:GAIN:LATERAL_GAIN:ERROR_LIMIT_MPS:LIMIT_M:POLICY", "trim:0.1:ip-base:medium_tuned",
           "any other policy with integral action on the torso's velocity error: its footholds moved forward by GAIN "
           "(sideways by LATERAL_GAIN, default 0) times the integral of the error, clipped to +-ERROR_LIMIT_MPS "
           "(default 0.1), the shift to +-LIMIT_M (default 0.05): removes the steady drift and speed error of a "
           "biased rule (sim_bridge.VelocityTrimPolicy)", _trim),
    Family("ip-estimated", "ip-estimated or ip-estimated:DELAY_MS:ERROR_MPS", "ip-estimated:40:0.15",
           "the IP rule on a delayed, erroneous velocity estimate (the calibration study)", _estimated),
)
_BY_NAME = {f.name: f for f in FAMILIES}
#: Names of the IP rule besides "ip".
_IP_ALIASES = ("inverted-pendulum", "inverted_pendulum")


def make_policy(name: str) -> FootholdPolicy:
    """The foothold policy ``name`` names (see :data:`FAMILIES` and the module docstring).

    ``ValueError`` (``ModelFileError`` for a model file) says what is wrong and how to write it.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"a foothold policy name is needed, got {name!r}")
    spec = name.strip()
    head, *args = spec.split(":")
    family = _BY_NAME.get("ip" if head.lower() in _IP_ALIASES else head.lower())
    if family is not None:
        try:
            return family.build(args)
        except ModelFileError:
            raise
        except ValueError as exc:
            raise ValueError(f"bad policy {spec!r} ({exc}): use {family.usage}, e.g. {family.example}") from None
    path = Path(spec)
    try:
        exists = path.exists()
    except OSError:  # a name the file system refuses to look up (too long, ...)
        exists = False
    if path.suffix.lower() in MODEL_SUFFIXES or exists:
        return load_policy(path)
    raise ValueError(f"unknown foothold policy {spec!r}: use one of {', '.join(f.name for f in FAMILIES)} "
                     f"or a model file (.xml / .slfn)")


def load_policy(path: str | os.PathLike[str]) -> SLFNFootholdPolicy:
    """The learned policy of a model file (XML or binary), with the base rule its card names added back;
    ``ModelFileError`` names the file when it is bad (unreadable, or a model or card a policy cannot use)."""
    model = load_model(path)
    try:
        return policy_from_model(model)
    except ValueError as exc:
        raise ModelFileError(path, str(exc)) from None


def open_model(path: Path) -> tuple[SLFNFootholdPolicy, FootholdPolicy | None]:
    """A model file's learned policy and (another instance of) the base its outputs are added to (None: the
    outputs are footholds): what the null model's correction pool is recorded with."""
    model = load_model(path)
    try:
        return policy_from_model(model), card_base(model.card)
    except ValueError as exc:
        raise ModelFileError(path, str(exc)) from None


def policy_from_model(model) -> SLFNFootholdPolicy:
    """The learned policy of an SLFN (``elm_footstep.opelm.SLFN``), with the base its card names."""
    return SLFNFootholdPolicy(model, base=card_base(model.card))


def card_base(card: dict) -> FootholdPolicy | None:
    """The policy a model card's ``target`` says the model's outputs are added to (None: the outputs are the
    footholds). ``ValueError`` for a card that names no usable rule."""
    target = card.get("target", "foothold")
    if target == "ip_correction":
        return InvertedPendulumPolicy()
    if target != "base_correction":
        return None  # SLFNFootholdPolicy judges the target itself
    spec = card.get("base_rule")
    if not spec:
        raise ValueError("the model's card says target base_correction but names no base_rule")
    head = str(spec).split(":", 1)[0].lower()
    if head not in ("ip", "ip-stance"):
        raise ValueError(f"the card's base_rule must be an ip or ip-stance rule, got {spec!r}")
    try:
        return make_policy(spec)
    except ValueError as exc:
        raise ValueError(f"the card's base_rule: {exc}") from None


# ------------------------------------------------------------------ writers
def stance_name(numbers: Iterable[float]) -> str:
    """The ``ip-stance`` name of a stance rule's numbers (STANCE_RULE_PARAMETERS order), each written as the
    shortest text that reads back to the same float."""
    values = [float(v) for v in numbers]
    if len(values) != len(STANCE_RULE_PARAMETERS):
        raise ValueError(f"a stance rule: expected {len(STANCE_RULE_PARAMETERS)} numbers "
                         f"({', '.join(STANCE_RULE_PARAMETERS)}), got {len(values)}")
    return "ip-stance:" + ":".join(repr(v) for v in values)


def preset_base_name(preset) -> str:
    """The name of the policy a trainer preset's campaign adds its corrections to: its ``base_model``
    (offset by ``base_outward_m`` / ``base_forward_m`` when those are set), else the stance rule of its
    base numbers (``ip`` when they are the IP rule's)."""
    front, hind = preset.base_forward_m
    if preset.base_model:
        if preset.base_outward_m or front or hind:
            return f"offset:{preset.base_outward_m!r}:{float(front)!r}:{float(hind)!r}:{preset.base_model}"
        return preset.base_model
    numbers = preset.base_rule_numbers()
    return "ip" if numbers == IP_STANCE else stance_name(numbers)


#: The velocity trim (``trim:GAIN:...``, :class:`sim_bridge.VelocityTrimPolicy`) the shipped models run
#: with where no policy is named (the policy node, the demo): without it they drift when told to stand
#: (their base rules' fore / hind offsets and their mean corrections are biased); docs/results.md.
SHIPPED_TRIM_GAIN = 0.1


def gated_stance_name(low_mps: float, high_mps: float, quiet: Iterable[float], policy: str) -> str:
    """The ``gated-stance`` name of ``policy`` handed over to from the stance rule of the numbers ``quiet``
    (STANCE_RULE_PARAMETERS order) as the velocity error grows from ``low_mps`` to ``high_mps``."""
    return f"gated-stance:{float(low_mps)!r}:{float(high_mps)!r}:{stance_name(quiet)[len('ip-stance:'):]}:{policy}"


def shipped_policy_name(model_path: str | os.PathLike[str], card: dict | None = None) -> str:
    """The policy a shipped model file runs as by default: the model with the velocity trim and, where its
    card names a quiet rule (:func:`card_quiet_gate`), behind that gate (``gated-stance``). ``card``: the
    model's (default: read from the file)."""
    if card is None:
        card = load_model(model_path).card
    inner = str(model_path)
    quiet = card_quiet_gate(card)
    if quiet is not None:
        (low, high), numbers = quiet
        inner = gated_stance_name(low, high, numbers, inner)
    return f"trim:{SHIPPED_TRIM_GAIN!r}:{inner}"


def learned_policy(policy: FootholdPolicy | None) -> SLFNFootholdPolicy | None:
    """The learned model's policy inside ``policy``, looking through wrappers (a ``base``, up to 16 deep), or
    None for a policy without a learned model."""
    for _ in range(16):
        if policy is None or isinstance(policy, SLFNFootholdPolicy):
            return policy
        policy = getattr(policy, "base", None)
    return None


def trained_robot(policy: FootholdPolicy) -> str | None:
    """The robot a policy's learned model was trained on (its card's), or None for a policy without a
    learned model (:func:`learned_policy`)."""
    learned = learned_policy(policy)
    return learned.robot if learned is not None else None


def help_text() -> str:
    """What a ``--policy`` option says (generated from :data:`FAMILIES`)."""
    parts = [f"'{f.usage}' ({f.meaning})" for f in FAMILIES]
    return "foothold policy: " + "; ".join(parts) + "; or the path of an SLFN model file (.xml / .slfn)"
