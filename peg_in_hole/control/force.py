"""The PI compliant force law of paper Eq. 2, in all six directions.

``P_s = K_p·e + K_i·∫e dt`` with ``e = w_measured − w_desired`` and ``K_p = ρ·K_i``. The output
is a compliant displacement (m on x, y, z; rad about x, y, z) added to the policy's pose target:
a measured force above the desired one moves the peg along that force, away from what pushes it.

Anti-windup is back-calculation: on an axis whose per-tick change or total displacement is
clamped, the integral is reset to the value that reproduces the displacement actually output
(``K_i·∫e = P_s − K_p·e``). Loss of contact therefore moves the peg at the clamped rate, and the
integral never holds more than the displacement it produced, so re-contact does not overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec6 = NDArray[np.float64]


@dataclass(frozen=True)
class ForceControlConfig:
    """Gains, set point and limits of the PI force law (paper Eq. 2, §4.3)."""

    desired_wrench: tuple[float, float, float, float, float, float] = (
        0.0,
        0.0,
        25.0,
        0.0,
        0.0,
        0.0,
    )
    """Desired contact wrench (F_x, F_y, F_z N; M_x, M_y, M_z N·m), world axes, on the peg."""
    ki: tuple[float, float, float, float, float, float] = (2e-4, 2e-4, 4e-4, 0.02, 0.02, 0.02)
    """Integral gains K_i: m/(N·s) on forces, rad/(N·m·s) on torques."""
    rho: float = 0.002
    """K_p = ρ·K_i, s (paper §4.3)."""
    max_step: tuple[float, float, float, float, float, float] = (
        5e-5,
        5e-5,
        2.5e-5,
        5e-4,
        5e-4,
        5e-4,
    )
    """Largest change of the compliant displacement in one tick: m, m, m, rad, rad, rad."""
    max_offset: tuple[float, float, float, float, float, float] = (
        0.004,
        0.004,
        0.02,
        0.05,
        0.05,
        0.05,
    )
    """Largest compliant displacement from the policy's target: m, m, m, rad, rad, rad."""
    tick_s: float = 0.005
    """Control tick, s (200 Hz)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("desired_wrench", "ki", "max_step", "max_offset"):
            value = getattr(self, name)
            if len(value) != 6 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"force.{name} must be six finite numbers, got {value!r}")
        if any(k < 0 for k in self.ki):
            raise ValueError(f"force.ki must be >= 0 on every axis, got {self.ki!r}")
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"force.rho must be a finite number >= 0, got {self.rho!r}")
        for name in ("max_step", "max_offset"):
            if any(v <= 0 for v in getattr(self, name)):
                raise ValueError(
                    f"force.{name} must be > 0 on every axis, got {getattr(self, name)!r}"
                )
        if not self.tick_s > 0:
            raise ValueError(f"force.tick_s must be > 0, got {self.tick_s!r}")

    @classmethod
    def position_only(cls) -> ForceControlConfig:
        """Zero gains: the compliant displacement stays zero (pure position control)."""
        return cls(ki=(0.0,) * 6)


class PIForceController:
    """Discrete PI force law; :meth:`update` once per control tick."""

    def __init__(self, config: ForceControlConfig | None = None) -> None:
        config = ForceControlConfig() if config is None else config
        config.validate()
        self.config = config
        self._desired = np.array(config.desired_wrench, dtype=np.float64)
        self._ki = np.array(config.ki, dtype=np.float64)
        self._kp = config.rho * self._ki
        self._max_step = np.array(config.max_step, dtype=np.float64)
        self._has_ki = self._ki > 0
        self._ki_inv = np.divide(1.0, self._ki, out=np.zeros(6), where=self._has_ki)
        self._max_offset = np.array(config.max_offset, dtype=np.float64)
        self._dt = config.tick_s
        self.integral = np.zeros(6)  # ∫e dt, N·s and N·m·s
        self.output = np.zeros(6)  # P_s, m and rad

    def reset(self) -> None:
        """Zero the integral and the output."""
        self.integral[:] = 0.0
        self.output[:] = 0.0

    def set_desired(self, wrench: Vec6) -> None:
        """Change the desired wrench (six values, world axes)."""
        self._desired[:] = wrench

    def update(self, wrench: Vec6) -> Vec6:
        """Advance one tick with the measured ``wrench`` (6,); returns the change of P_s (6,).

        The displacement itself, P_s, is :attr:`output`.
        """
        error = wrench - self._desired
        self.integral += error * self._dt
        law = self._kp * error + self._ki * self.integral
        target = np.clip(law, -self._max_offset, self._max_offset)
        step = np.clip(target - self.output, -self._max_step, self._max_step)
        self.output += step
        clamped = self.output != law
        if clamped.any():
            # Back-calculate the integral to what the realized output implies.
            back = (self.output - self._kp * error) * self._ki_inv
            np.copyto(self.integral, back, where=clamped & self._has_ki)
        return step
