"""An open-ended StarlETH simulation fed from outside: the plain-Python core of the sim bridge node.

:class:`LiveSimulation` wraps a :class:`~sim_bridge.simulation.Simulation` whose foothold policy is
an :class:`~sim_bridge.footholds.ExternalPolicy` (footholds set from outside, the IP rule when they
are stale) and adds what a live robot needs and a batch rollout does not: a velocity command that
arrives any time (validated, and decayed to zero when it falls silent), impulses and ball throws
requested at the current time, fall detection with an optional reset, and one snapshot of the state
per tick for whoever publishes it. No ROS here: the node in ``elm_footstep.nodes.sim`` is a thin
adapter, and tests drive this class directly.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .disturbances import BallThrow, Impulse, ImpulseApplier
from .footholds import ExternalPolicy, FootholdPolicy, InvertedPendulumPolicy
from .simulation import SimConfig, Simulation

logger = logging.getLogger(__name__)


@dataclass
class TickState:
    """Everything published about one control tick (SI units; frames in the field names)."""

    time_s: float
    base_position_world: np.ndarray  # (3,) m, odom frame
    base_quaternion_wxyz: np.ndarray  # (4,) orientation of the base in the odom frame
    base_linear_velocity_body: np.ndarray  # (3,) m/s, base frame
    base_angular_velocity_body: np.ndarray  # (3,) rad/s, base frame
    base_linear_acceleration_body: np.ndarray  # (3,) m/s^2, proper acceleration (gravity included), base frame
    joint_names: tuple[str, ...]
    leg_names: tuple[str, ...]  # (4,) the robot's legs, in the order of the per-leg arrays
    joint_positions: np.ndarray  # (12,) rad
    joint_velocities: np.ndarray  # (12,) rad/s
    joint_torques: np.ndarray  # (12,) N m
    swing_phase: np.ndarray  # (4,) 0..1 while planned in swing, 0 in stance
    stance_phase: np.ndarray  # (4,) 0..1 while planned in stance, 0 in swing
    foot_normal_force_n: np.ndarray  # (4,) N (contact when >= 10 N)
    foot_position_world: np.ndarray  # (4, 3) m
    foot_target_world: np.ndarray  # (4, 3) m, the swing targets the controller is following
    command: tuple[float, float, float]  # the controller's (smoothed) v_x, v_y, omega_z
    foothold_source: tuple[str, ...]  # per leg: "external" or "fallback" at the last request
    falls: int = 0
    ball_position_world: np.ndarray | None = None  # (3,) m while the ball is thrown, else None


@dataclass
class LiveCounters:
    """Counters a node reports (diagnostics, logs)."""

    ticks: int = 0
    falls: int = 0
    fall_reasons: list[str] = field(default_factory=list)
    command_timeouts: int = 0
    rejected_commands: int = 0
    impulses: int = 0
    balls: int = 0
    #: pushes and ball throws refused (over the momentum budget, or invalid)
    rejected_impulses: int = 0
    rejected_balls: int = 0
    footholds_received: int = 0
    #: foothold messages refused whole: NaN/inf, a component beyond the leg's reach, or a stamp that
    #: is no state published in the last ``ANSWERABLE_S`` (from the future, from before a restart)
    rejected_footholds: int = 0
    #: switches from external footholds to the fallback rule (the foothold source died or lagged)
    fallbacks: int = 0
    #: at the last switch: simulated time from the newest external foothold's stamp to the first
    #: fallback answer (the stale timeout plus the wait for a swing leg to ask), s
    last_fallback_delay_s: float = float("nan")


class MomentumBudget:
    """A token bucket of momentum (N s) for pushes and ball throws: it holds at most ``capacity_kgmps``
    and refills at ``refill_kgmps_per_s`` of simulated time. A disturbance of momentum p is taken when
    the bucket holds p, and draws p from it; otherwise it is refused. So one push may be as large as
    the capacity, and a flood brings at most the capacity plus the refill rate times its duration."""

    def __init__(self, capacity_kgmps: float, refill_kgmps_per_s: float) -> None:
        for name, v in (("capacity_kgmps", capacity_kgmps), ("refill_kgmps_per_s", refill_kgmps_per_s)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"momentum budget {name} must be positive, got {v}")
        self.capacity_kgmps = float(capacity_kgmps)
        self.refill_kgmps_per_s = float(refill_kgmps_per_s)
        self._level_kgmps = self.capacity_kgmps
        self._at_s = -math.inf

    def level_kgmps(self, time_s: float) -> float:
        """What the bucket holds at ``time_s`` (simulated s)."""
        return min(self.capacity_kgmps, self._level_kgmps + max(time_s - self._at_s, 0.0) * self.refill_kgmps_per_s)

    def draw(self, momentum_kgmps: float, time_s: float, what: str) -> None:
        """Take ``momentum_kgmps`` at ``time_s``; ValueError (nothing taken) when the bucket holds less."""
        level = self.level_kgmps(time_s)
        if momentum_kgmps > self.capacity_kgmps:
            raise ValueError(f"{what} of {momentum_kgmps:.1f} N s is beyond the {self.capacity_kgmps:.0f} N s limit")
        if momentum_kgmps > level:
            raise ValueError(f"{what} of {momentum_kgmps:.1f} N s refused: {level:.1f} N s left of the momentum "
                             f"budget ({self.capacity_kgmps:.0f} N s, refilled at {self.refill_kgmps_per_s:.0f} N s/s)")
        self._level_kgmps, self._at_s = level - momentum_kgmps, time_s


#: Footholds answer states: those of states published in the last ANSWERABLE_S of simulated time are
#: taken (a longer delay makes them stale anyway); any other stamp is refused.
ANSWERABLE_S = 1.0


class LiveSimulation:
    """StarlETH trotting open-ended, with commands, footholds and disturbances arriving any time.

    Parameters
    ----------
    config : the simulation's controller/cost/physics configuration.
    foothold_timeout_s : an external foothold older than this (sim time) is stale: the IP rule answers.
    command_timeout_s : no command for this long (sim time) → the target decays to zero (0 disables).
    reset_on_fall : after a fall, restart from the standing keyframe (the fall is counted either way).
    fallback : the policy used when external footholds are stale (default: the IP rule).
    momentum_budget_kgmps, momentum_refill_kgmps_per_s : the :class:`MomentumBudget` that pushes (their
        impulse) and ball throws (the ball's momentum, 4 kg times its speed) draw from: at most
        ``momentum_budget_kgmps`` at once (also the largest single push), refilled at
        ``momentum_refill_kgmps_per_s`` of simulated time.

    External footholds are refused whole (``ValueError``, counted in ``counters.rejected_footholds``)
    when a component is not finite or lies beyond ``foothold_bound_m``, the leg's full length (HAA to
    foot centre at full extension, from the model: 0.48 m; no foot touches down farther from its hip;
    the policy's clamp, 0.40 m, and the IP rule's, 0.25 m, lie within it), and, when they name the
    state they answer (``state_key``), unless that state was published (:meth:`state_published`) in
    the last ``ANSWERABLE_S``.
    """

    def __init__(self, config: SimConfig | None = None, foothold_timeout_s: float = 0.1,
                 command_timeout_s: float = 0.5, reset_on_fall: bool = True,
                 fallback: FootholdPolicy | None = None, momentum_budget_kgmps: float = 200.0,
                 momentum_refill_kgmps_per_s: float = 50.0) -> None:
        if not (foothold_timeout_s > 0 and math.isfinite(foothold_timeout_s)):
            raise ValueError(f"foothold_timeout_s must be positive, got {foothold_timeout_s}")
        if not (command_timeout_s >= 0 and math.isfinite(command_timeout_s)):
            raise ValueError(f"command_timeout_s must be >= 0, got {command_timeout_s}")
        self.external = ExternalPolicy(fallback or InvertedPendulumPolicy(), max_age_s=foothold_timeout_s)
        self.sim = Simulation(config, policy=self.external, with_ball=True)
        self.momentum = MomentumBudget(momentum_budget_kgmps, momentum_refill_kgmps_per_s)
        g = self.sim.robot.geometry
        #: the largest foothold component taken, m: the leg's full length (see the class)
        self.foothold_bound_m = g.hip_length_m + g.thigh_length_m + g.shank_length_m
        self._published: dict[Any, float] = {}  # state key -> simulated time it was published
        self.command_timeout_s = float(command_timeout_s)
        self.reset_on_fall = bool(reset_on_fall)
        self.counters = LiveCounters()
        self._impulses: list[ImpulseApplier] = []
        self._last_command_s = 0.0
        self._timed_out = False
        self._sources = ["fallback"] * 4
        #: who answers the foothold queries now: "fallback" (the IP rule) until external footholds
        #: arrive, "external" while they are fresh
        self.foothold_source = "fallback"
        self.sim.reset()

    # ---------------------------------------------------------------- inputs
    @property
    def time_s(self) -> float:
        return float(self.sim.robot.data.time)

    @property
    def dt_s(self) -> float:
        return float(self.sim.controller.dt)

    def set_command(self, vx_mps: float, vy_mps: float = 0.0, wz_radps: float = 0.0) -> None:
        """New velocity command target (heading frame). NaN/inf raise ValueError; out of range is clamped."""
        try:
            self.sim.controller.set_command(vx_mps, vy_mps, wz_radps)
        except ValueError:
            self.counters.rejected_commands += 1
            raise
        self._last_command_s = self.time_s
        self._timed_out = False

    def state_published(self, key: Any) -> None:
        """A state stamped ``key`` (any hashable: the node passes the stamp in integer ns) was published
        now: footholds that name it (``set_footholds(..., state_key=key)``) are taken for
        ``ANSWERABLE_S``."""
        now = self.time_s
        published = self._published
        published[key] = now
        if len(published) > 64:
            while published and now - next(iter(published.values())) > ANSWERABLE_S:
                del published[next(iter(published))]

    def set_footholds(self, footholds_xy: np.ndarray, stamp_s: float | None = None,
                      legs: tuple[int, ...] = (0, 1, 2, 3), state_key: Any = None) -> None:
        """Footholds (n, 2) relative to the hips, heading frame, m, for ``legs`` (LF, RF, LH, RH order),
        answering the state stamped ``stamp_s`` (default: now). They are used while fresh by their stamp
        and by their arrival (now), see :class:`~sim_bridge.footholds.ExternalPolicy`. Refused whole,
        ValueError and counted: NaN/inf, a component beyond ``foothold_bound_m``, a stamp in the future,
        or a ``state_key`` that names no state published in the last ``ANSWERABLE_S``."""
        xy = np.asarray(footholds_xy, dtype=float).reshape(-1, 2)
        if xy.shape[0] != len(legs):
            raise ValueError(f"{xy.shape[0]} footholds for {len(legs)} legs")
        now = self.time_s
        stamp = now if stamp_s is None else float(stamp_s)
        problem = None
        if not np.all(np.isfinite(xy)):
            problem = "footholds contain NaN or inf"
        elif np.abs(xy).max() > self.foothold_bound_m:
            problem = (f"foothold component {np.abs(xy).max():.3g} m is beyond the leg's reach "
                       f"({self.foothold_bound_m:.3f} m from the hip)")
        elif state_key is not None and state_key not in self._published:
            problem = (f"footholds stamped {stamp:.9f} s answer no state published in the last {ANSWERABLE_S:g} s "
                       "(stamped in the future, or from before a restart)")
        elif not stamp <= now:
            problem = f"footholds stamped {stamp:.9f} s are from the future (simulated time {now:.9f} s)"
        if problem is not None:
            self.counters.rejected_footholds += 1
            raise ValueError(problem)
        for leg, a in zip(legs, xy):
            self.external.set_foothold(leg, a, stamp, arrival_s=now)
        self.counters.footholds_received += 1

    def push(self, ix_kgmps: float, iy_kgmps: float, frame: str = "heading", duration_s: float = 0.01) -> Impulse:
        """Apply an impulse (N s) to the torso now, through the one impulse definition.

        ``frame``: "heading" (x along the torso's heading, y to its left) or "world" (odom x, y).
        ValueError (counted in ``counters.rejected_impulses``) when not finite or over the momentum budget.
        """
        if frame == "world":
            yaw = self.sim.controller.state.yaw_rad
            c, s = math.cos(yaw), math.sin(yaw)
            ix_kgmps, iy_kgmps = c * ix_kgmps + s * iy_kgmps, -s * ix_kgmps + c * iy_kgmps
        elif frame != "heading":
            raise ValueError(f"impulse frame must be 'heading' or 'world', got {frame!r}")
        try:
            impulse = Impulse(float(ix_kgmps), float(iy_kgmps), time_s=self.time_s, duration_s=duration_s)
            self.momentum.draw(impulse.magnitude_kgmps, self.time_s, "impulse")
        except ValueError:
            self.counters.rejected_impulses += 1
            raise
        self._impulses.append(ImpulseApplier(self.sim.robot, impulse))
        self.counters.impulses += 1
        return impulse

    def throw_ball(self, speed_mps: float = 6.0, direction_rad: float = math.pi / 2,
                   distance_m: float = 0.8) -> BallThrow:
        """Throw the 4 kg ball at the torso now, from ``direction_rad`` (heading frame, pi/2 = from the left).
        ValueError (counted in ``counters.rejected_balls``) when invalid or over the momentum budget
        (the ball's momentum, 4 kg times ``speed_mps``)."""
        try:
            if not (math.isfinite(speed_mps) and 0 < speed_mps <= 30 and math.isfinite(direction_rad)):
                raise ValueError(f"ball throw needs 0 < speed <= 30 m/s and a finite direction, got {speed_mps}, "
                                 f"{direction_rad}")
            self.momentum.draw(self.sim.ball.mass_kg * speed_mps, self.time_s, "ball throw")
        except ValueError:
            self.counters.rejected_balls += 1
            raise
        throw = BallThrow(time_s=self.time_s, speed_mps=float(speed_mps), direction_rad=float(direction_rad),
                          distance_m=float(distance_m))
        self.sim.ball.throw(throw)
        self.counters.balls += 1
        return throw

    # ------------------------------------------------------------------ tick
    def step(self) -> str | None:
        """One control tick. Returns the failure reason when the robot fell during it (else None)."""
        sim = self.sim
        d = sim.robot.data
        now = self.time_s
        if self.command_timeout_s > 0 and not self._timed_out and now - self._last_command_s > self.command_timeout_s:
            target = sim.controller.command.target
            if any(abs(v) > 0 for v in target):
                logger.warning("no velocity command for %.2f s: decaying the command to zero", self.command_timeout_s)
                self.counters.command_timeouts += 1
            sim.controller.set_command(0.0, 0.0, 0.0)
            self._timed_out = True
        stale_before = self.external.stale_count
        if self._impulses:
            sim.robot.base_applied_force[:] = 0.0
            for applier in self._impulses:
                applier.apply(now, self.dt_s)
            self._impulses = [a for a in self._impulses if not a.done]
        failure: str | None
        try:
            failure = sim.tick()
        except (ValueError, ArithmeticError) as exc:
            logger.warning("simulation diverged at t = %.3f s: %s", now, exc)
            failure = "diverged"
        self.counters.ticks += 1
        fell_back = self.external.stale_count > stale_before
        if fell_back and self.foothold_source == "external":
            self.counters.fallbacks += 1
            self.counters.last_fallback_delay_s = now - self.external.newest_stamp_s
            logger.debug("external footholds stale (newest %.3f s old): the fallback rule steps",
                         self.counters.last_fallback_delay_s)
        if fell_back:
            self.foothold_source = "fallback"
        elif self.external.stale_count == stale_before and self.external.any_fresh(now):
            self.foothold_source = "external"
        self._sources = ["fallback" if fell_back else "external"] * 4
        if failure is not None:
            self.counters.falls += 1
            self.counters.fall_reasons.append(failure)
            logger.warning("%s fell at t = %.2f s (%s)%s", self.sim.robot.spec.title, now, failure,
                           ": resetting to the standing keyframe" if self.reset_on_fall else "")
            if self.reset_on_fall:
                t = d.time
                target = tuple(sim.controller.command.target)
                sim.reset(target)
                d.time = t  # sim time keeps running (the /clock must stay monotonic)
                self._impulses.clear()
        return failure

    def snapshot(self) -> TickState:
        """The state the controller acted on in the last tick (see :func:`tick_state`)."""
        return tick_state(self.sim, tuple(self._sources), self.counters.falls)


def tick_state(sim: Simulation, foothold_source: tuple[str, ...] = ("controller",) * 4, falls: int = 0) -> TickState:
    """The state ``sim``'s controller acted on in its last tick; its time stamp is that tick's start.

    Everything comes from one instant: the controller's view (``FootholdState``) and joint readings
    taken at the start of the tick, the torques and contact forces of that tick. So a policy fed the
    messages of this state sees exactly what the simulated controller's policy saw. The one
    definition of "a tick as published", for the sim bridge node and the trainer's bags alike.
    """
    r, c = sim.robot, sim.controller
    st = c.state
    rot = _rotation_zyx(st.yaw_rad, st.pitch_rad, st.roll_rad)
    d = r.data
    acc_world = d.qacc[r.root_dof:r.root_dof + 3] - sim.model.opt.gravity
    return TickState(
        time_s=float(st.time_s),
        base_position_world=st.base_position_world.copy(),
        base_quaternion_wxyz=_quaternion_from_rotation(rot),
        base_linear_velocity_body=st.base_linear_velocity_body.copy(),
        base_angular_velocity_body=st.base_angular_velocity_body.copy(),
        base_linear_acceleration_body=rot.T @ acc_world,
        joint_names=r.joint_names,
        leg_names=r.legs,
        joint_positions=np.array(c.joint_positions, dtype=float),
        joint_velocities=np.array(c.joint_velocities, dtype=float),
        joint_torques=np.array(r.joint_torques),
        swing_phase=st.swing_phase.copy(),
        stance_phase=st.stance_phase.copy(),
        foot_normal_force_n=np.array(r.foot_normal_forces()),
        foot_position_world=st.foot_position_world.copy(),
        foot_target_world=np.array(c._target, dtype=float).reshape(4, 3),
        command=(st.command_vx_mps, st.command_vy_mps, st.command_wz_radps),
        foothold_source=tuple(foothold_source),
        falls=falls,
        ball_position_world=(r.ball_position.copy()
                             if sim.ball is not None and sim.ball.thrown else None),
    )


def _rotation_zyx(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy, cp, sp, cr, sr = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _quaternion_from_rotation(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix, w >= 0."""
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q if q[0] >= 0 else -q


__all__ = ["ANSWERABLE_S", "LiveCounters", "LiveSimulation", "MomentumBudget", "TickState", "tick_state"]
