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

import numpy as np

from .disturbances import BallThrow, Impulse, ImpulseApplier
from .footholds import ExternalPolicy, FootholdPolicy, InvertedPendulumPolicy
from .robot import JOINT_NAMES, LEGS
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
    footholds_received: int = 0
    rejected_footholds: int = 0
    #: switches from external footholds to the fallback rule (the foothold source died or lagged)
    fallbacks: int = 0
    #: at the last switch: simulated time from the newest external foothold's stamp to the first
    #: fallback answer (the stale timeout plus the wait for a swing leg to ask), s
    last_fallback_delay_s: float = float("nan")


class LiveSimulation:
    """StarlETH trotting open-ended, with commands, footholds and disturbances arriving any time.

    Parameters
    ----------
    config : the simulation's controller/cost/physics configuration.
    foothold_timeout_s : an external foothold older than this (sim time) is stale: the IP rule answers.
    command_timeout_s : no command for this long (sim time) → the target decays to zero (0 disables).
    reset_on_fall : after a fall, restart from the standing keyframe (the fall is counted either way).
    fallback : the policy used when external footholds are stale (default: the IP rule).
    """

    def __init__(self, config: SimConfig | None = None, foothold_timeout_s: float = 0.1,
                 command_timeout_s: float = 0.5, reset_on_fall: bool = True,
                 fallback: FootholdPolicy | None = None) -> None:
        if not (foothold_timeout_s > 0 and math.isfinite(foothold_timeout_s)):
            raise ValueError(f"foothold_timeout_s must be positive, got {foothold_timeout_s}")
        if not (command_timeout_s >= 0 and math.isfinite(command_timeout_s)):
            raise ValueError(f"command_timeout_s must be >= 0, got {command_timeout_s}")
        self.external = ExternalPolicy(fallback or InvertedPendulumPolicy(), max_age_s=foothold_timeout_s)
        self.sim = Simulation(config, policy=self.external, with_ball=True)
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

    def set_footholds(self, footholds_xy: np.ndarray, stamp_s: float | None = None,
                      legs: tuple[int, ...] = (0, 1, 2, 3)) -> None:
        """Footholds (n, 2) relative to the hips, heading frame, m, for ``legs`` (LF, RF, LH, RH order)."""
        xy = np.asarray(footholds_xy, dtype=float).reshape(-1, 2)
        if xy.shape[0] != len(legs):
            raise ValueError(f"{xy.shape[0]} footholds for {len(legs)} legs")
        if not np.all(np.isfinite(xy)):
            self.counters.rejected_footholds += 1
            raise ValueError("footholds contain NaN or inf")
        stamp = self.time_s if stamp_s is None else float(stamp_s)
        for leg, a in zip(legs, xy):
            self.external.set_foothold(leg, a, stamp)
        self.counters.footholds_received += 1

    def push(self, ix_nsec: float, iy_nsec: float, frame: str = "heading", duration_s: float = 0.01) -> Impulse:
        """Apply an impulse (N s) to the torso now, through the one impulse definition.

        ``frame``: "heading" (x along the torso's heading, y to its left) or "world" (odom x, y).
        """
        if frame == "world":
            yaw = self.sim.controller.state.yaw_rad
            c, s = math.cos(yaw), math.sin(yaw)
            ix_nsec, iy_nsec = c * ix_nsec + s * iy_nsec, -s * ix_nsec + c * iy_nsec
        elif frame != "heading":
            raise ValueError(f"impulse frame must be 'heading' or 'world', got {frame!r}")
        impulse = Impulse(float(ix_nsec), float(iy_nsec), time_s=self.time_s, duration_s=duration_s)
        self._impulses.append(ImpulseApplier(self.sim.robot, impulse))
        self.counters.impulses += 1
        return impulse

    def throw_ball(self, speed_mps: float = 6.0, direction_rad: float = math.pi / 2,
                   distance_m: float = 0.8) -> BallThrow:
        """Throw the 4 kg ball at the torso now, from ``direction_rad`` (heading frame, pi/2 = from the left)."""
        if not (math.isfinite(speed_mps) and 0 < speed_mps <= 30 and math.isfinite(direction_rad)):
            raise ValueError(f"ball throw needs 0 < speed <= 30 m/s and a finite direction, got {speed_mps}, {direction_rad}")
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
        elif self.external.stale_count == stale_before and now - self.external.newest_stamp_s <= self.external.max_age_s:
            self.foothold_source = "external"
        self._sources = ["fallback" if fell_back else "external"] * 4
        if failure is not None:
            self.counters.falls += 1
            self.counters.fall_reasons.append(failure)
            logger.warning("StarlETH fell at t = %.2f s (%s)%s", now, failure,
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
        joint_names=JOINT_NAMES,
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


__all__ = ["LEGS", "LiveCounters", "LiveSimulation", "TickState", "tick_state"]
