"""Rollouts of StarlETH + trot controller in MuJoCo: one case in, cost / failure / logs out.

A :class:`Case` is everything that defines a run (command, impulse, ball, durations); a
:class:`Simulation` owns one model/data/controller and runs cases (reusable, so a worker process
loads the model once); :func:`rollout` is the one-call form. A run trots from the standing keyframe
for ``warmup_s`` (reaching the gait's limit cycle), then the evaluation window of ``duration_s``
starts -- at the impulse's onset when there is one -- and eq. (9)'s cost is integrated over it.

Divergence (NaN, MuJoCo's bad-acceleration reset, absurd speeds) ends the run as a *failure* with
reason ``"diverged"``; it never raises.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import mujoco
import numpy as np

from .actuators import ActuatorParameters, SeriesElasticActuators
from .controller import ControllerParameters, TrotController
from .cost import CostAccumulator, CostWeights, FailureCriteria
from .disturbances import IMPULSE_METHOD, Ball, BallImpactMeter, BallThrow, Impulse, ImpulseApplier
from .footholds import FootholdPolicy, FootholdRecorder
from .robot import Robot, as_rows, load_model

logger = logging.getLogger(__name__)

PHYSICS_VARIANTS = ("nominal", "perturbed")
#: The keys of a physics set-up written out (``PhysicsVariant.named("friction=0.4,torso_mass=1.2")``), each
#: with the field it sets.
PHYSICS_KEYS: dict[str, str] = {"timestep": "timestep_s", "friction": "foot_friction",
                                "contact_timeconst": "contact_timeconst_s", "torso_mass": "torso_mass_scale"}
_BAD_WARNINGS = np.array([int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADCTRL,
                                             mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS)])


@dataclass
class PhysicsVariant:
    """Changes to the nominal MJCF for a second physics set-up (the paper validated in another engine)."""

    name: str = "nominal"
    timestep_s: float | None = None  # physics step (the controller stays at 400 Hz)
    foot_friction: float | None = None
    contact_timeconst_s: float | None = None  # foot solref[0]: contact softness
    torso_mass_scale: float = 1.0  # the controller keeps assuming the nominal mass

    @classmethod
    def named(cls, name: str) -> "PhysicsVariant":
        """``nominal``, ``perturbed`` (step 1.25 ms, foot friction 0.65, contact time constant 10 ms, torso
        +10 %), or a set-up written out: ``KEY=VALUE,...`` with the keys of :data:`PHYSICS_KEYS` (``timestep``
        s, ``friction`` of the feet, ``contact_timeconst`` s of the feet's contacts: larger is softer,
        ``torso_mass`` the torso's mass and inertia as a multiple of the nominal one, which the controller keeps
        assuming), optionally after ``nominal`` or ``perturbed`` as the first item, whose values the others
        replace: e.g. ``perturbed,friction=0.4``. ``ValueError`` says what is wrong."""
        text = str(name).strip()
        if text == "nominal":
            return cls()
        if text == "perturbed":
            return cls(name="perturbed", timestep_s=0.00125, foot_friction=0.65, contact_timeconst_s=0.01,
                       torso_mass_scale=1.10)
        items = [item.strip() for item in text.split(",")]
        if "=" not in text or not all(items):
            raise ValueError(f"unknown physics set-up {name!r}: {' or '.join(PHYSICS_VARIANTS)}, or KEY=VALUE,... "
                             f"with keys {', '.join(PHYSICS_KEYS)} (e.g. friction=0.4,torso_mass=1.2)")
        start = cls.named(items.pop(0)) if items[0] in PHYSICS_VARIANTS else cls()
        values: dict[str, float] = {}
        for item in items:
            key, sep, value = (part.strip() for part in item.partition("="))
            if not sep or key not in PHYSICS_KEYS:
                raise ValueError(f"physics set-up {name!r}: {item!r} is not KEY=VALUE with a key of "
                                 f"{', '.join(PHYSICS_KEYS)}")
            if key in values:
                raise ValueError(f"physics set-up {name!r}: {key} given twice")
            try:
                number = float(value)
            except ValueError:
                raise ValueError(f"physics set-up {name!r}: {key}={value!r} is not a number") from None
            if not (math.isfinite(number) and number > 0.0):
                raise ValueError(f"physics set-up {name!r}: {key} must be a finite number > 0, got {value!r}")
            values[key] = number
        if values.get("timestep", 0.0) > 0.01:
            raise ValueError(f"physics set-up {name!r}: timestep {values['timestep']} s is more than 10 ms")
        return replace(start, name=text, **{PHYSICS_KEYS[k]: v for k, v in values.items()})

    def check_timestep(self, control_period_s: float) -> None:
        """``ValueError`` unless the control period is a whole number of this set-up's physics steps (a set-up
        that keeps the MJCF's step: nothing to check here)."""
        if self.timestep_s is None:
            return
        n = round(control_period_s / self.timestep_s)
        if n < 1 or abs(n * self.timestep_s - control_period_s) > 1e-9:
            raise ValueError(f"physics set-up {self.name!r}: the control period ({control_period_s * 1e3:g} ms) must be "
                             f"a whole number of physics steps ({self.timestep_s * 1e3:g} ms)")

    def apply(self, model: mujoco.MjModel, robot: StarlETH) -> None:
        if self.timestep_s is not None:
            model.opt.timestep = self.timestep_s
        for g in robot.foot_geom:
            if self.foot_friction is not None:
                model.geom_friction[g, 0] = self.foot_friction
            if self.contact_timeconst_s is not None:
                model.geom_solref[g, 0] = self.contact_timeconst_s
        if self.torso_mass_scale != 1.0:
            b = robot.base_body
            model.body_mass[b] *= self.torso_mass_scale
            model.body_inertia[b] *= self.torso_mass_scale


@dataclass
class SimConfig:
    """Controller, cost and failure parameters plus the physics variant of a simulation, and the robot:
    a shipped robot's name or a robot folder's path (:mod:`sim_bridge.robots`). The defaults are
    StarlETH's; :func:`sim_bridge.config.sim_config_for` gives another robot's (its ``robot.yaml``'s
    overrides applied)."""

    robot: str = "starleth"
    controller: ControllerParameters = field(default_factory=ControllerParameters)
    cost: CostWeights = field(default_factory=CostWeights)
    failure: FailureCriteria = field(default_factory=FailureCriteria)
    physics: PhysicsVariant = field(default_factory=PhysicsVariant)
    actuators: ActuatorParameters = field(default_factory=ActuatorParameters)


@dataclass(frozen=True)
class Case:
    """One rollout's scenario. Times are from the start of the run (the standing keyframe), s."""

    command: tuple[float, float, float] = (0.0, 0.0, 0.0)  # v_x m/s, v_y m/s, omega_z rad/s (heading frame)
    impulse: Impulse | None = None
    ball: BallThrow | None = None
    warmup_s: float = 2.0
    duration_s: float = 5.0
    initial_cycle_phase: float = 0.0
    #: What identifies the run for a policy drawing random numbers per run (``FootholdPolicy.start_run``):
    #: non-negative integers, e.g. (protocol seed, case index); () for none.
    run_seed: tuple[int, ...] = ()

    @property
    def window_start_s(self) -> float:
        """Start of the costed window: the impulse's onset if any, else the end of the warm-up."""
        return self.impulse.time_s if self.impulse is not None else self.warmup_s

    @property
    def end_s(self) -> float:
        return self.window_start_s + self.duration_s


@dataclass
class RolloutResult:
    """What a rollout returns. ``log`` and ``footholds`` are filled only when asked for."""

    cost: float
    cost_terms: dict[str, float]
    failed: bool
    failure_reason: str | None
    failure_time_s: float | None
    sim_time_s: float
    wall_time_s: float
    impulse_applied_kgmps: tuple[float, float]  # world frame, as integrated from the applied force
    impulse_cycle_phase: float | None  # gait cycle phase at the impulse's onset
    impulse_method: str
    events: dict[str, int]
    #: Index of the first swing event (lift-off, counted over all legs from the start of the run) that
    #: begins inside the costed window, and the total number of swing events: what a
    #: ``CorrectedPolicy(first_event=...)`` with one correction per event needs.
    first_window_swing_event: int = 0
    swing_events: int = 0
    #: A thrown ball (``Case.ball``; None without one), :class:`sim_bridge.disturbances.BallImpactMeter`'s
    #: figures: whether it touched the robot, the horizontal momentum it delivered (kg m/s, heading frame
    #: at the throw; (0, 0) when the run ended before the throw) and the one it is thrown with
    #: (:meth:`BallThrow.momentum_kgmps`).
    ball_hit: bool | None = None
    ball_delivered_kgmps: tuple[float, float] | None = None
    ball_incoming_kgmps: tuple[float, float] | None = None
    log: dict[str, np.ndarray] | None = None
    footholds: dict[str, np.ndarray] | None = None

    def summary(self) -> dict[str, Any]:
        """Flat scalars (for tables / JSON)."""
        out: dict[str, Any] = {"cost": self.cost, "failed": self.failed, "failure_reason": self.failure_reason,
                               "failure_time_s": self.failure_time_s, "sim_time_s": self.sim_time_s}
        out.update({f"cost_{k}": v for k, v in self.cost_terms.items()})
        return out


class Simulation:
    """A robot (``config.robot``; StarlETH by default) + trot controller + disturbances + cost on one
    MjModel/MjData (reusable across cases)."""

    def __init__(self, config: SimConfig | None = None, policy: FootholdPolicy | None = None,
                 model: mujoco.MjModel | None = None, with_ball: bool = False) -> None:
        """``with_ball``: keep the MJCF's ball body (needed for cases that throw it; ~20 % slower)."""
        self.config = config or SimConfig()
        self.model = model if model is not None else load_model(with_ball=with_ball, robot=self.config.robot)
        self.robot = Robot(self.model, spec=self.config.robot)
        nominal_mass = self.robot.mass_kg
        self.config.physics.apply(self.model, self.robot)
        self.controller = TrotController(self.robot, self.config.controller, policy)
        self.controller.assumed_mass_kg = nominal_mass  # the controller's model of the robot stays nominal
        dt_ctrl = self.config.controller.control_period_s
        self.substeps = max(1, round(dt_ctrl / self.model.opt.timestep))
        if abs(self.substeps * self.model.opt.timestep - dt_ctrl) > 1e-9:
            raise ValueError("the control period must be a multiple of the physics step")
        self.actuators = SeriesElasticActuators(self.config.actuators, dt_ctrl)
        self.ball = Ball(self.robot) if self.robot.has_ball else None
        self._joint_range = self.robot.joint_range
        self.cost = CostAccumulator(self.config.cost, self._joint_range)
        # views into MjData used every tick (its arrays never move)
        d = self.robot.data
        warnings = d.warning.number  # MuJoCo's warning counters
        bad = sorted(int(w) for w in _BAD_WARNINGS)
        if bad != list(range(bad[0], bad[0] + len(bad))):
            raise RuntimeError("expected contiguous MuJoCo BAD* warning codes")
        self._bad_warning_view = warnings[bad[0]:bad[-1] + 1]
        self._qpos_z_view = self.robot.base_position[2:3]
        self._root_v_view = self.robot.base_linear_velocity_world
        self._torso_touch_view = d.sensordata[self.robot.torso_touch_adr:self.robot.torso_touch_adr + 1]
        self._xmat_base_view = d.xmat[self.robot.base_body]
        self._upright_tilt = self._upright_r22 = math.nan  # see check_failure
        self._ctrl_view = self.robot.torque_commands
        self._actuator_force_view = d.actuator_force[as_rows(self.robot.actuator)]

    @property
    def policy(self) -> FootholdPolicy:
        return self.controller.policy

    @policy.setter
    def policy(self, policy: FootholdPolicy) -> None:
        self.controller.policy = policy

    def reset(self, command: tuple[float, float, float] = (0.0, 0.0, 0.0), cycle_phase: float = 0.0) -> None:
        """Standing keyframe, ball parked, controller reset with ``command`` as its target."""
        self.robot.reset_standing()
        self.robot.data.xfrc_applied[:] = 0.0
        if self.ball is not None:
            self.ball.park()
        mujoco.mj_forward(self.model, self.robot.data)
        self.controller.reset(cycle_phase)
        self.controller.set_command(*command)
        self.actuators.reset()

    def step(self) -> None:
        """One control tick: kinematics, controller, physics (``substeps`` MuJoCo steps)."""
        m, d = self.model, self.robot.data
        ctrl, act = self.controller, self.actuators
        enabled = act.enabled
        mujoco.mj_step1(m, d)
        ctrl.update(d.time, not enabled)  # with the actuator model, it writes data.ctrl
        if enabled:
            self._ctrl_view[:] = act.apply(ctrl.torque_command, ctrl.joint_velocities)
        mujoco.mj_step2(m, d)
        for _ in range(self.substeps - 1):
            mujoco.mj_step(m, d)

    def tick(self) -> str | None:
        """One control tick as every loop runs it (:meth:`run`, the live simulation, recording through
        ``run``'s ``on_tick``): controller and physics (:meth:`step`), then the failure test; returns the
        failure reason or None. Disturbances for the tick are applied by the caller before it.
        ``ValueError`` / ``ArithmeticError`` from NaN or inf inside the controller or the QP propagate: the
        caller counts them as a divergence."""
        self.step()
        return self.check_failure()

    def check_failure(self) -> str | None:
        """The failure reason after a tick, or None."""
        f = self.config.failure
        z = self._qpos_z_view.tolist()[0]
        if not math.isfinite(z) or any(self._bad_warning_view.tolist()):
            return "diverged"  # MuJoCo found NaN/inf/huge values (and reset or zeroed them)
        vx, vy, vz = self._root_v_view.tolist()
        if not (abs(vx) + abs(vy) + abs(vz) < f.max_speed_mps):
            return "diverged"
        if self._torso_touch_view.tolist()[0] > f.torso_contact_n and self._torso_on_floor():
            return "torso_contact"
        if z < f.min_height_m:
            return "low_height"
        r = self._xmat_base_view.tolist()
        tilt = f.max_tilt_rad
        if tilt != self._upright_tilt:
            # R22 = cos(roll) cos(pitch) above this: |roll| and |pitch| are both clearly below the limit
            # (a cheap pre-test of the exact angles below; 1e-6 covers any rounding of the matrix)
            self._upright_tilt = tilt
            self._upright_r22 = math.cos(tilt) + 1e-6 if 0.0 < tilt < math.pi / 2 else math.inf
        if r[8] > self._upright_r22:
            return None
        # exact ZYX roll and pitch of the torso
        roll = math.atan2(r[7], r[8])
        s = r[6]
        pitch = -math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
        if abs(roll) > f.max_tilt_rad or abs(pitch) > f.max_tilt_rad:
            return "tilt"
        return None

    def _torso_on_floor(self) -> bool:
        """Whether the torso geom touches the floor (the touch sensor also feels the ball)."""
        d, torso, floor = self.robot.data, self.robot.torso_geom, self.robot.floor_geom
        for i in range(d.ncon):
            c = d.contact[i]
            if (c.geom1 == torso and c.geom2 == floor) or (c.geom1 == floor and c.geom2 == torso):
                return True
        return False

    def run(self, case: Case, record_footholds: bool = False, log_every_ticks: int = 0,
            record_every_ticks: int = 4, on_tick: Callable[[int, str | None], Any] | None = None) -> RolloutResult:
        """Run ``case`` from the standing keyframe; see :class:`RolloutResult`.

        ``on_tick(tick, failure)``, when given, is called after every completed tick (the state the
        controller acted on is then :func:`sim_bridge.live.tick_state`'s), including the tick that
        fails; not after a tick that diverged inside the controller.
        """
        t_wall = time.perf_counter()
        ctrl = self.controller
        self.reset(case.command, case.initial_cycle_phase)
        ctrl.policy.start_run(case.run_seed)
        ctrl.recorder = FootholdRecorder(every_ticks=record_every_ticks) if record_footholds else None
        robot, d = self.robot, self.robot.data
        dt = ctrl.dt
        n_ticks = int(round(case.end_s / dt))
        window_tick = int(round(case.window_start_s / dt))
        impulse = ImpulseApplier(robot, case.impulse)
        ball_tick = None if case.ball is None else int(round(case.ball.time_s / dt))
        ball_meter: BallImpactMeter | None = None
        cost = self.cost
        cost.reset()
        log = _Log(robot, ctrl) if log_every_ticks > 0 else None
        failure: str | None = None
        failure_time: float | None = None
        impulse_phase: float | None = None
        ctrl_cmd = ctrl.command
        actuator_force = self._actuator_force_view
        first_window_event = 0
        if case.ball is not None and self.ball is None:
            raise ValueError("this case throws the ball: create the Simulation with with_ball=True")
        for tick in range(n_ticks):
            t = tick * dt
            if not impulse.done:
                was_started = impulse.started
                impulse.apply(d.time, dt)
                if impulse.started and not was_started:
                    impulse_phase = ctrl.gait.cycle_phase
            if ball_tick is not None and tick == ball_tick:
                self.ball.throw(case.ball)
                ball_meter = BallImpactMeter(robot, case.ball, self.ball.mass_kg)
            if ball_meter is not None:
                ball_meter.before_tick()
            try:
                failure = self.tick()
            except (ValueError, ArithmeticError) as exc:  # NaN/inf inside the controller or the QP
                logger.debug("rollout diverged at t=%.4f s: %s", t, exc)
                failure, failure_time = "diverged", t
                break
            if ball_meter is not None:
                ball_meter.after_tick()
            if tick == window_tick:
                first_window_event = ctrl.next_swing_event
            if tick >= window_tick:
                st = ctrl.state
                twist = ctrl.base_twist_body  # = st.base_linear/angular_velocity_body, as floats
                cost.add(dt, actuator_force.tolist(), ctrl.joint_positions, ctrl.joint_velocities,
                         twist, twist[5], st.base_height_m, st.roll_rad, st.pitch_rad, ctrl_cmd.target)
            if log is not None and tick % log_every_ticks == 0:
                log.append(t)
            if on_tick is not None:
                on_tick(tick, failure)
            if failure is not None:
                failure_time = t + dt
                break
        sim_time = d.time
        failed = failure is not None
        if failed:
            cost.fail(case.end_s - max(failure_time or 0.0, case.window_start_s))
        terms = cost.terms()
        total = float(sum(terms.values()))
        if not math.isfinite(total):
            total = float("inf")
        return RolloutResult(
            cost=total, cost_terms=terms, failed=failed, failure_reason=failure, failure_time_s=failure_time,
            sim_time_s=float(sim_time), wall_time_s=time.perf_counter() - t_wall,
            impulse_applied_kgmps=(float(impulse.applied_kgmps[0]), float(impulse.applied_kgmps[1])),
            impulse_cycle_phase=impulse_phase, impulse_method=IMPULSE_METHOD, events=dict(ctrl.events),
            first_window_swing_event=first_window_event, swing_events=ctrl.next_swing_event,
            ball_hit=None if case.ball is None else ball_meter is not None and ball_meter.hit,
            ball_delivered_kgmps=(None if case.ball is None else
                                 ball_meter.delivered_kgmps if ball_meter is not None else (0.0, 0.0)),
            ball_incoming_kgmps=case.ball.momentum_kgmps(self.ball.mass_kg) if case.ball is not None else None,
            log=log.arrays() if log is not None else None,
            footholds=ctrl.recorder.arrays() if ctrl.recorder is not None else None,
        )


class _Log:
    """Decimated time series of a rollout (for plots and the renderer)."""

    def __init__(self, robot: StarlETH, ctrl: TrotController) -> None:
        self.robot, self.ctrl = robot, ctrl
        self.rows: dict[str, list] = {k: [] for k in (
            "time_s", "base_position", "rpy", "base_linear_velocity_body", "base_angular_velocity_body",
            "command", "joint_positions", "joint_velocities", "joint_torques", "foot_positions", "leg_mode",
            "foot_targets", "foot_normal_forces", "ball_position", "qpos")}

    def append(self, t: float) -> None:
        r, c, d = self.robot, self.ctrl, self.robot.data
        st = c.state
        rw = self.rows
        rw["time_s"].append(t)
        rw["base_position"].append(r.base_position.copy())
        rw["rpy"].append((st.roll_rad, st.pitch_rad, st.yaw_rad))
        rw["base_linear_velocity_body"].append(st.base_linear_velocity_body.copy())
        rw["base_angular_velocity_body"].append(st.base_angular_velocity_body.copy())
        rw["command"].append(tuple(c.command.target))
        rw["joint_positions"].append(r.joint_positions)
        rw["joint_velocities"].append(r.joint_velocities)
        rw["joint_torques"].append(r.joint_torques)
        rw["foot_positions"].append(r.foot_positions)
        rw["leg_mode"].append(c.mode.copy())
        rw["foot_targets"].append(c._target.copy())
        rw["foot_normal_forces"].append(r.foot_normal_forces())
        rw["ball_position"].append(r.ball_position.copy() if r.has_ball else np.full(3, np.nan))
        rw["qpos"].append(d.qpos.copy())

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.rows.items()}


def rollout(case: Case, policy: FootholdPolicy | None = None, config: SimConfig | None = None,
            record_footholds: bool = False, log_every_ticks: int = 0) -> RolloutResult:
    """Run one case with ``policy`` (default: the IP rule) on a new :class:`Simulation`.

    The one-call form: it loads the model every time (~10 ms). To run many cases, keep a
    ``Simulation`` and call its :meth:`Simulation.run`.
    """
    sim = Simulation(config, policy=policy, with_ball=case.ball is not None)
    return sim.run(case, record_footholds=record_footholds, log_every_ticks=log_every_ticks)
