"""The foothold-policy interface, the state it sees, and its implementations.

A foothold policy answers one question, every control tick, for every swing leg: *where, relative to
that leg's hip (HAA joint), should the foot touch down?* The answer is a horizontal 2-vector
``(x, y)`` in metres in the **heading frame** (the torso's yaw frame: x along the torso's heading
projected on the ground, y to its left, z up). The controller turns it into a world foothold
``hip_xy(t) + R_yaw @ a`` and blends the swing trajectory towards it; because it asks again every
tick, the foothold moves with the hip as the torso moves, as in loco's IP strategy.

Implementations here: :class:`InvertedPendulumPolicy` (the onboard controller's rule, the default),
:class:`CorrectedPolicy` (a base policy plus one correction vector per swing event, what a trajectory
optimiser searches over) and :class:`ExternalPolicy` (footholds set from outside, e.g. a ROS topic,
with a stale fallback). A learned SLFN policy implements the same :class:`FootholdPolicy` and reads
:meth:`FootholdState.features`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .robot import leg_layout

#: The paper's state X in R^12 (Hwangbo et al., Sec. IV-C), in this order, for one leg.
FEATURE_NAMES: tuple[str, ...] = (
    "base_vx_body_mps", "base_vy_body_mps", "base_vz_body_mps",
    "base_wx_body_radps", "base_wy_body_radps", "base_wz_body_radps",
    "base_height_m", "roll_rad", "pitch_rad",
    "command_vx_mps", "command_wz_radps",
    "swing_phase",
)
N_FEATURES = len(FEATURE_NAMES)


class FootholdState:
    """What a foothold policy may look at, updated in place by the controller every tick.

    Arrays are preallocated and overwritten (a policy must copy what it keeps). Frames: ``world``
    (inertial, z up), ``body`` (torso-fixed), ``heading`` (world rotated by the torso's yaw).

    Torso (the paper's features): ``base_linear_velocity_body`` (3,) m/s, ``base_angular_velocity_body``
    (3,) rad/s, ``base_height_m`` (above the terrain), ``roll_rad``, ``pitch_rad``, ``yaw_rad`` (ZYX).
    Command (smoothed, heading frame): ``command_vx_mps``, ``command_vy_mps``, ``command_wz_radps``.
    Gait, per leg (4,) in LF, RF, LH, RH order: ``swing_phase`` (0..1 while the leg is planned in swing,
    0 in stance), ``stance_phase``, ``in_swing`` (bool, planned), ``swing_event`` (int: index, counted
    from the start of the run over all legs in lift-off order, of the leg's current or last swing;
    -1 before its first), ``liftoff_time_s``; and ``stance_duration_s``, ``swing_duration_s`` (planned,
    the same for all legs).
    For model-based rules: ``base_position_world`` (3,), ``base_linear_velocity_world`` (3,),
    ``hip_position_world`` (4, 3), ``hip_velocity_world`` (4, 3), ``foot_position_world`` (4, 3),
    ``terrain_height_m``, ``gravity_mps2``, ``time_s``.
    """

    # layout of the packed float buffer behind the array fields (one copy per tick fills them all)
    _LAYOUT: tuple[tuple[str, tuple[int, ...]], ...] = (
        ("base_position_world", (3,)), ("base_linear_velocity_world", (3,)),
        ("base_linear_velocity_body", (3,)), ("base_angular_velocity_body", (3,)),
        ("swing_phase", (4,)), ("stance_phase", (4,)),
        ("hip_position_world", (4, 3)), ("hip_velocity_world", (4, 3)), ("foot_position_world", (4, 3)),
    )

    def __init__(self) -> None:
        size = sum(int(np.prod(shape)) for _, shape in self._LAYOUT)
        self._buf = np.zeros(size)
        self._pending: list | None = None  # values for _buf not written yet (see fill_arrays_on_access)
        self._views = {}
        offset = 0
        for name, shape in self._LAYOUT:  # the array fields: properties (below) returning these views
            n = int(np.prod(shape))
            self._views[name] = self._buf[offset:offset + n].reshape(shape)
            offset += n
        self.time_s = 0.0
        self.base_height_m = 0.0
        self.roll_rad = 0.0
        self.pitch_rad = 0.0
        self.yaw_rad = 0.0
        self.command_vx_mps = 0.0
        self.command_vy_mps = 0.0
        self.command_wz_radps = 0.0
        self.in_swing = np.zeros(4, dtype=bool)
        self.swing_event = np.full(4, -1, dtype=np.int64)
        self.liftoff_time_s = np.zeros(4)
        self.stance_duration_s = 0.4
        self.swing_duration_s = 0.4
        self.terrain_height_m = 0.0
        self.gravity_mps2 = 9.81
        #: the robot's right legs and fore legs (indices in leg order; the controller sets its robot's,
        #: the default is StarlETH's: RF, RH and LF, RF)
        self.right_legs, self.fore_legs = leg_layout()
        self._tick_floats: tuple | None = None  # see set_tick_floats

    def fill_arrays(self, values: list[float]) -> None:
        """Overwrite all array fields at once from a flat list in ``_LAYOUT`` order."""
        self._buf[:] = values
        self._pending = None

    def fill_arrays_on_access(self, values: list[float]) -> None:
        """``fill_arrays`` deferred to the first access of an array field (the controller's tick: a
        policy that reads only the tick's floats, see :meth:`set_tick_floats`, never pays for the
        copy). Takes ownership of ``values``."""
        self._pending = values

    def set_tick_floats(self, floats: tuple) -> None:
        """Set by the controller only while it asks its policy for footholds (cleared with
        :meth:`clear_tick_floats`): the same numbers as the arrays, as Python floats --
        ``(hip_position_world rows, hip_velocity_world rows, base v_x, base v_y (world), cos yaw,
        sin yaw)`` -- for policies that read a few scalars (numpy scalar access costs more than the
        arithmetic of the IP rule)."""
        self._tick_floats = floats

    def clear_tick_floats(self) -> None:
        """End of the controller's policy queries: the tick's floats are no longer valid."""
        self._tick_floats = None

    def _flush(self) -> None:
        values, self._pending = self._pending, None
        self._buf[:] = values

    def features(self, leg: int, out: np.ndarray | None = None) -> np.ndarray:
        """The paper's 12 raw (unnormalised, unmirrored) features for ``leg``, in FEATURE_NAMES order."""
        x = np.empty(N_FEATURES) if out is None else out
        x[0:3] = self.base_linear_velocity_body
        x[3:6] = self.base_angular_velocity_body
        x[6] = self.base_height_m
        x[7] = self.roll_rad
        x[8] = self.pitch_rad
        x[9] = self.command_vx_mps
        x[10] = self.command_wz_radps
        x[11] = self.swing_phase[leg]
        return x


def _array_field(name: str) -> property:
    def get(self: FootholdState) -> np.ndarray:
        if self._pending is not None:
            self._flush()
        return self._views[name]

    def set_(self: FootholdState, value) -> None:  # assignment writes into the buffer
        get(self)[...] = value
    return property(get, set_, doc=f"``{name}`` (a view into the state's buffer, overwritten every tick)")


for _name, _shape in FootholdState._LAYOUT:
    setattr(FootholdState, _name, _array_field(_name))


class FootholdPolicy:
    """Interface: ``foothold(state, leg) -> (2,)`` foothold of ``leg`` relative to its hip, heading frame, m.

    Called every control tick (400 Hz) for each leg in swing, so it must be cheap (tens of µs).
    ``reset()`` is called at the start of each run, then ``start_run(run_seed)``. Subclasses override
    ``foothold``; the controller calls ``foothold_xy`` (the same answer as two floats), which a policy
    may override as well to skip numpy (the IP rule and :class:`CorrectedPolicy` do: ~1 µs a call
    instead of ~4).
    """

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        raise NotImplementedError

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        """``foothold`` as two Python floats: what the controller's tick calls.

        The default converts ``foothold``'s answer; a policy may override both with the same numbers
        (the controller uses an override only where it is defined in the class that defines
        ``foothold`` or below it, see :func:`foothold_xy_caller`).
        """
        a = self.foothold(state, leg)
        return float(a[0]), float(a[1])

    def footholds(self, state: FootholdState, out: np.ndarray | None = None) -> np.ndarray:
        """All four legs' footholds (4, 2) for one state (what a policy node publishes per state);
        the default asks ``foothold`` leg by leg, a policy may answer all four at once."""
        out = np.empty((4, 2)) if out is None else out
        for leg in range(4):
            out[leg] = self.foothold(state, leg)
        return out

    def reset(self) -> None:
        """Forget per-run state (default: none)."""

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        """Called by :meth:`sim_bridge.Simulation.run` after :meth:`reset` with the case's ``run_seed``
        (:attr:`sim_bridge.Case.run_seed`: what identifies the run, e.g. (seed, case index)), for a policy
        that draws random numbers per run and must draw the same ones whichever worker runs the case, in
        whatever order. Default: ignored; a policy wrapping another passes it on."""


def foothold_xy_caller(policy: FootholdPolicy):
    """``fn(state, leg) -> (x, y)`` floats for ``policy``: its ``foothold_xy`` where that is defined at
    least as deep in the class hierarchy as its ``foothold`` (so a subclass overriding only ``foothold``
    is never bypassed), else the conversion of ``foothold``'s answer."""
    def owner(name: str) -> type:
        return next(k for k in type(policy).__mro__ if name in vars(k))

    patched = getattr(policy, "__dict__", {})
    if "foothold" in patched or "foothold_xy" in patched:  # methods replaced on the instance
        return lambda state, leg: FootholdPolicy.foothold_xy(policy, state, leg)
    xy_owner, fh_owner = owner("foothold_xy"), owner("foothold")
    if issubclass(xy_owner, fh_owner):
        return policy.foothold_xy
    return lambda state, leg: FootholdPolicy.foothold_xy(policy, state, leg)


@dataclass
class InvertedPendulumPolicy(FootholdPolicy):
    """loco's inverted-pendulum foothold rule (FootPlacementStrategyInvertedPendulum.cpp).

    With v_ref = (v_hip + v_base)/2 (world, horizontal), h = hip height above the terrain, v_des the
    commanded torso velocity rotated into the world by the heading:
        a = R_yaw^T [ v_des_heading * T_stance / 2  +  k_fb * (v_ref - v_des) * sqrt(h / g) ]
    then each component is clamped to +-``clamp_m``. loco's feed-forward term uses the heading
    command only; the lateral command enters it the same way here (identical for v_y = 0).
    ``lateral_gain`` (None = ``feedback_gain``, loco's single gain) is k_fb of the heading frame's y
    component alone: a tuned base rule may step sideways with another gain than forwards.
    """

    feedback_gain: float = 1.1  # k_fb (WalkingTrotSim.xml; 1.2 in the 2012 original)
    clamp_m: float = 0.25  # +-0.5 leg length (STARLETH.md §2)
    lateral_gain: float | None = None  # k_fb of the y component (None: feedback_gain)

    def __post_init__(self) -> None:
        for name in ("feedback_gain", "clamp_m", "lateral_gain"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        return np.array(self.foothold_xy(state, leg))

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        return self.rule(state, *self.inputs(state, leg))

    @staticmethod
    def inputs(state: FootholdState, leg: int) -> tuple[float, float, float, float, float]:
        """What :meth:`rule` takes from ``state`` for ``leg``: v_ref = (v_hip + v_base)/2 (world x, y), the
        hip height and the heading's cos / sin, as Python floats."""
        fast = state._tick_floats
        if fast is not None:  # inside the controller's tick: the same numbers as Python floats
            hip, hip_vel, bvx, bvy, cy, sy = fast
            hv = hip_vel[leg]
            hz = hip[leg][2]
        else:
            hv = state.hip_velocity_world[leg].tolist()
            bvx, bvy = state.base_linear_velocity_world[:2].tolist()
            hz = float(state.hip_position_world[leg, 2])
            cy, sy = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
        return 0.5 * (hv[0] + bvx), 0.5 * (hv[1] + bvy), hz, cy, sy

    def rule(self, state: FootholdState, vrx: float, vry: float, hip_z: float, cy: float,
             sy: float) -> tuple[float, float]:
        """The rule itself, given v_ref (world, horizontal), the hip height and the heading's cos/sin;
        the command, gait timing and terrain come from ``state``."""
        # v_ref in the heading frame
        vhx = cy * vrx + sy * vry
        vhy = -sy * vrx + cy * vry
        h = hip_z - state.terrain_height_m
        h = 0.0 if 0.0 > h else h  # max(h, 0.0), NaN kept as max keeps it
        t_pend = math.sqrt(h / state.gravity_mps2)
        half_stance = 0.5 * state.stance_duration_s
        cvx, cvy = state.command_vx_mps, state.command_vy_mps
        kx = self.feedback_gain
        ky = kx if self.lateral_gain is None else self.lateral_gain
        ax = cvx * half_stance + kx * (vhx - cvx) * t_pend
        ay = cvy * half_stance + ky * (vhy - cvy) * t_pend
        c, nc = self.clamp_m, -self.clamp_m  # min(max(v, -c), c) of each, NaN kept as they keep it (c >= 0)
        return nc if nc > ax else (c if c < ax else ax), nc if nc > ay else (c if c < ay else ay)


class EstimatedStateIPPolicy(FootholdPolicy):
    """The IP rule fed an imperfect velocity estimate, as on the real robot (its state estimator).

    The simulated controller sees the true state; StarlETH's controller saw an EKF estimate. This
    policy models that for the IP rule's only state input, the horizontal velocities: they are used
    ``delay_s`` late (a ring buffer of ticks), plus a slowly varying estimation error (a first-order
    Gauss-Markov process per axis, standard deviation ``error_mps``, correlation time
    ``error_correlation_s``, world frame, the same for torso and hips), seeded per run. Everything
    else (height, command, gait timing) is exact. ``delay_s = error_mps = 0`` is the IP rule exactly.
    Every run (``reset``) restarts the same error sequence from ``seed``, so a case gives the same
    result whichever worker runs it.
    """

    def __init__(self, delay_s: float = 0.02, error_mps: float = 0.1, error_correlation_s: float = 0.2,
                 seed: int = 0, dt_s: float = 0.0025) -> None:
        for name, v in (("delay_s", delay_s), ("error_mps", error_mps)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not (math.isfinite(error_correlation_s) and error_correlation_s > 0.0):
            raise ValueError("error_correlation_s must be finite and > 0")
        self.ip = InvertedPendulumPolicy()
        self.delay_ticks = int(round(delay_s / dt_s))
        self.error_mps = float(error_mps)
        self._a = math.exp(-dt_s / error_correlation_s)
        self._b = self.error_mps * math.sqrt(1.0 - self._a * self._a)
        self.seed = int(seed)
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._buf: list[tuple[np.ndarray, np.ndarray]] = []
        self._t: float | None = None
        self._err = self._rng.standard_normal(2) * self.error_mps

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        if state.time_s != self._t:  # a new tick: advance the estimator's error and delay line
            self._t = state.time_s
            self._err = self._a * self._err + self._b * self._rng.standard_normal(2)
            self._buf.append((np.array(state.hip_velocity_world[:, :2]), np.array(state.base_linear_velocity_world[:2])))
            if len(self._buf) > self.delay_ticks + 1:
                del self._buf[0]
        hv, bv = self._buf[0]
        vrx, vry = (0.5 * (hv[leg] + bv) + self._err).tolist()
        return np.array(self.ip.rule(state, vrx, vry, float(state.hip_position_world[leg, 2]),
                                     math.cos(state.yaw_rad), math.sin(state.yaw_rad)))


class RandomCorrectionIPPolicy(FootholdPolicy):
    """The IP rule plus a random correction per swing: a null model for learned corrections.

    Every swing (``state.swing_event`` of a leg) gets its own correction vector ~ N(0, sigma_m^2 I)
    (heading frame), drawn from (``seed``, event) and held over the swing, so a case gives the same
    rollout whichever worker runs it; the foothold is clamped to ``clamp_m`` like a learned one. A
    learned policy that changes which pushes are survived no more selectively than this one has not
    learned where to step.
    """

    def __init__(self, sigma_m: float = 0.03, seed: int = 0, clamp_m: float = 0.40) -> None:
        if not (math.isfinite(sigma_m) and sigma_m >= 0.0):
            raise ValueError(f"sigma_m must be finite and >= 0, got {sigma_m}")
        self.ip = InvertedPendulumPolicy()
        self.sigma_m = float(sigma_m)
        self.seed = int(seed)
        self.clamp_m = float(clamp_m)
        self._cache: dict[int, np.ndarray] = {}

    def reset(self) -> None:
        self._cache.clear()

    def correction(self, event: int) -> np.ndarray:
        c = self._cache.get(event)
        if c is None:
            c = self._cache[event] = self.sigma_m * np.random.default_rng((self.seed, event)).standard_normal(2)
        return c

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        a = self.ip.foothold(state, leg) + self.correction(int(state.swing_event[leg]))
        return np.clip(a, -self.clamp_m, self.clamp_m)


def _base_caller(wrapper: Any):
    """``foothold_xy_caller`` of ``wrapper.base``, resolved once per base policy (a wrapper's base may
    be swapped) and kept in ``wrapper._base_xy`` / ``wrapper._base_xy_of``."""
    fn = wrapper._base_xy
    if fn is None or wrapper._base_xy_of is not wrapper.base:
        fn = wrapper._base_xy = foothold_xy_caller(wrapper.base)
        wrapper._base_xy_of = wrapper.base
    return fn


class StanceOffsetPolicy(FootholdPolicy):
    """A base policy (default: the IP rule) with every foothold moved ``outward_m`` away from the body's
    midline (+y for the left legs, -y for the right ones: ``state.right_legs``) and, along the heading,
    ``forward_front_m`` for the fore legs (``state.fore_legs``) and ``forward_hind_m`` for the hind legs,
    clamped to ``clamp_m``: a wider (and longer, or shifted) stance. A study of the baseline: the IP rule
    steps under the hips."""

    def __init__(self, outward_m: float, base: FootholdPolicy | None = None, clamp_m: float = 0.40,
                 forward_front_m: float = 0.0, forward_hind_m: float = 0.0) -> None:
        for name, v in (("outward_m", outward_m), ("forward_front_m", forward_front_m),
                        ("forward_hind_m", forward_hind_m)):
            if not (math.isfinite(v) and abs(v) <= clamp_m):
                raise ValueError(f"{name} must be finite and within +-{clamp_m} m, got {v}")
        self.base = base if base is not None else InvertedPendulumPolicy()
        self.outward_m = float(outward_m)
        self.forward_front_m = float(forward_front_m)
        self.forward_hind_m = float(forward_hind_m)
        self.clamp_m = float(clamp_m)
        self._base_xy = None
        self._base_xy_of = None

    def reset(self) -> None:
        self.base.reset()

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.base.start_run(run_seed)

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        return np.array(self.foothold_xy(state, leg))

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        base = _base_caller(self)
        ax, ay = base(state, leg)
        ay += -self.outward_m if leg in state.right_legs else self.outward_m
        ax += self.forward_front_m if leg in state.fore_legs else self.forward_hind_m
        c, nc = self.clamp_m, -self.clamp_m  # min(max(v, -c), c) of each, NaN kept as they keep it (c >= 0)
        return nc if nc > ax else (c if c < ax else ax), nc if nc > ay else (c if c < ay else ay)


class DisturbanceGatedPolicy(FootholdPolicy):
    """``policy`` where the robot is disturbed, a quiet rule (default: the IP rule) where it is not, blended in
    between:

        a = a_quiet + g (a_policy - a_quiet),   g = clip((e - low_mps) / (high_mps - low_mps), 0, 1)

    with e = |v_ref - v*| the horizontal velocity error the IP rule feeds back (v_ref = (v_hip + v_base)/2
    of the swing leg, v* the command; heading frame; :meth:`disturbance_mps`). Undisturbed trotting keeps e
    small (StarlETH, 20 s runs: below 0.23 m/s over ``bench trot``'s commands, v_x up to 0.8 m/s straight and
    0.3 m/s turning at +-0.5 rad/s; 0.31 m/s at v_x 0.6 m/s turning at 0.5 rad/s; Go1: below 0.31 m/s up to
    1.0 m/s), so with ``low_mps`` above that the footholds are the quiet rule's, bit for bit; a push that
    leaves e above ``high_mps`` gets ``policy``'s. ``quiet`` is the rule of the undisturbed robot (default:
    the onboard controller's IP rule; e.g. a stance rule that walks cheaper than ``policy``'s base).

    ``hold_s`` (default 0: none) keeps the gate open: for ``hold_s`` seconds after a query at which g reached 1,
    g is 1 whatever e is, so a recovery that has brought e back under ``high_mps`` goes on stepping with
    ``policy`` instead of blending back to the quiet rule half-way. The time of that last full query is the
    policy's per-run state (``reset`` clears it; an earlier ``time_s`` than it starts it again); it is read
    from the queries the policy is asked, so the controller (swing legs, every tick) and the policy node
    (every state it receives) each hold from their own queries."""

    def __init__(self, policy: FootholdPolicy, low_mps: float, high_mps: float,
                 quiet: FootholdPolicy | None = None, hold_s: float = 0.0) -> None:
        if not (math.isfinite(low_mps) and math.isfinite(high_mps) and 0.0 <= low_mps < high_mps):
            raise ValueError(f"the gate needs 0 <= low_mps < high_mps, got {low_mps!r}, {high_mps!r}")
        if not (math.isfinite(hold_s) and hold_s >= 0.0):
            raise ValueError(f"the gate's hold_s must be finite and >= 0, got {hold_s!r}")
        self.base = policy
        self.quiet = quiet if quiet is not None else InvertedPendulumPolicy()
        # the IP rule itself is asked with the inputs the gate reads anyway; any other rule as the controller asks
        self._quiet_rule = self.quiet.rule if type(self.quiet) is InvertedPendulumPolicy else None
        self._quiet_xy = foothold_xy_caller(self.quiet)
        self.low_mps = float(low_mps)
        self.high_mps = float(high_mps)
        self.hold_s = float(hold_s)
        self._full_s = math.nan  # time of the last query at which g reached 1 (NaN: none this run)
        self._base_xy = None
        self._base_xy_of = None

    def reset(self) -> None:
        self.base.reset()
        self.quiet.reset()
        self._full_s = math.nan

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.base.start_run(run_seed)
        self.quiet.start_run(run_seed)

    @staticmethod
    def disturbance_mps(state: FootholdState, leg: int) -> float:
        """e of the class's formula for ``leg`` in ``state``."""
        return DisturbanceGatedPolicy._error(state, *InvertedPendulumPolicy.inputs(state, leg))

    @staticmethod
    def _error(state: FootholdState, vrx: float, vry: float, _hip_z: float, cy: float, sy: float) -> float:
        ex = cy * vrx + sy * vry - state.command_vx_mps
        ey = -sy * vrx + cy * vry - state.command_vy_mps
        return math.sqrt(ex * ex + ey * ey)

    def _gate(self, e: float) -> float:
        return min(max((e - self.low_mps) / (self.high_mps - self.low_mps), 0.0), 1.0)

    def gate(self, state: FootholdState, leg: int) -> float:
        """g of the class's formula, 0..1 (without the hold: a query that changes nothing)."""
        return self._gate(self.disturbance_mps(state, leg))

    def _held(self, g: float, t: float) -> float:
        """g after the hold at time ``t``, the hold's state advanced (``engine_kernels`` does the same)."""
        if g >= 1.0:
            self._full_s = t
            return g
        full = self._full_s
        if full <= t <= full + self.hold_s:  # False while NaN
            return 1.0
        if t < full:  # an earlier time than the hold's: a new run
            self._full_s = math.nan
        return g

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        return np.array(self.foothold_xy(state, leg))

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        inputs = InvertedPendulumPolicy.inputs(state, leg)  # read once: the gate's (and the IP rule's)
        rule = self._quiet_rule
        ix, iy = rule(state, *inputs) if rule is not None else self._quiet_xy(state, leg)
        g = self._gate(self._error(state, *inputs))
        if self.hold_s > 0.0:
            g = self._held(g, state.time_s)
        if g <= 0.0:
            return ix, iy
        ax, ay = _base_caller(self)(state, leg)
        return ix + g * (ax - ix), iy + g * (ay - iy)


def _trim_axis(integral: float, error: float, error_limit: float, dt: float, gain: float, limit: float) -> float:
    """One axis of :meth:`VelocityTrimPolicy.advance`: the integral plus the error clipped to
    +-``error_limit`` times ``dt``, stopped where ``gain`` times it saturates at +-``limit`` (no wind-up).
    ``engine_kernels._trim_axis`` is the same arithmetic."""
    e, ne = error_limit, -error_limit
    v = integral + (ne if ne > error else (e if e < error else error)) * dt
    cap = limit / gain
    return -cap if -cap > v else (cap if cap < v else v)


class VelocityTrimPolicy(FootholdPolicy):
    """A base policy with integral action on the torso's velocity error: every foothold moved by

        t_x = gain * integral of clip(v_x - v_x*, +-error_limit_mps) dt
        t_y = lateral_gain * integral of clip(v_y - v_y*, +-error_limit_mps) dt,   each clamped to +-limit_m

    (heading frame: v the torso's horizontal velocity, v* the command). The IP rule feeds the velocity
    error back proportionally, so a foothold bias b (a stance rule's fore / hind offsets that do not cancel,
    a learned map's mean correction, a swing that falls short) leaves a steady error of about
    b / (k_fb sqrt(h / g)): the robot drifts when told to stand and walks slower or faster than commanded.
    The integral removes that error (time constant about k_fb sqrt(h / g) / gain: 2 s at gain 0.1 on
    StarlETH); standing, the integral is the distance travelled, so the trim holds the robot b / gain from
    where it started (5 cm for StarlETH's tuned rule at gain 0.1). The clipped integrand keeps a push's
    seconds of large error from winding it up (at most ``error_limit_mps`` times the time it lasts), so the
    trim is slow against a push and the base policy's answer to it is left almost as it was; the integral
    stops where its trim saturates (no wind-up). ``lateral_gain`` (default 0: forward only) does the same
    sideways, for a robot whose sideways bias the controller does not balance (a learned map can couple
    a sideways trim into a slow sway: StarlETH's shipped model at 0.6 m/s).

    The integrals are the policy's per-run state (``reset`` clears them). They advance when the policy is
    asked for a foothold at a later ``time_s`` than before, by the error of that state times the time since
    the last advance (the first query of a run only starts the clock; an earlier ``time_s`` starts it
    again, from zero): the same in the controller's tick (which asks for swing legs only; a tick without
    one leaves the error to the next) and in the policy node, which asks for every state it receives.
    """

    def __init__(self, base: FootholdPolicy, gain: float, lateral_gain: float = 0.0, error_limit_mps: float = 0.1,
                 limit_m: float = 0.05) -> None:
        for name, v in (("gain", gain), ("lateral_gain", lateral_gain), ("error_limit_mps", error_limit_mps),
                        ("limit_m", limit_m)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        self.base = base
        self.gain = float(gain)
        self.lateral_gain = float(lateral_gain)
        self.error_limit_mps = float(error_limit_mps)
        self.limit_m = float(limit_m)
        self._base_xy = None
        self._base_xy_of = None
        self.reset_trim()

    def reset_trim(self) -> None:
        """Forget the integrals (and the clock they advance with)."""
        self._last_t: float | None = None
        self._ix = 0.0  # integrals of the clipped error, heading frame, m
        self._iy = 0.0

    def reset(self) -> None:
        self.base.reset()
        self.reset_trim()

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.base.start_run(run_seed)

    @property
    def trim_m(self) -> tuple[float, float]:
        """The foothold shift now (heading frame x, y), m."""
        c, nc = self.limit_m, -self.limit_m
        tx, ty = self.gain * self._ix, self.lateral_gain * self._iy
        return nc if nc > tx else (c if c < tx else tx), nc if nc > ty else (c if c < ty else ty)

    def advance(self, state: FootholdState) -> None:
        """Advance the integrals to ``state.time_s``: nothing at the time of the last advance; from an
        earlier time (a new run: a restarted sim bridge's time starts again at zero) they start again."""
        t = state.time_s
        last = self._last_t
        if last is not None and t == last:
            return
        self._last_t = t
        if last is None:
            return
        if not t > last:  # time went back: a new run (a restarted sim bridge)
            self._ix = self._iy = 0.0
            return
        fast = state._tick_floats
        if fast is not None:
            _, _, vx, vy, cy, sy = fast
        else:
            vx, vy = state.base_linear_velocity_world[:2].tolist()
            cy, sy = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
        dt = t - last
        if self.gain > 0.0:
            self._ix = _trim_axis(self._ix, cy * vx + sy * vy - state.command_vx_mps, self.error_limit_mps, dt,
                                  self.gain, self.limit_m)
        if self.lateral_gain > 0.0:
            self._iy = _trim_axis(self._iy, -sy * vx + cy * vy - state.command_vy_mps, self.error_limit_mps, dt,
                                  self.lateral_gain, self.limit_m)

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        return np.array(self.foothold_xy(state, leg))

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        self.advance(state)
        ax, ay = _base_caller(self)(state, leg)
        tx, ty = self.trim_m
        return ax + tx, ay + ty

    def footholds(self, state: FootholdState, out: np.ndarray | None = None) -> np.ndarray:
        """All four legs at once (the policy node's call): the base's four footholds plus the trim."""
        self.advance(state)
        out = self.base.footholds(state, out)
        tx, ty = self.trim_m
        out[:, 0] += tx
        out[:, 1] += ty
        return out


#: The numbers of a stance rule (:func:`stance_rule`), in order.
STANCE_RULE_PARAMETERS: tuple[str, ...] = ("outward_m", "forward_front_m", "forward_hind_m", "gain_x", "gain_y")


def stance_rule(outward_m: float, forward_front_m: float, forward_hind_m: float, gain_x: float,
                gain_y: float) -> StanceOffsetPolicy:
    """The IP rule with forward / lateral feedback gains ``gain_x`` / ``gain_y`` and its footholds moved
    ``outward_m`` outward and ``forward_front_m`` / ``forward_hind_m`` forward (fore / hind legs): the
    family a base rule is tuned in. (0, 0, 0, 1.1, 1.1) gives the IP rule's footholds."""
    return StanceOffsetPolicy(outward_m, base=InvertedPendulumPolicy(feedback_gain=gain_x, lateral_gain=gain_y),
                              forward_front_m=forward_front_m, forward_hind_m=forward_hind_m)


class CorrectedPolicy(FootholdPolicy):
    """A base policy plus one correction vector per swing event: what the trajectory optimiser tunes.

    ``corrections`` (n, 2), heading frame, m: row k is added to the base foothold during the swing
    whose ``state.swing_event`` equals ``first_event + k``; other swings get the base foothold.
    """

    def __init__(self, base: FootholdPolicy, corrections: np.ndarray | Sequence[Sequence[float]],
                 first_event: int = 0) -> None:
        self.base = base
        self.corrections = np.asarray(corrections, dtype=float).reshape(-1, 2)
        self.first_event = int(first_event)
        self._base_xy = None
        self._base_xy_of = None

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        a = self.base.foothold(state, leg)
        k = int(state.swing_event[leg]) - self.first_event
        if 0 <= k < len(self.corrections):
            a = a + self.corrections[k]
        return a

    def foothold_xy(self, state: FootholdState, leg: int) -> tuple[float, float]:
        base = _base_caller(self)
        ax, ay = base(state, leg)
        k = int(state.swing_event[leg]) - self.first_event
        if 0 <= k < len(self.corrections):
            cx, cy = self.corrections[k].tolist()
            return ax + cx, ay + cy
        return ax, ay

    def reset(self) -> None:
        self.base.reset()

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.base.start_run(run_seed)


class ExternalPolicy(FootholdPolicy):
    """Footholds set from outside (e.g. a ROS ``/footholds`` topic), with a fallback when stale.

    ``set_foothold(leg, xy, stamp_s, arrival_s)`` stores a heading-frame foothold relative to the hip,
    stamped ``stamp_s`` (the state it answers) and arrived at ``arrival_s`` (simulated time; default:
    the stamp). It is used while it is fresh both ways, ``state.time_s - stamp_s <= max_age_s`` and
    ``state.time_s - arrival_s <= max_age_s``, otherwise ``fallback`` answers (the IP rule): judged by
    the arrival as well, a foothold stamped in the future still goes stale when no other follows.
    ``stale_count`` counts the fallback answers.
    """

    def __init__(self, fallback: FootholdPolicy | None = None, max_age_s: float = 0.05) -> None:
        self.fallback = fallback if fallback is not None else InvertedPendulumPolicy()
        self.max_age_s = float(max_age_s)
        self._xy = np.zeros((4, 2))
        self._stamp = np.full(4, -np.inf)
        self._arrival = np.full(4, -np.inf)
        self.stale_count = 0

    def set_foothold(self, leg: int, xy: Sequence[float], stamp_s: float, arrival_s: float | None = None) -> None:
        xy = np.asarray(xy, dtype=float)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            raise ValueError(f"foothold must be a finite 2-vector, got {xy!r}")
        self._xy[leg] = xy
        self._stamp[leg] = float(stamp_s)
        self._arrival[leg] = float(stamp_s if arrival_s is None else arrival_s)

    @property
    def newest_stamp_s(self) -> float:
        """Stamp of the newest foothold set (-inf before the first)."""
        return float(self._stamp.max())

    def is_fresh(self, leg: int, time_s: float) -> bool:
        """Whether ``leg``'s external foothold answers at ``time_s`` (see the class)."""
        return bool(time_s - self._stamp[leg] <= self.max_age_s and time_s - self._arrival[leg] <= self.max_age_s)

    def any_fresh(self, time_s: float) -> bool:
        return any(self.is_fresh(leg, time_s) for leg in range(4))

    def foothold(self, state: FootholdState, leg: int) -> np.ndarray:
        if self.is_fresh(leg, state.time_s):
            return self._xy[leg].copy()
        self.stale_count += 1
        return self.fallback.foothold(state, leg)

    def reset(self) -> None:
        self._stamp[:] = -np.inf
        self._arrival[:] = -np.inf
        self.stale_count = 0
        self.fallback.reset()

    def start_run(self, run_seed: tuple[int, ...]) -> None:
        self.fallback.start_run(run_seed)


@dataclass
class FootholdRecorder:
    """Records (features, foothold) samples while legs swing: the trainer's raw dataset.

    One sample per swing leg every ``every_ticks`` control ticks (and always at the tick of
    lift-off). ``arrays()`` returns ``time_s`` (n,), ``leg`` (n,), ``swing_event`` (n,), ``features``
    (n, 12; FEATURE_NAMES) and ``foothold`` (n, 2; heading frame, relative to the hip, m).
    """

    every_ticks: int = 4
    _rows: list = field(default_factory=list)

    def record(self, state: FootholdState, leg: int, foothold: np.ndarray) -> None:
        self._rows.append((state.time_s, leg, int(state.swing_event[leg]), state.features(leg),
                           np.array(foothold[:2], dtype=float)))

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self) -> dict[str, np.ndarray]:
        n = len(self._rows)
        if n == 0:
            return {"time_s": np.zeros(0), "leg": np.zeros(0, dtype=np.int64),
                    "swing_event": np.zeros(0, dtype=np.int64), "features": np.zeros((0, N_FEATURES)),
                    "foothold": np.zeros((0, 2))}
        t, leg, ev, x, a = zip(*self._rows)
        return {"time_s": np.array(t), "leg": np.array(leg, dtype=np.int64),
                "swing_event": np.array(ev, dtype=np.int64), "features": np.vstack(x), "foothold": np.vstack(a)}
