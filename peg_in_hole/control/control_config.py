"""The control layer's settings: rates, interpolation, safety limits, guards, the force law and
the sensor model (:class:`~peg_in_hole.control.controller.ComplianceController` runs them)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from peg_in_hole.control.force import ForceControlConfig
from peg_in_hole.control.safety import GuardConfig, LimitsConfig
from peg_in_hole.control.sensing import SensorConfig


@dataclass(frozen=True)
class ControlConfig:
    """Rates, interpolation and safety limits of the control layer."""

    ticks_per_step: int = 25
    """Control ticks per policy step N (8 Hz policy, 200 Hz control; Eq. 1 e = 1/N)."""
    tick_s: float = 0.005
    """Control tick, s."""
    ramp: bool = False
    """Spread actions with the linear ramp of Eq. 21 instead of equal shares (Eq. 1)."""
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    """The raw F/T limits: a reading past one cuts the step short and ends the episode."""
    guard: GuardConfig = field(default_factory=GuardConfig)
    """The search's guards on its motion (:class:`~peg_in_hole.control.safety.SafetyMonitor`)."""
    force: ForceControlConfig = field(default_factory=ForceControlConfig)
    """The PI force law."""
    sensor: SensorConfig = field(default_factory=SensorConfig)
    """The F/T sensor model."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not isinstance(self.ticks_per_step, int) or not 1 <= self.ticks_per_step <= 1000:
            raise ValueError(
                "control.ticks_per_step must be an integer in [1, 1000] (5 s a step at 200 Hz), "
                f"got {self.ticks_per_step!r}"
            )
        if not (math.isfinite(self.tick_s) and self.tick_s > 0):
            raise ValueError(f"control.tick_s must be a finite number > 0, got {self.tick_s!r}")
        self.limits.validate()
        self.guard.validate()
        self.force.validate()
        self.sensor.validate()
        if self.sensor.rate_hz * self.tick_s < 1.0:
            raise ValueError(
                f"sensor.rate_hz must be at least the control rate {1 / self.tick_s:g} Hz "
                f"(each tick holds the newest sample), got {self.sensor.rate_hz!r}"
            )

    @property
    def step_s(self) -> float:
        """One policy step, s: ``ticks_per_step × tick_s`` (0.125 s by default)."""
        return self.ticks_per_step * self.tick_s
