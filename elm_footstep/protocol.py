"""The disturbance protocol: the one definition of how push cases are drawn (Hwangbo et al., Sec. IV-D).

A case: a command drawn uniformly from the command range (default v_x in [0, 0.6] m/s, omega_z in
[-0.3, 0.3] rad/s), an impulse I_x ~ U(-20, 20), I_y ~ U(0, 15) kg m/s on the torso (heading frame,
``sim_bridge.disturbances``' one definition of an impulse), both ranges times ``impulse_scale``, at a
uniformly random time within one gait cycle after the warm-up, then ``duration_s`` of trotting. Cases
come from ``numpy.random.default_rng(seed)`` in a fixed order, so the same seed gives the same cases
(case i does not depend on how many are drawn) and two policies can be compared case by case.

``directions``: ``half`` (the paper's: I_y >= 0, the other half by symmetry) or ``all``: each case's
impulse keeps its magnitude and is rotated to a uniformly random horizontal direction, drawn from the
case's own stream (``numpy.random.default_rng((seed, index, 1))``), so case i of a seed stays case i.

``disturbance``: ``push`` (the impulse above) or ``ball``: the MJCF's 4 kg ball
(:class:`sim_bridge.disturbances.BallThrow`; its mass is the MJCF's, not a protocol parameter) thrown
at the torso at a speed ~ U(``ball_speed_range_mps``) (default 4-7 m/s) from a uniformly random
horizontal direction (``all``; with ``half`` only from the right, so that it pushes towards +y as the
half-protocol's impulses do), at a uniformly random time within one gait cycle after the warm-up, with
the command drawn as for a push. A ball case's costed window is ``duration_s`` from the end of the
warm-up (``sim_bridge.Case``'s rule for a case without an impulse); whether the ball hit and the
momentum it delivered are measured in the simulation (:class:`sim_bridge.disturbances.BallImpactMeter`).

Every case carries ``run_seed = (seed, index)`` (:attr:`sim_bridge.Case.run_seed`): what a policy that
draws random numbers per run (the ``null`` model of :mod:`elm_footstep.null_model`) seeds them with.

:class:`ProtocolParameters` is used by the evaluation (``elm-footstep evaluate``, whose command-line
defaults are its defaults), by the trainer (a preset holds one) and by the base-rule search. Why the
calibrated protocol scales the impulses by 3: ``docs/calibration.md``.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Mapping

import numpy as np

from sim_bridge import BallThrow, Case, Impulse
from sim_bridge.gait import GaitPattern


#: ``ProtocolParameters.directions``: the paper's half-plane of impulse directions, or every direction.
DIRECTIONS: tuple[str, ...] = ("half", "all")
#: ``ProtocolParameters.disturbance``: a torso impulse, or the thrown ball.
DISTURBANCES: tuple[str, ...] = ("push", "ball")
#: The fields added after the paper's protocol: :meth:`ProtocolParameters.as_dict` writes them only when
#: they differ from their defaults (so a campaign manifest of the paper's protocol stays as it was).
_LATER_FIELDS: tuple[str, ...] = ("directions", "disturbance", "ball_speed_range_mps")
#: The per-case stream a direction of ``directions: all`` is drawn from: default_rng((seed, index, this)).
_DIRECTION_STREAM = 1
#: The stream undisturbed cases' commands are drawn from (:func:`sample_undisturbed_cases`): default_rng((seed, this)).
UNDISTURBED_STREAM = 17


#: Protocol keys renamed on 2026-12-25 (old name -> new): impulses are in kg m/s, which ``_nsec`` read as
#: nanoseconds beside ROS stamps' ``nanosec``. The old names are still read (:func:`upgrade_keys`), so campaign
#: manifests, presets and robot folders written before then load as they did.
RENAMED_PROTOCOL_KEYS: dict[str, str] = {"ix_range_nsec": "ix_range_kgmps", "iy_range_nsec": "iy_range_kgmps"}


def upgrade_keys(values: Mapping[str, Any], renamed: Mapping[str, str], where: str) -> dict[str, Any]:
    """``values`` with each old key of ``renamed`` under its new name; ValueError where both are given."""
    out = dict(values)
    for old, new in renamed.items():
        if old in out:
            if new in out:
                raise ValueError(f"{where}: {old!r} and {new!r} both given ({old!r} is the old name of {new!r})")
            out[new] = out.pop(old)
    return out


@dataclass(frozen=True)
class ProtocolParameters:
    """The impulse protocol; defaults are the paper's. Units in the names, impulses in kg m/s."""

    vx_range_mps: tuple[float, float] = (0.0, 0.6)
    wz_range_radps: tuple[float, float] = (-0.3, 0.3)
    ix_range_kgmps: tuple[float, float] = (-20.0, 20.0)
    iy_range_kgmps: tuple[float, float] = (0.0, 15.0)
    impulse_duration_s: float = 0.01
    #: Multiplies both impulse ranges: 1 = the paper's protocol; > 1 is the calibration used when the
    #: simulated robot is more robust than the real one was (docs/calibration.md: 3).
    impulse_scale: float = 1.0
    warmup_s: float = 2.0
    duration_s: float = 5.0
    directions: str = "half"  # DIRECTIONS
    disturbance: str = "push"  # DISTURBANCES
    ball_speed_range_mps: tuple[float, float] = (4.0, 7.0)

    def __post_init__(self) -> None:
        for name, choices in (("directions", DIRECTIONS), ("disturbance", DISTURBANCES)):
            if getattr(self, name) not in choices:
                raise ValueError(f"{name} must be one of {', '.join(choices)}, got {getattr(self, name)!r}")
        if not self.ball_speed_range_mps[0] > 0.0:
            raise ValueError("ball_speed_range_mps must be > 0")
        for name in ("vx_range_mps", "wz_range_radps", "ix_range_kgmps", "iy_range_kgmps", "ball_speed_range_mps"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} must be a finite (low, high) pair with low <= high, got {(lo, hi)}")
        if not (math.isfinite(self.impulse_scale) and self.impulse_scale >= 0.0):
            raise ValueError("impulse_scale must be finite and >= 0")
        for name in ("impulse_duration_s", "warmup_s", "duration_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], where: str = "protocol") -> "ProtocolParameters":
        """From a parameter-file mapping (ranges as [low, high] lists); unknown keys are an error, the old names
        of :data:`RENAMED_PROTOCOL_KEYS` are read as the new ones."""
        if not isinstance(values, Mapping):
            raise ValueError(f"{where}: expected a mapping of protocol parameters, got {type(values).__name__}")
        values = upgrade_keys(values, RENAMED_PROTOCOL_KEYS, where)
        known = {f.name: f for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in values.items():
            if key not in known:
                raise ValueError(f"{where}: unknown key {key!r} (known: {', '.join(sorted(known))})")
            if isinstance(known[key].default, tuple):
                if not isinstance(value, (list, tuple)) or len(value) != 2:
                    raise ValueError(f"{where}: {key} must be a [low, high] pair")
                value = (float(value[0]), float(value[1]))
            elif isinstance(known[key].default, str):
                if not isinstance(value, str):
                    raise ValueError(f"{where}: {key} must be a word, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}: {key} must be a number, got {value!r}")
            else:
                value = float(value)
            kwargs[key] = value
        return cls(**kwargs)

    def as_dict(self) -> dict[str, Any]:
        """Plain values (ranges as lists), the inverse of :meth:`from_mapping`; the fields added after the
        paper's protocol (``directions``, ``disturbance``, ``ball_speed_range_mps``) only where they are not
        their defaults."""
        default = ProtocolParameters()
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()
                if k not in _LATER_FIELDS or v != getattr(default, k)}

    def figures(self) -> dict[str, Any]:
        """The parameters as flat figures (``*_low`` / ``*_high`` for the ranges), for a JSON."""
        flat: dict[str, Any] = {}
        for k, v in asdict(self).items():
            if isinstance(v, tuple):
                flat[f"{k}_low"], flat[f"{k}_high"] = v
            else:
                flat[k] = v
        return flat


def protocol_for(robot: Any = None, **overrides: Any) -> ProtocolParameters:
    """The push protocol of a robot (a shipped robot's name, a folder or a RobotSpec; default StarlETH:
    the paper's): the defaults with its ``robot.yaml``'s ``protocol`` (the impulse ranges scaled to its
    mass, its calibrated ``impulse_scale``), then ``overrides`` (field names of ProtocolParameters)."""
    from sim_bridge.robots import load_robot_spec

    spec = load_robot_spec(robot)
    base = ProtocolParameters.from_mapping(dict(spec.protocol), where=f"{spec.folder / 'robot.yaml'}: protocol")
    return replace(base, **overrides) if overrides else base


#: The calibrated impulse scale where a robot's ``robot.yaml`` names none (StarlETH's: the paper's impulses x3).
CALIBRATED_IMPULSE_SCALE = 3.0


def calibrated_impulse_scale(robot: Any = None) -> float:
    """The impulse scale a robot's pushes are judged and tuned at (``judge``, ``tune-base``, ``tune-gain``): its
    ``robot.yaml``'s ``protocol: impulse_scale``, else :data:`CALIBRATED_IMPULSE_SCALE`. (``evaluate`` and
    :func:`protocol_for` keep the paper's scale 1 where the robot names none.)"""
    from sim_bridge.robots import load_robot_spec

    return float(load_robot_spec(robot).protocol.get("impulse_scale", CALIBRATED_IMPULSE_SCALE))


def _between(u: float, low_high: tuple[float, float]) -> float:
    return low_high[0] + u * (low_high[1] - low_high[0])


def sample_cases(n: int, seed: int, protocol: ProtocolParameters | None = None,
                 gait: GaitPattern | None = None) -> list[Case]:
    """``n`` cases of the protocol (pushes or balls), deterministic in ``seed`` (case i does not depend on n)."""
    if n < 0:
        raise ValueError("n must be >= 0")
    p = protocol or ProtocolParameters()
    gait = gait or GaitPattern()
    rng = np.random.default_rng(seed)
    u = rng.random((n, 5))  # one row per case, drawn in a fixed order
    cases = []
    for index, row in enumerate(u):
        vx = _between(row[0], p.vx_range_mps)
        wz = _between(row[1], p.wz_range_radps)
        t_dist = p.warmup_s + row[4] * gait.cycle_duration_s(vx)  # a random time in the gait cycle
        common = dict(command=(float(vx), 0.0, float(wz)), warmup_s=p.warmup_s, duration_s=p.duration_s,
                      run_seed=(int(seed), index))
        if p.disturbance == "ball":
            speed = _between(row[2], p.ball_speed_range_mps)
            # the direction it comes from: all around, or (half) from the right, pushing towards +y
            direction = 2.0 * math.pi * row[3] if p.directions == "all" else math.pi * (1.0 + row[3])
            cases.append(Case(ball=BallThrow(float(t_dist), float(speed), float(direction)), **common))
            continue
        ix = p.impulse_scale * _between(row[2], p.ix_range_kgmps)
        iy = p.impulse_scale * _between(row[3], p.iy_range_kgmps)
        if p.directions == "all":  # the same magnitude, in a direction from the case's own stream
            magnitude = math.hypot(ix, iy)
            angle = 2.0 * math.pi * np.random.default_rng((int(seed), index, _DIRECTION_STREAM)).random()
            ix, iy = magnitude * math.cos(angle), magnitude * math.sin(angle)
        cases.append(Case(impulse=Impulse(float(ix), float(iy), float(t_dist), p.impulse_duration_s), **common))
    return cases


def sample_undisturbed_cases(n: int, seed: int, protocol: ProtocolParameters | None = None,
                             first_index: int = 0) -> list[Case]:
    """``n`` cases without a disturbance (a trainer campaign's ``undisturbed_cases``): commands uniform in the
    protocol's v_x and omega_z ranges, every fourth (0, 4, 8, ...) standing (zero command), ``duration_s`` of
    trotting after the warm-up; ``run_seed = (seed, first_index + k)``. Deterministic in ``seed``, from a
    stream of its own (:data:`UNDISTURBED_STREAM`), so the pushes of the same seed are untouched."""
    if n < 0:
        raise ValueError("n must be >= 0")
    p = protocol or ProtocolParameters()
    u = np.random.default_rng((int(seed), UNDISTURBED_STREAM)).random((n, 2))
    cases = []
    for k, (a, b) in enumerate(u):
        vx = 0.0 if k % 4 == 0 else _between(a, p.vx_range_mps)
        wz = 0.0 if k % 4 == 0 else _between(b, p.wz_range_radps)
        cases.append(Case(command=(float(vx), 0.0, float(wz)), warmup_s=p.warmup_s, duration_s=p.duration_s,
                          run_seed=(int(seed), first_index + k)))
    return cases
