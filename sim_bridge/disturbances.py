"""Disturbances on StarlETH: the one definition of a torso impulse, and the thrown 4 kg ball.

Impulse (the paper's I_x, I_y in kg m/s, x = heading, y = lateral): applied as a constant horizontal
force ``I / duration_s`` on the torso's centre of mass through ``xfrc_applied`` for ``duration_s``
(default 10 ms = 4 control ticks), in the heading frame frozen at the impulse's onset. A force window,
not a velocity jump, so that the stance legs' contacts and the controller act during the push as on
a real robot; the torso's linear momentum changes by exactly I (plus whatever the contacts add).

Ball: a real MuJoCo body (``ball`` in the MJCF, 4 kg) parked above the scene and held still by an
applied force until thrown; ``throw`` sets its position and velocity so that it flies at the torso
from a given horizontal direction with the given speed (6 m/s), compensating gravity so that it
arrives at torso height. :class:`BallImpactMeter` measures whether it hit the robot and the momentum
it delivered.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .robot import Robot

IMPULSE_METHOD = "force_window"  # recorded in results: how impulses are applied


@dataclass(frozen=True)
class Impulse:
    """A horizontal impulse on the torso: ``(ix_kgmps, iy_kgmps)`` kg m/s in the heading frame at ``time_s``."""

    ix_kgmps: float
    iy_kgmps: float
    time_s: float
    duration_s: float = 0.01

    def __post_init__(self) -> None:
        for name in ("ix_kgmps", "iy_kgmps", "time_s", "duration_s"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"impulse {name} must be finite")
        if self.duration_s <= 0.0:
            raise ValueError("impulse duration_s must be > 0")

    @property
    def magnitude_kgmps(self) -> float:
        return math.hypot(self.ix_kgmps, self.iy_kgmps)


class ImpulseApplier:
    """Applies an :class:`Impulse` through ``data.xfrc_applied`` of the torso, tick by tick."""

    def __init__(self, robot: Robot, impulse: Impulse | None) -> None:
        self.robot = robot
        self.impulse = impulse
        self._force_world: np.ndarray | None = None
        self.applied_kgmps = np.zeros(2)  # integral of the applied force (world x, y), N s
        self.started = False
        self.done = impulse is None

    def apply(self, time_s: float, dt_s: float) -> None:
        """Set the torso's applied force for the physics step starting at ``time_s``."""
        if self.done:
            return
        imp = self.impulse
        force = self.robot.base_applied_force
        # step k covers [t, t + dt): apply while the step's midpoint lies in the window
        mid = time_s + 0.5 * dt_s
        if mid < imp.time_s:
            return
        if mid >= imp.time_s + imp.duration_s:
            force[:] = 0.0
            self.done = True
            return
        if self._force_world is None:
            rot = self.robot.base_rotation
            yaw = math.atan2(rot[1, 0], rot[0, 0])
            c, s = math.cos(yaw), math.sin(yaw)
            n_steps = max(1, round(imp.duration_s / dt_s))
            scale = 1.0 / (n_steps * dt_s)  # exact impulse whatever the rounding of the window
            self._force_world = np.array([(c * imp.ix_kgmps - s * imp.iy_kgmps) * scale,
                                          (s * imp.ix_kgmps + c * imp.iy_kgmps) * scale, 0.0])
            self._steps_left = n_steps
            self.started = True
        if self._steps_left > 0:
            force[:] = self._force_world
            self.applied_kgmps += self._force_world[:2] * dt_s
            self._steps_left -= 1
        else:
            force[:] = 0.0
            self.done = True


@dataclass(frozen=True)
class BallThrow:
    """The paper's qualitative test: a ball (the MJCF's, 4 kg) thrown at the torso.

    ``direction_rad``: horizontal direction *from which* the ball comes, in the heading frame at the
    throw (0 = from straight ahead, pi/2 = from the left). ``distance_m``: horizontal start distance
    from the torso. The ball is aimed at where the torso will be (constant-velocity prediction).
    """

    time_s: float
    speed_mps: float = 6.0
    direction_rad: float = math.pi / 2
    distance_m: float = 0.8
    height_offset_m: float = 0.0  # aim above (+) / below (-) the torso origin

    def momentum_kgmps(self, mass_kg: float) -> tuple[float, float]:
        """The horizontal momentum a ball of ``mass_kg`` is thrown with, heading frame at the throw, kg m/s:
        ``m v (-cos d, -sin d)`` (it flies towards the torso from direction d)."""
        p = mass_kg * self.speed_mps
        return (-p * math.cos(self.direction_rad), -p * math.sin(self.direction_rad))


class Ball:
    """Parks, holds and throws the ball body."""

    PARK_POSITION = np.array([0.0, 0.0, 30.0])

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        m = robot.model
        self.mass_kg = float(m.body_mass[robot.ball_body])
        self._g = -float(m.opt.gravity[2])
        self.thrown = False

    def park(self) -> None:
        r = self.robot
        r.ball_position[:] = self.PARK_POSITION
        r.ball_quaternion[:] = (1.0, 0.0, 0.0, 0.0)
        r.ball_linear_velocity_world[:] = 0.0
        r.ball_angular_velocity_body[:] = 0.0
        wrench = r.ball_applied_wrench
        wrench[:] = 0.0
        wrench[2] = self.mass_kg * self._g  # hold it against gravity (force z)
        self.thrown = False

    def throw(self, throw: BallThrow) -> None:
        r = self.robot
        rot = r.base_rotation
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        ang = yaw + throw.direction_rad
        u = np.array([math.cos(ang), math.sin(ang)])  # from torso towards the ball's start
        flight_s = throw.distance_m / throw.speed_mps
        target = r.base_position + r.base_linear_velocity_world * flight_s
        start = np.array([target[0] + u[0] * throw.distance_m, target[1] + u[1] * throw.distance_m,
                          target[2] + throw.height_offset_m])
        vz = 0.5 * self._g * flight_s  # rises and falls back to the aim height on arrival
        r.ball_position[:] = start
        r.ball_linear_velocity_world[:] = (-u[0] * throw.speed_mps, -u[1] * throw.speed_mps, vz)
        r.ball_angular_velocity_body[:] = 0.0
        r.ball_applied_wrench[:] = 0.0
        self.thrown = True


class BallImpactMeter:
    """Whether the thrown ball hit the robot, and the horizontal momentum it delivered, measured in MuJoCo.

    Definition: a control tick *touches* the robot when, after the tick, MuJoCo's contact list holds a
    contact between the ball's geom and any geom but the floor (the contacts of the tick's last physics
    step: the ones that acted in it at the nominal 400 Hz step). The ball *hit* when some tick touched.
    The *momentum delivered* is the horizontal momentum the ball lost over the touching ticks,
    ``m_ball (v_before - v_after)`` summed over them: by Newton's third law the horizontal impulse of the
    ball's contacts on the robot (gravity is vertical; a tick where the ball also touches the floor adds
    that contact's friction, rare). It is given in the heading frame frozen at the throw (x = heading,
    y = left), the frame of the impulse protocol's I_x, I_y; ``incoming_kgmps`` is the ball's horizontal
    momentum at the throw in that frame (:meth:`BallThrow.momentum_kgmps`).
    """

    def __init__(self, robot: StarlETH, throw: BallThrow, mass_kg: float) -> None:
        self.robot = robot
        self.mass_kg = float(mass_kg)
        m = robot.model
        self._ball_geom = int(m.geom("ball").id)
        self._floor_geom = int(robot.floor_geom)
        rot = robot.base_rotation
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        self._c, self._s = math.cos(yaw), math.sin(yaw)
        self.incoming_kgmps = throw.momentum_kgmps(self.mass_kg)
        self.hit = False
        self._delivered_world = [0.0, 0.0]
        self._v_before = (0.0, 0.0)

    def before_tick(self) -> None:
        v = self.robot.ball_linear_velocity_world
        self._v_before = (float(v[0]), float(v[1]))

    def after_tick(self) -> None:
        d = self.robot.data
        if d.ncon == 0:
            return
        geom = d.contact.geom[:d.ncon]
        ball = geom == self._ball_geom
        with_ball = ball.any(axis=1)
        if not with_ball.any():
            return
        other = np.where(ball[with_ball][:, 0], geom[with_ball][:, 1], geom[with_ball][:, 0])
        if not (other != self._floor_geom).any():
            return
        self.hit = True
        v = self.robot.ball_linear_velocity_world
        self._delivered_world[0] += self.mass_kg * (self._v_before[0] - float(v[0]))
        self._delivered_world[1] += self.mass_kg * (self._v_before[1] - float(v[1]))

    @property
    def delivered_kgmps(self) -> tuple[float, float]:
        """The momentum delivered (heading frame at the throw), kg m/s."""
        x, y = self._delivered_world
        c, s = self._c, self._s
        return (c * x + s * y, -s * x + c * y)
