"""Archimedes-spiral hole search, the classical method the paper cites (§2, [13], [14]).

The peg, pressed onto the face by the force law, follows r = pitch·θ / 2π outward from where
the search started (the estimated hole position) until the peg drops into the mouth. With a
pitch no larger than the diameter of the region from which the peg drops in (the mouth's
radius minus the peg's, plus the chamfer, on each side), every point of the covered disc is
passed close enough once. Each policy step advances ``step_mm`` of arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SpiralConfig:
    """The spiral's geometry and speed."""

    pitch_mm: float = 2.0
    """Distance between successive turns, mm."""
    step_mm: float = 3.0
    """Arc length advanced per policy step, mm."""
    aspect: float = 0.25
    """y scale of the spiral relative to x: an elliptical spiral that fills a search domain
    of that shape (Table 1: ±5 mm by ±20 mm); 1 is the circular spiral."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("pitch_mm", "step_mm", "aspect"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"spiral.{name} must be a finite number > 0, got {value!r}")


class ArchimedesSpiral:
    """The spiral's waypoints, one per policy step, relative to the start (mm).

    Waypoints are spaced by arc length on the circular spiral, then y is scaled by ``aspect``
    (the pitch is ``pitch_mm`` along x and ``aspect·pitch_mm`` along y).
    """

    def __init__(self, config: SpiralConfig | None = None) -> None:
        self.config = SpiralConfig() if config is None else config
        self.config.validate()
        self.k = 0

    def reset(self) -> None:
        """Back to the centre."""
        self.k = 0

    def point(self, arc_mm: float) -> np.ndarray:
        """The point at arc length ``arc_mm`` from the centre, mm (2,).

        The arc length of r = bθ is s(θ) = b/2·(θ√(1+θ²) + asinh θ); it is inverted by Newton's
        method from the large-θ estimate θ ≈ √(2s/b).
        """
        b = self.config.pitch_mm / (2 * math.pi)
        theta = math.sqrt(2 * arc_mm / b)
        for _ in range(20):
            s = 0.5 * b * (theta * math.sqrt(1 + theta * theta) + math.asinh(theta))
            ds = b * math.sqrt(1 + theta * theta)
            step = (s - arc_mm) / ds
            theta -= step
            if abs(step) < 1e-12:
                break
        r = b * theta
        return np.array([r * math.cos(theta), self.config.aspect * r * math.sin(theta)])

    def next(self) -> np.ndarray:
        """The next waypoint, mm (2,)."""
        self.k += 1
        return self.point(self.k * self.config.step_mm)
