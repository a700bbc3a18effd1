"""What one policy step of the control layer did, tick by tick."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.ik import ArmKinematics

Array = NDArray[np.float64]


@dataclass
class StepLog:
    """What one policy step did, tick by tick (row j is the state at the end of tick j).

    The tick loop records joint angles only; tip poses per tick are computed from them on first
    access (forward kinematics), so a training step pays for the final pose alone.
    """

    time_s: Array
    """Simulated time, s (n,)."""
    qpos: Array
    """Arm joint angles, rad (n, 6)."""
    kinematics: ArmKinematics = field(repr=False)
    """Forward kinematics of the tip, for the per-tick poses."""
    reference_mat: Array = field(repr=False)
    """The reference (tool-down) orientation, (3, 3)."""
    final_pos: Array
    """Tip position at the last tick, world, m (3,)."""
    final_rotvec: Array
    """Orientation at the last tick relative to the reference, world, rad (3,)."""
    wrench: Array
    """Held F/T reading used by the force law: N, N·m, world axes (n, 6)."""
    compliance: Array
    """Compliant displacement P_s of the force law: m, rad (n, 6)."""
    safety_tripped: bool = False
    """|F| or |M| passed its limit; the step stopped at that tick."""
    unstable: bool = False
    """The physics diverged (MuJoCo reset the state or it went non-finite)."""
    penetration_m: Array | None = None
    """Deepest contact penetration at the end of each tick, m (n,); only when recorded."""

    @cached_property
    def _poses(self) -> tuple[Array, Array]:
        pos, mats = np.empty((self.ticks, 3)), np.empty((self.ticks, 3, 3))
        for j, q in enumerate(self.qpos):
            pos[j], quat = self.kinematics.forward(q)
            flat = np.zeros(9)
            mujoco.mju_quat2Mat(flat, quat)
            mats[j] = flat.reshape(3, 3)
        return pos, mats

    @property
    def tcp_pos(self) -> Array:
        """Peg tip position of each tick, world, m (n, 3)."""
        return self._poses[0]

    @property
    def tcp_rotvec(self) -> Array:
        """Orientation of each tick relative to the reference, world, rad (n, 3)."""
        return rotvecs_from_mats(self._poses[1], self.reference_mat)

    @property
    def ticks(self) -> int:
        """Ticks actually run."""
        return int(self.time_s.shape[0])


def rotvecs_from_mats(mats: Array, reference: Array) -> Array:
    """Rotation vectors (n, 3) of ``mats[i] @ reference.T``, world frame, rad."""
    rel = mats @ reference.T
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack(
        (rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]),
        axis=1,
    )
    sin = np.sin(angle)
    scale = np.where(sin > 1e-9, angle / (2.0 * np.where(sin > 1e-9, sin, 1.0)), 0.5)
    out: Array = vee * scale[:, None]
    return out


__all__ = ["StepLog", "rotvecs_from_mats"]
