"""Campaign presets of the offline trainer (``config/trainer.yaml``): one dataclass, one YAML file.

The YAML is a ROS 2 parameter file (``/**: ros__parameters``) so the trainer node reads the same file
(``ros2 run elm_footstep trainer --ros-args --params-file config/trainer.yaml``); its ``presets``
group holds one block per preset (``tiny``, ``small``, ``paper``), every key a :class:`TrainerPreset`
field. A key missing from a block takes the dataclass default; an unknown key is an error.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import yaml

from sim_bridge import InvertedPendulumPolicy

from ..protocol import RENAMED_PROTOCOL_KEYS, ProtocolParameters, upgrade_keys

PRESET_NAMES = ("tiny", "small", "medium", "medium_wide", "medium_tuned", "medium_tuned_budget", "medium_tuned_restarts",
                "medium_tuned_robust", "medium_tuned_repeat", "medium_tuned_all", "medium_narrow", "medium_tuned_quiet",
                "medium_tuned_dagger", "medium_tuned_dagger2", "medium_tuned_ensemble", "go1", "go1_gated",
                "medium_robust", "small_refine", "paper", "paper_tuned", "paper_tuned_half")
#: Fields that only shape the dataset and the fit: a finished campaign's bags can be refitted with other
#: values of these (``elm-footstep train`` on the same directory), every other field defines the campaign.
FIT_FIELDS = frozenset({"sparsify_threshold", "sparsify_average", "test_fraction", "use_failed_cases", "target",
                        "n_sigmoid", "n_kernels", "sigmoid_gain", "ensemble", "eval_cases", "quiet_rule",
                        "quiet_gate_mps"})


def campaign_part(values: Mapping[str, Any]) -> dict[str, Any]:
    """The campaign-defining entries of a preset's ``as_dict`` (or a manifest's copy of one): all but the
    preset's name and FIT_FIELDS, the quiet rule and its gate kept where ``optimise_behind_gate`` is true, that
    flag itself left out where it is false (so that a campaign from before the flag existed resumes)."""
    gated = bool(values.get("optimise_behind_gate"))
    return {k: v for k, v in values.items()
            if k != "name" and (k not in FIT_FIELDS or (gated and k in ("quiet_rule", "quiet_gate_mps")))
            and (gated or k != "optimise_behind_gate")}


@dataclass(frozen=True)
class TrainerPreset:
    """Everything that defines a campaign besides its seed. Units in the names; impulses in kg m/s."""

    name: str = "custom"
    #: the robot (a shipped robot's name or a robot folder, sim_bridge.robots): its controller, cost and
    #: failure test (its robot.yaml); a preset naming no protocol gets the robot's (elm_footstep.protocol
    #: .protocol_for), one naming some of the protocol's keys gets them on top of the robot's
    robot: str = "starleth"
    # ---- cases: the disturbance protocol they are drawn from (the one evaluate uses; train on the
    # distribution the policy is evaluated on: impulse_scale 3 is the calibrated protocol,
    # docs/calibration.md); its duration_s is the recorded (and finally costed) window after the impulse
    n_cases: int = 880
    protocol: ProtocolParameters = field(default_factory=ProtocolParameters)
    #: cases without a disturbance besides the n_cases pushes (trainer.campaign.sample_campaign): trotting
    #: at commands drawn from the protocol's range, one in four standing (zero command); their optimised
    #: footholds teach the map what to do when nothing happens (0 = none)
    undisturbed_cases: int = 0
    # ---- what is optimised
    n_events: int = 8  # correction vectors (2 numbers each): consecutive swing events
    events_before_impact: int = 2  # of which this many start before the impulse (the swings under way at impact)
    correction_bound_m: float = 0.15  # box on each correction component
    correction_penalty: float = 200.0  # objective = eq. (9) cost + this * sum of squared corrections (m^2)
    #: the policy the corrections are added to: "" = the IP rule; a model file = a learned policy (a
    #: campaign around it, trainer.campaign.base_policy); the result's ip_* figures are then its
    base_model: str = ""
    #: every base foothold moved this far outward, away from the body's midline (a wider stance,
    #: sim_bridge.StanceOffsetPolicy); the corrections are optimised on top and the dataset's
    #: ip_correction targets then carry the offset too, so the model learns it (0 = off)
    base_outward_m: float = 0.0
    #: every base foothold moved this far forward along the heading: (fore legs, hind legs), m; with a
    #: positive fore and a negative hind value, a longer stance (sim_bridge.StanceOffsetPolicy)
    base_forward_m: tuple[float, float] = (0.0, 0.0)
    #: the IP rule's feedback gains k_fb (forward, lateral) when the base is the IP rule
    #: (sim_bridge.InvertedPendulumPolicy's feedback_gain and lateral_gain); the rule's own by default
    base_gain: tuple[float, float] = (InvertedPendulumPolicy.feedback_gain, InvertedPendulumPolicy.feedback_gain)
    #: after CMA-ES, zero each correction vector / halve them all while the objective rises by at most
    #: this fraction (trainer.campaign.prune; 0 = off): the dataset then holds only corrections that pay
    prune_tolerance: float = 0.0
    opt_duration_s: float = 5.0  # costed window during optimisation (<= protocol.duration_s; shorter = cheaper rollouts)
    # ---- CMA-ES
    popsize: int = 8
    max_evals: int = 200  # rollouts per case at most
    patience_generations: int = 5  # stop after this many generations without a relative improvement of min_improvement
    min_improvement: float = 0.002
    #: what a case's optimisation returns: "best" (CMA-ES's best sample) or "mean" (its final distribution
    #: mean, trainer.campaign._optimise_steps: on the rugged eq. (9) cost the best sample is the luckiest
    #: dip, which no state -> foothold map can learn)
    solution: str = "best"
    min_sigma_m: float = 0.0  # floor on CMA-ES's step (cma's minstd; 0 = none): the scale the cost is smoothed at
    #: new CMA-ES searches after one stalls (patience_generations without progress) while the budget lasts:
    #: each from the best sample so far, with sigma_cold_m and restart_popsize_factor times the previous
    #: population (IPOP-CMA-ES; trainer.campaign._optimise_steps); 0 = none
    restarts: int = 0
    restart_popsize_factor: int = 2
    #: each candidate's cost is the mean over the case and robust_variants - 1 copies with the impulse's
    #: magnitude and onset moved by up to robust_impulse_frac and robust_time_s (trainer.campaign
    #: .robust_variants): an optimum of a neighbourhood of cases, as the learned map has to be
    robust_variants: int = 1
    robust_impulse_frac: float = 0.05
    robust_time_s: float = 0.005
    # initial step sizes: measured on 3 small-preset cases (48 rollouts, no penalty), 0.02 m gained 8-22 %
    # where 0.05 m gained 0-10 % (random 5 cm corrections mostly hurt)
    sigma_cold_m: float = 0.02  # from the IP rule
    sigma_warm_m: float = 0.01  # from the neighbours' solution
    # ---- warm starts
    warm_start: bool = True
    wave_size: int = 8  # cases per wave (ordered by impulse magnitude); a wave warm-starts from earlier waves
    neighbours: int = 3
    # ---- bags
    cmd_vel_rate_hz: float = 20.0
    bag_compression: str = "zstd"
    # ---- dataset
    sparsify_threshold: float = 0.25  # minimum Mahalanobis distance between kept states
    #: each kept state's target the mean of those of the states it stands for (trainer.dataset.averaged_targets)
    sparsify_average: bool = False
    use_failed_cases: bool = False  # also imitate optimisations that fell anyway (trainer.dataset.build_dataset)
    #: what the model learns: "ip_correction" (optimised foothold minus the IP rule's on the same state;
    #: the policy adds the IP rule back, computed exactly), "base_correction" (minus the campaign's base
    #: rule's: base_outward_m, base_forward_m, base_gain, or around a base_model the rule its card names,
    #: trainer.pipeline.base_correction_rule; the model card names the rule and the policy adds it back --
    #: the fore / hind forward offsets are no function of the 12 features, fore and hind legs sharing one
    #: model, so they cannot be learned) or "foothold" (the paper's direct mapping)
    target: str = "ip_correction"
    #: the rule the model's robot walks with while undisturbed, written into the model card (an ip-stance
    #: name; "" = none): the shipped policy then hands over from it to the model as the velocity error the
    #: IP rule feeds back grows over quiet_gate_mps (elm_footstep.policies.shipped_policy_name, gated-stance)
    quiet_rule: str = ""
    quiet_gate_mps: tuple[float, float] = (0.35, 0.7)
    #: the campaign's rollouts behind that gate (the policy as it runs: the quiet rule while undisturbed,
    #: the base + the case's corrections as a push raises the error); its bags record the policy inside the
    #: gate (base + corrections), which the model learns. Needs quiet_rule; then quiet_rule and
    #: quiet_gate_mps define the campaign too (``campaign_dict``)
    optimise_behind_gate: bool = False
    test_fraction: float = 0.2  # whole bags held out for the test set
    # ---- OP-ELM
    n_sigmoid: int = 30000
    n_kernels: int = 1000
    sigmoid_gain: float = 0.5
    #: OP-ELM fits averaged into the model (an ensemble of ELMs, elm_footstep.opelm.average_models): each on
    #: the same tuples with its own random pool (pool seeds seed, seed + 1000, ...), the model their exact mean,
    #: one SLFN of ensemble × n_kernels kernels; 1 = one fit (the paper)
    ensemble: int = 1
    # ---- evaluation right after training (0 = none)
    eval_cases: int = 0

    def __post_init__(self) -> None:
        def whole(name: str, low: int) -> None:
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < low:
                raise ValueError(f"preset {self.name!r}: {name} must be an integer >= {low}, got {v!r}")
        if self.solution not in ("best", "mean"):
            raise ValueError(f"preset {self.name!r}: solution must be best or mean, got {self.solution!r}")
        if not (math.isfinite(self.min_sigma_m) and 0 <= self.min_sigma_m < self.correction_bound_m):
            raise ValueError(f"preset {self.name!r}: min_sigma_m must lie in [0, correction_bound_m)")
        if not (0 <= self.robust_impulse_frac < 0.5 and 0 <= self.robust_time_s <= 0.1):
            raise ValueError(f"preset {self.name!r}: robust_impulse_frac must lie in [0, 0.5), robust_time_s in [0, 0.1] s")
        for name in ("undisturbed_cases", "restarts"):
            whole(name, 0)
        for name in ("robust_variants", "n_cases", "n_events", "popsize", "max_evals", "patience_generations", "wave_size",
                     "neighbours", "n_sigmoid", "n_kernels", "ensemble", "restart_popsize_factor"):
            whole(name, 1)
        if not (0 <= self.events_before_impact <= self.n_events):
            raise ValueError(f"preset {self.name!r}: events_before_impact must lie in 0..n_events")
        if not isinstance(self.protocol, ProtocolParameters):
            raise ValueError(f"preset {self.name!r}: protocol must be a ProtocolParameters")
        for name in ("opt_duration_s", "correction_bound_m", "sigma_cold_m",
                     "sigma_warm_m", "cmd_vel_rate_hz", "sparsify_threshold", "sigmoid_gain"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"preset {self.name!r}: {name} must be a positive number, got {v!r}")
        if self.opt_duration_s > self.protocol.duration_s + 1e-9:
            raise ValueError(f"preset {self.name!r}: opt_duration_s must be <= protocol.duration_s")
        if not (0.0 < self.test_fraction < 1.0):
            raise ValueError(f"preset {self.name!r}: test_fraction must lie in (0, 1)")
        if not (math.isfinite(self.prune_tolerance) and 0 <= self.prune_tolerance < 1):
            raise ValueError(f"preset {self.name!r}: prune_tolerance must lie in [0, 1)")
        if not (math.isfinite(self.correction_penalty) and self.correction_penalty >= 0):
            raise ValueError(f"preset {self.name!r}: correction_penalty must be >= 0")
        if not (math.isfinite(self.base_outward_m) and abs(self.base_outward_m) <= 0.2):
            raise ValueError(f"preset {self.name!r}: base_outward_m must lie in [-0.2, 0.2] m, got {self.base_outward_m!r}")
        for v in self.base_forward_m:
            if abs(v) > 0.2:
                raise ValueError(f"preset {self.name!r}: base_forward_m must lie in [-0.2, 0.2] m, got {self.base_forward_m!r}")
        if not all(0.0 <= v <= 3.0 for v in self.base_gain):
            raise ValueError(f"preset {self.name!r}: base_gain must lie in [0, 3], got {self.base_gain!r}")
        if self.base_model and self.base_gain != TrainerPreset.base_gain:
            raise ValueError(f"preset {self.name!r}: base_gain applies to the IP rule; it cannot be set with base_model")
        if self.target == "base_correction" and self.base_model and (self.base_outward_m or any(self.base_forward_m)):
            raise ValueError(f"preset {self.name!r}: target base_correction around base_model is measured from the "
                             "base rule its model card names; base_outward_m / base_forward_m would move the footholds "
                             "off that rule")
        if self.eval_cases < 0:
            raise ValueError(f"preset {self.name!r}: eval_cases must be >= 0")
        from elm_footstep.policy import TARGETS

        if self.target not in TARGETS:
            raise ValueError(f"preset {self.name!r}: target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        from elm_footstep.policy import card_quiet_gate

        try:
            card_quiet_gate(self.quiet_card())
        except ValueError as exc:
            raise ValueError(f"preset {self.name!r}: {exc}") from None
        if self.optimise_behind_gate and not self.quiet_rule:
            raise ValueError(f"preset {self.name!r}: optimise_behind_gate needs a quiet_rule (the gate's quiet rule)")
        if self.bag_compression not in ("none", "zstd", "lz4"):
            raise ValueError(f"preset {self.name!r}: bag_compression must be none, zstd or lz4")

    def quiet_card(self) -> dict[str, str]:
        """The model card's quiet-rule entries of this preset (none without a quiet_rule)."""
        if not self.quiet_rule:
            return {}
        low, high = self.quiet_gate_mps
        return {"quiet_rule": self.quiet_rule, "quiet_gate_mps": f"{float(low)!r} {float(high)!r}"}

    def base_rule_numbers(self) -> tuple[float, ...]:
        """The base as the numbers of :func:`sim_bridge.stance_rule` (STANCE_RULE_PARAMETERS order);
        meaningless with ``base_model``."""
        return (float(self.base_outward_m), float(self.base_forward_m[0]), float(self.base_forward_m[1]),
                float(self.base_gain[0]), float(self.base_gain[1]))

    @property
    def dimension(self) -> int:
        """Numbers CMA-ES searches over per case."""
        return 2 * self.n_events

    def campaign_dict(self) -> dict[str, Any]:
        """The fields that define the campaign (cases and their optimisation): all but the name and FIT_FIELDS
        (the quiet rule and its gate do, too, when the campaign optimises behind them; ``optimise_behind_gate``
        is left out where it is false, so campaigns from before it resume)."""
        return campaign_part(self.as_dict())

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.as_dict() if isinstance(v, ProtocolParameters) else list(v) if isinstance(v, tuple) else v
        return out

    def flat(self) -> dict[str, Any]:
        """Every field but the name as a flat mapping with dotted keys (``protocol.impulse_scale``): the
        trainer node's ``presets.NAME.KEY`` parameters; :meth:`from_mapping` reads it back."""
        out: dict[str, Any] = {}
        for key, value in self.as_dict().items():
            if key == "name":
                continue
            if isinstance(value, dict):
                out.update({f"{key}.{k}": v for k, v in value.items()})
            else:
                out[key] = value
        return out

    @classmethod
    def from_mapping(cls, name: str, values: Mapping[str, Any]) -> "TrainerPreset":
        known = {f.name: f for f in fields(cls)}
        kwargs: dict[str, Any] = {"name": name}
        values = dict(values)
        dotted = {k: values.pop(k) for k in [k for k in values if isinstance(k, str) and k.startswith("protocol.")]}
        if dotted:  # the flat form (parameters protocol.KEY)
            values["protocol"] = {**values.get("protocol", {}), **{k[len("protocol."):]: v for k, v in dotted.items()}}
        for key, value in values.items():
            if key not in known or key == "name":
                raise ValueError(f"preset {name!r}: unknown key {key!r} (known: {', '.join(sorted(known))})")
            default = known[key].default
            if key == "protocol":
                if isinstance(value, Mapping):
                    value = upgrade_keys(value, RENAMED_PROTOCOL_KEYS, f"preset {name!r}: protocol")
                given = ProtocolParameters.from_mapping(value, f"preset {name!r}: protocol")
                value = _robot_protocol(name, values.get("robot"), {k: getattr(given, k) for k in value})
            elif isinstance(default, tuple):
                value = tuple(float(v) for v in value)
                if len(value) != 2:
                    raise ValueError(f"preset {name!r}: {key} must be a [low, high] pair")
            elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            elif isinstance(default, bool) and not isinstance(value, bool):
                raise ValueError(f"preset {name!r}: {key} must be true or false, got {value!r}")
            kwargs[key] = value
        if "protocol" not in kwargs:  # the robot's own (StarlETH's: the dataclass default)
            kwargs["protocol"] = _robot_protocol(name, kwargs.get("robot"), {})
        return cls(**kwargs)


def default_config_path() -> Path:
    """``config/trainer.yaml`` of the installed share directory or the source tree."""
    from sim_bridge.share import require_share_file

    return require_share_file("config/trainer.yaml")


def load_parameters(path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` mapping of the trainer's parameter file."""
    p = Path(path) if path is not None else default_config_path()
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{p}: not valid YAML: {exc}") from None
    try:
        params = doc["/**"]["ros__parameters"]
    except (TypeError, KeyError):
        raise ValueError(f"{p}: expected '/**: ros__parameters:' at the top") from None
    if not isinstance(params.get("presets"), dict):
        raise ValueError(f"{p}: no 'presets' group under ros__parameters")
    return params


def _robot_protocol(preset: str, robot: Any, given: Mapping[str, Any]) -> ProtocolParameters:
    """The robot's push protocol (default StarlETH's, the paper's) with a preset's ``given`` keys."""
    from elm_footstep.protocol import protocol_for
    from sim_bridge.robots import RobotSpecError

    try:
        return protocol_for(robot or None, **given)
    except RobotSpecError as exc:
        raise ValueError(f"preset {preset!r}: robot: {exc}") from None


def load_preset(name: str, path: str | os.PathLike[str] | None = None) -> TrainerPreset:
    """Preset ``name`` from the parameter file (default ``config/trainer.yaml``)."""
    presets = load_parameters(path)["presets"]
    if name not in presets:
        raise ValueError(f"unknown preset {name!r}; the file has: {', '.join(presets)}")
    return TrainerPreset.from_mapping(name, presets[name] or {})
