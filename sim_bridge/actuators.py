"""The series-elastic actuators of StarlETH as seen by the simulation: lag and torque-speed limit.

The controller asks for joint torques; a real SEA delivers them through a torque loop of finite
bandwidth and a motor + gearbox whose torque falls with speed. Modelled (all numbers *estimate*,
STARLETH.md §1: |tau| <= 30 N m, |qd| <= 8-10 rad/s):
  - first-order lag of the delivered torque towards the commanded one, time constant
    ``torque_lag_s`` (0 disables it);
  - a linear torque-speed envelope while the motor does positive work: |tau| <= tau_max (1 - |qd| /
    qd_noload), braking (tau qd < 0) keeps the full tau_max;
  - the MJCF's ctrlrange (+-30 N m) clamps whatever is left.
"""
from __future__ import annotations

from dataclasses import dataclass



@dataclass
class ActuatorParameters:
    torque_limit_nm: float = 30.0
    no_load_speed_radps: float = 12.0  # estimate: 30 N m available at rest, 10 N m at 8 rad/s; 0 disables
    torque_lag_s: float = 0.005  # estimate: ~30 Hz torque bandwidth of the SEA loop; 0 disables


class SeriesElasticActuators:
    """Maps commanded torques to delivered torques (lists of 12), one control tick at a time."""

    def __init__(self, params: ActuatorParameters, dt_s: float) -> None:
        self.params = params
        self._alpha = 1.0 if params.torque_lag_s <= 0.0 else dt_s / (params.torque_lag_s + dt_s)
        self.torque = [0.0] * 12
        self.enabled = params.torque_lag_s > 0.0 or params.no_load_speed_radps > 0.0

    def reset(self) -> None:
        self.torque = [0.0] * 12

    def apply(self, commanded: list[float], qd: list[float]) -> list[float]:
        """Delivered torques for this tick, N m (the lag state is updated)."""
        p = self.params
        a = self._alpha
        tmax = p.torque_limit_nm
        inv_v0 = 1.0 / p.no_load_speed_radps if p.no_load_speed_radps > 0.0 else 0.0
        out = []
        for prev, cmd, v in zip(self.torque, commanded, qd):
            t = prev + a * (cmd - prev)
            if inv_v0 and t * v > 0.0:  # motoring: the torque-speed envelope applies
                lim = tmax * (1.0 - (v if v > 0.0 else -v) * inv_v0)
                if lim < 0.0:
                    lim = 0.0
                if t > lim:
                    t = lim
                elif t < -lim:
                    t = -lim
            out.append(t)
        self.torque = out
        return out
