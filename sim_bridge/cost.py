"""The rollout cost of the paper's eq. (9) and the failure test.

``J = sum_i w_i C_i``: four running costs (energy, command-velocity violation, height instability,
orientation instability), three limit costs (joint position, joint velocity, power) and a failure
cost. The paper names the terms but publishes neither their exact form nor the weights; the forms
and weights below are ours (chosen so that a successful 5 s IP run costs O(10^3), the paper's order
of magnitude, with no single term dominating) and are kept here and in ``config/cost.yaml``.

Running terms are integrated over the evaluation window with the control period as dt:
  energy       sum_j |tau_j qd_j|                          [W]      -> J
  command      (v_x - v_x*)^2 + (v_y - v_y*)^2 + (r_hip (w_z - w_z*))^2 (body frame) [m^2/s^2]
  height       (h - h_nom)^2                               [m^2]
  orientation  roll^2 + pitch^2                            [rad^2]
  joint_position  sum_j max(0, |q_j - centre_j| - (half range_j - margin))   [rad]
  joint_velocity  sum_j max(0, |qd_j| - qd_max)            [rad/s]
  power           sum_j max(0, |tau_j qd_j| - P_max)       [W]
Failure (terminal): ``failure`` weight plus ``failure_per_s`` per second of the window not lived.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

TERMS: tuple[str, ...] = ("energy", "command", "height", "orientation", "joint_position", "joint_velocity",
                          "power", "failure")


@dataclass
class CostWeights:
    """Weights w_i of eq. (9) and the limits the limit costs use (see module docstring)."""

    energy: float = 1.0  # per J
    command: float = 2000.0  # per (m/s)^2 s
    height: float = 20000.0  # per m^2 s
    orientation: float = 2000.0  # per rad^2 s
    joint_position: float = 1000.0  # per rad s
    joint_velocity: float = 100.0  # per rad/s s
    power: float = 10.0  # per W s
    failure: float = 5000.0  # once, on failure
    failure_per_s: float = 1000.0  # per second of the window not completed
    nominal_height_m: float = 0.41
    hip_radius_m: float = 0.31  # |(0.2525, 0.185)|: scales the yaw-rate error to a velocity
    joint_position_margin_rad: float = 0.05
    max_joint_velocity_radps: float = 8.0  # STARLETH.md §1: 8-10 rad/s (estimate)
    max_power_w: float = 150.0  # per joint (estimate; 30 N m x 8 rad/s = 240 W peak)

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass
class FailureCriteria:
    """When a rollout counts as failed (the paper: the torso hits the ground)."""

    torso_contact_n: float = 1.0  # anything pressing on the torso shell (the floor, in practice)
    min_height_m: float = 0.20  # torso origin below this: fallen (nominal 0.41 m)
    max_tilt_rad: float = 1.0  # |roll| or |pitch| beyond this: tipped over
    max_speed_mps: float = 20.0  # a torso faster than this is numerically diverging


class CostAccumulator:
    """Integrates the running and limit costs tick by tick (cheap: a handful of numpy calls)."""

    def __init__(self, weights: CostWeights, joint_range: np.ndarray) -> None:
        self.weights = weights
        self._centre = joint_range.mean(axis=1)
        self._half = 0.5 * (joint_range[:, 1] - joint_range[:, 0]) - weights.joint_position_margin_rad
        self._centre_l = self._centre.tolist()
        self._half_l = self._half.tolist()
        self.reset()

    def reset(self) -> None:
        self.raw = dict.fromkeys(TERMS, 0.0)  # unweighted integrals
        self.duration_s = 0.0

    def add(self, dt_s: float, tau: list[float], q: list[float], qd: list[float], v_body: Sequence[float],
            wz: float, height_m: float, roll: float, pitch: float, cmd: list[float] | tuple[float, ...]) -> None:
        """Add one tick: joint torques / positions / velocities as lists of 12 (JOINT_NAMES order);
        ``v_body``: the torso velocity in the body frame (its first two components are used)."""
        w = self.weights
        raw = self.raw
        qd_max, p_max = w.max_joint_velocity_radps, w.max_power_w
        energy = over_q = over_qd = over_p = 0.0
        for t, v, x, c, h in zip(tau, qd, q, self._centre_l, self._half_l):
            power = abs(t * v)
            energy += power
            e = abs(x - c) - h
            if e > 0.0:
                over_q += e
            e = abs(v) - qd_max
            if e > 0.0:
                over_qd += e
            if power > p_max:
                over_p += power - p_max
        raw["energy"] += energy * dt_s
        vx, vy = float(v_body[0]), float(v_body[1])
        ex, ey = vx - cmd[0], vy - cmd[1]
        ez = w.hip_radius_m * (float(wz) - cmd[2])
        raw["command"] += (ex * ex + ey * ey + ez * ez) * dt_s
        dh = height_m - w.nominal_height_m
        raw["height"] += dh * dh * dt_s
        raw["orientation"] += (roll * roll + pitch * pitch) * dt_s
        raw["joint_position"] += over_q * dt_s
        raw["joint_velocity"] += over_qd * dt_s
        raw["power"] += over_p * dt_s
        self.duration_s += dt_s

    def fail(self, remaining_s: float) -> None:
        self.raw["failure"] = 1.0 + self.weights.failure_per_s / self.weights.failure * max(remaining_s, 0.0)

    def terms(self) -> dict[str, float]:
        """Weighted terms w_i C_i."""
        w = self.weights
        return {k: float(getattr(w, k) * v) for k, v in self.raw.items()}

    def total(self) -> float:
        return float(sum(self.terms().values()))
