"""The walking-trot gait pattern of StarlETH's onboard controller (Gehring et al., ICRA 2013).

A cyclic phase drives four legs with fixed touchdown offsets (diagonal pairs LF+RH and RF+LH); cycle
duration and duty factor follow the speed adaptation law ``value = a + b*exp(-|v|)`` of loco's
WalkingTrotSim.xml. Each leg's planned stance/swing phase comes out of here; the contact events
(early/late touchdown, lost contact) are handled by the controller's leg state machine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field



def exp_law(v0_value: float, v1_value: float, v1_mps: float) -> tuple[float, float]:
    """Coefficients (a, b) of ``a + b*exp(-|v|)`` through (0, v0_value) and (v1_mps, v1_value)."""
    b = (v0_value - v1_value) / (1.0 - math.exp(-v1_mps))
    return v0_value - b, b


@dataclass
class GaitParameters:
    """Walking trot of loco's WalkingTrotSim.xml (STARLETH.md §2)."""

    cycle_at_rest_s: float = 0.8
    cycle_at_max_s: float = 0.47
    duty_at_rest: float = 0.5
    duty_at_max: float = 0.4
    adaptation_speed_mps: float = 0.8  # speed adaptation saturates here
    #: Phase of the cycle at which each leg touches down (LF, RF, LH, RH).
    touchdown_offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)


@dataclass
class GaitPattern:
    """Cycle phase integrator with speed adaptation; per-leg planned stance/swing phases.

    ``advance(dt_s, speed_mps)`` integrates the cycle phase with the cycle duration adapted to the
    (commanded) speed; afterwards ``in_stance``, ``stance_phase``, ``swing_phase`` (lists of 4, leg
    order LF, RF, LH, RH) hold the plan for that tick. Phases run 0 -> 1 over each stance / swing.
    """

    params: GaitParameters = field(default_factory=GaitParameters)
    cycle_phase: float = 0.0

    def __post_init__(self) -> None:
        p = self.params
        self._cycle_ab = exp_law(p.cycle_at_rest_s, p.cycle_at_max_s, p.adaptation_speed_mps)
        self._duty_ab = exp_law(p.duty_at_rest, p.duty_at_max, p.adaptation_speed_mps)
        self._offsets = tuple(float(o) for o in p.touchdown_offsets)
        self.cycle_s = p.cycle_at_rest_s
        self.duty = p.duty_at_rest
        self._adapted_speed = 0.0
        # per-leg plan as plain lists (read every tick by the controller; cheaper than numpy scalars)
        self.in_stance = [True] * 4
        self.stance_phase = [0.0] * 4
        self.swing_phase = [0.0] * 4
        self._update_legs()

    def cycle_duration_s(self, speed_mps: float) -> float:
        """Cycle duration for a speed (speed adaptation law; |v| saturated at the adaptation speed)."""
        v = min(abs(speed_mps), self.params.adaptation_speed_mps)
        a, b = self._cycle_ab
        return a + b * math.exp(-v)

    def duty_factor(self, speed_mps: float) -> float:
        """Duty factor (stance fraction of the cycle) for a speed."""
        v = min(abs(speed_mps), self.params.adaptation_speed_mps)
        a, b = self._duty_ab
        return a + b * math.exp(-v)

    @property
    def stance_duration_s(self) -> float:
        return self.duty * self.cycle_s

    @property
    def swing_duration_s(self) -> float:
        return (1.0 - self.duty) * self.cycle_s

    def leg_phase(self, leg: int) -> float:
        """Phase of ``leg`` in its own cycle, 0 at its touchdown (stance while < duty)."""
        return (self.cycle_phase - self._offsets[leg]) % 1.0

    def reset(self, cycle_phase: float = 0.0) -> None:
        self.cycle_phase = cycle_phase % 1.0
        self.cycle_s = self.params.cycle_at_rest_s
        self.duty = self.params.duty_at_rest
        self._adapted_speed = 0.0
        self._update_legs()

    def advance(self, dt_s: float, speed_mps: float) -> None:
        """Advance by one control period with the cycle and duty adapted to ``speed_mps``."""
        if speed_mps != self._adapted_speed:  # the command is usually constant: skip the exps
            self.cycle_s = self.cycle_duration_s(speed_mps)
            self.duty = self.duty_factor(speed_mps)
            self._adapted_speed = speed_mps
        self.cycle_phase = (self.cycle_phase + dt_s / self.cycle_s) % 1.0
        self._update_legs()

    def hold_stance(self) -> None:
        """Plan all four legs in stance for this tick (standing), without advancing the cycle."""
        for leg in range(4):
            self.in_stance[leg] = True
            self.stance_phase[leg] = 0.0
            self.swing_phase[leg] = 0.0

    def _update_legs(self) -> None:
        d = self.duty
        phase = self.cycle_phase
        in_stance, stance_phase, swing_phase = self.in_stance, self.stance_phase, self.swing_phase
        for leg, offset in enumerate(self._offsets):
            lp = (phase - offset) % 1.0
            if lp < d:
                in_stance[leg] = True
                stance_phase[leg] = lp / d
                swing_phase[leg] = 0.0
            else:
                in_stance[leg] = False
                stance_phase[leg] = 1.0
                swing_phase[leg] = min((lp - d) / (1.0 - d), 1.0)
