"""Adaptive impedance insertion: the classical, non-learning baseline of the paper's Table 4.

Runs at the policy rate on top of the same control layer (the PI force law still holds the
contact at the desired wrench). Per axis it is a discrete impedance relation between the pose
increment and the contact force, with two adaptations driven by the force error:

- **Reference adaptation along the insertion axis**, the force-tracking law of Jung, Hsia and
  Bonitz ("Force tracking impedance control of robot manipulators under unknown environment",
  IEEE Trans. Control Systems Technology 12(3), 2004): the axial reference moves by
  ``η · (F_d − F_z) / B`` each step, so it follows an environment whose position is unknown until
  the measured force reaches the desired one.
- **Stiffness adaptation across it**: the lateral stiffness toward the nominal hole axis is
  lowered while the lateral force error is large (the walls or a chamfer are pushing the peg,
  so the controller yields and lets them guide it) and recovers toward its nominal value while
  the peg moves freely: ``K ← clip(K + γ·(f₀ − |F_xy|), K_min, K_max)``. The lateral motion is
  then ``Δp = −K·p_xy + C·F_xy`` (drive toward the axis, comply along the contact force), and
  the orientation complies with the torque, ``Δo = C_r·M``.

Units: positions and increments in mm and degrees, forces in N, torques in N·m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ImpedanceConfig:
    """Gains and adaptation rates of the adaptive impedance insertion."""

    eta: float = 1.0
    """η, the reference adaptation rate (dimensionless, 0 < η ≤ 1 for a stable update)."""
    damping_n_per_mm: float = 40.0
    """B, the axial impedance damping per step, N/mm: the force error per mm of reference change."""
    free_descent_mm: float = 0.8
    """Axial increment while no contact force is felt, mm (the action limit)."""
    stiffness_nominal: float = 0.8
    """K_max, the lateral stiffness toward the axis when moving freely (fraction of the offset per step)."""
    stiffness_min: float = 0.1
    """K_min, the softest lateral stiffness during contact."""
    stiffness_rate: float = 0.05
    """γ, the stiffness adaptation rate, per N of lateral force error and step."""
    lateral_force_threshold_n: float = 2.0
    """f₀, the lateral force above which the stiffness softens, N."""
    compliance_mm_per_n: float = 0.02
    """C, the lateral compliance to the contact force, mm/N."""
    rotational_compliance_deg_per_nm: float = 0.5
    """C_r, the rotational compliance to the contact torque, degrees/(N·m)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in (
            "damping_n_per_mm",
            "free_descent_mm",
            "stiffness_nominal",
            "stiffness_rate",
            "lateral_force_threshold_n",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"impedance.{name} must be a finite number > 0, got {value!r}")
        if not 0 < self.eta <= 1:
            raise ValueError(f"impedance.eta must be in (0, 1], got {self.eta!r}")
        if not 0 < self.stiffness_min <= self.stiffness_nominal:
            raise ValueError(
                "impedance.stiffness_min must be in (0, stiffness_nominal], "
                f"got {self.stiffness_min!r}"
            )
        for name in ("compliance_mm_per_n", "rotational_compliance_deg_per_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"impedance.{name} must be a finite number >= 0, got {value!r}")


class AdaptiveImpedance:
    """The controller's state (stiffness, reference) and its per-step law.

    ``desired_force_n`` is F_d, the axial contact force the reference adaptation tracks, N:
    the caller's desired wrench along the insertion axis (the force law's set point).
    """

    def __init__(self, config: ImpedanceConfig | None, desired_force_n: float) -> None:
        config = ImpedanceConfig() if config is None else config
        config.validate()
        if not (math.isfinite(desired_force_n) and desired_force_n > 0):
            raise ValueError(
                f"the impedance's desired force must be a finite number > 0, got {desired_force_n!r}"
            )
        self.config = config
        self.desired_force_n = float(desired_force_n)
        """F_d, N."""
        self.stiffness = config.stiffness_nominal
        self.reference_shift_mm = 0.0  # accumulated axial reference change, mm (negative: deeper)

    def reset(self) -> None:
        """Back to nominal stiffness and an unshifted reference."""
        self.stiffness = self.config.stiffness_nominal
        self.reference_shift_mm = 0.0

    def step(self, position_mm: Array, wrench: Array) -> tuple[Array, Array]:
        """Pose increment (Δp mm (3,), Δo deg (3,)) from the tip position relative to the
        nominal hole axis (mm, z out of the hole) and the contact wrench (N, N·m)."""
        c = self.config
        f_lat = float(np.hypot(wrench[0], wrench[1]))
        self.stiffness = float(
            np.clip(
                self.stiffness + c.stiffness_rate * (c.lateral_force_threshold_n - f_lat),
                c.stiffness_min,
                c.stiffness_nominal,
            )
        )
        dp = np.zeros(3)
        dp[:2] = -self.stiffness * position_mm[:2] + c.compliance_mm_per_n * wrench[:2]
        fz = float(wrench[2])
        if fz <= 0.5:  # free motion: no axial contact felt
            dz = -c.free_descent_mm
        else:  # Jung et al.: the reference follows the force error
            dz = -c.eta * (self.desired_force_n - fz) / c.damping_n_per_mm
        self.reference_shift_mm += dz
        dp[2] = dz
        do = c.rotational_compliance_deg_per_nm * np.asarray(wrench[3:], dtype=np.float64)
        return dp, do
