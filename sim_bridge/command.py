"""The velocity command (v_x, v_y, omega_z) of the trot controller: validation, limits, smoothing.

Targets are validated when set (NaN/inf raise ``ValueError``; out-of-range values are clamped with a
logged warning, at most one per ``WARN_PERIOD_S`` so a flooding publisher cannot flood the log); the
controller follows a rate-limited version of the target, so a step command does not kick the torso,
and commands that flap between publishers at any rate still give a smooth one.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

logger = logging.getLogger(__name__)

WARN_PERIOD_S = 2.0  # at most one clamping warning per this many (wall) seconds


@dataclass
class CommandLimits:
    """Command limits of the original StarlETH mission (STARLETH.md §2) and smoothing rates."""

    max_heading_mps: float = 1.0
    max_lateral_mps: float = 0.3
    max_turning_radps: float = 0.8
    heading_accel_mps2: float = 1.0  # rate limit of the smoothed command (estimate)
    lateral_accel_mps2: float = 1.0
    turning_accel_radps2: float = 2.0


class VelocityCommand:
    """Target and smoothed command, heading frame: v_x (m/s), v_y (m/s), omega_z (rad/s)."""

    def __init__(self, limits: CommandLimits | None = None) -> None:
        self.limits = limits or CommandLimits()
        self.target = [0.0, 0.0, 0.0]
        self.current = [0.0, 0.0, 0.0]
        self.clamped = 0  # components clamped to the limits so far
        self._warned_at = -math.inf

    def set(self, vx_mps: float, vy_mps: float = 0.0, wz_radps: float = 0.0, immediate: bool = False) -> None:
        """Set the target; ``immediate`` also jumps the smoothed command to it."""
        lim = self.limits
        bounds = (lim.max_heading_mps, lim.max_lateral_mps, lim.max_turning_radps)
        names = ("v_x", "v_y", "omega_z")
        values = []
        now = time.monotonic()
        warn = now - self._warned_at >= WARN_PERIOD_S  # a flood of bad commands logs once a period
        for name, value, bound in zip(names, (vx_mps, vy_mps, wz_radps), bounds):
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"velocity command {name} = {value} is not finite")
            if abs(value) > bound:
                clamped = math.copysign(bound, value)
                self.clamped += 1
                if warn:
                    self._warned_at = now
                    logger.warning("velocity command %s = %.3f outside +-%.3f: clamped to %.3f (%d clamped so far)",
                                   name, value, bound, clamped, self.clamped)
                value = clamped
            values.append(value)
        self.target = values
        if immediate:
            self.current = list(values)

    def advance(self, dt_s: float) -> None:
        """Move the smoothed command towards the target by at most the rate limits times ``dt_s``."""
        lim = self.limits
        rates = (lim.heading_accel_mps2, lim.lateral_accel_mps2, lim.turning_accel_radps2)
        for i in range(3):
            step = rates[i] * dt_s
            d = self.target[i] - self.current[i]
            d = d if d < step else step  # max(-step, min(step, d)) without the builtins' calls (~0.2 us each)
            self.current[i] += d if d > -step else -step
