"""Contact-state recognition of the search stage: has the peg dropped into the mouth?

The paper ends the search "when the contact force and relative position between the peg and
hole appear to change by leaps and bounds" (§4.1). Pressed onto the hole's top face with the
desired force, the peg is held up by the face; once its end face is over the mouth, the face no
longer carries it: the normal force falls (the tool float keeps pressing as it extends, so it
falls by a quarter to a half rather than to zero) and the tip sinks below the face's plane,
which it cannot do anywhere else. Sliding across the face does neither. The detector uses only
what a real cell measures: the F/T readings of the step and the tip height from the arm's
joint encoders and the tool float's travel (a float unit's displacement sensor; forward
kinematics through both), against the face plane that the estimated hole pose gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactStateConfig:
    """Thresholds of the drop detector."""

    drop_mm: float = 0.4
    """Fall of the tip below its resting height that counts as a position jump, mm."""
    force_fraction: float = 0.75
    """The step's smallest normal force must fall below this fraction of the desired force
    (the tool float keeps pressing while the peg sinks into the chamfer, so the force falls
    by a quarter to a half, not to zero)."""
    halt_samples: int = 3
    """Readings in a row below that force that stop the step's motion (the peg is over the
    mouth; moving on would drag it across). One reading also catches the contact solver's
    single-sample dips while sliding; three (15 ms) stopped a straight move to the hole where
    the simulator's tip position did, in each of 40 episodes."""
    halt_at_once_fraction: float = 0.25
    """A normal force below this fraction of the desired force stops the motion at the first
    such reading (sliding dips stayed above 0.6 of it in the logs read; a peg that has fallen
    in reads about 0): waiting for ``halt_samples`` readings let a peg falling in at full speed travel
    two more ticks and hit the bore. 0: off (how the shipped search policy and Table 11's
    cells were trained)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not (math.isfinite(self.drop_mm) and self.drop_mm > 0):
            raise ValueError(f"detector.drop_mm must be a finite number > 0, got {self.drop_mm!r}")
        if not (0 <= self.halt_at_once_fraction < self.force_fraction):
            raise ValueError(
                "detector.halt_at_once_fraction must be in [0, force_fraction), got "
                f"{self.halt_at_once_fraction!r}"
            )
        if not isinstance(self.halt_samples, int) or self.halt_samples < 1:
            raise ValueError(
                f"detector.halt_samples must be an integer >= 1, got {self.halt_samples!r}"
            )
        if not (0 < self.force_fraction < 1):
            raise ValueError(
                f"detector.force_fraction must be in (0, 1), got {self.force_fraction!r}"
            )


class DropDetector:
    """Fires once both signals jumped: the force collapsed at some tick of the step and the tip
    ended the step at least ``drop_mm`` below its resting height."""

    def __init__(self, config: ContactStateConfig, desired_force_n: float) -> None:
        config.validate()
        if not desired_force_n > 0:
            raise ValueError(f"the desired normal force must be > 0, got {desired_force_n!r}")
        self.config = config
        self.threshold_n = config.force_fraction * desired_force_n
        self.rest_mm = 0.0
        self.force_dropped = False

    def reset(self, rest_height_mm: float) -> None:
        """Start a search; heights are measured from ``rest_height_mm`` (the face plane), mm."""
        self.rest_mm = float(rest_height_mm)
        self.force_dropped = False

    def update(self, normal_force_n: np.ndarray, height_mm: float) -> bool:
        """One policy step: the normal force of every tick (n,) N and the final tip height, mm.

        The force collapse is remembered across steps: the tip may need a further step of the
        force law to fall the full ``drop_mm`` after the face gave way.
        """
        if normal_force_n.size and float(np.min(normal_force_n)) < self.threshold_n:
            self.force_dropped = True
        fell = self.rest_mm - height_mm >= self.config.drop_mm
        return bool(self.force_dropped and fell)
