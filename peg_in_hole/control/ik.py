"""Inverse kinematics of the TCP site by damped least squares on MuJoCo's Jacobians.

Kinematics run on a scratch ``MjData``, so solving never disturbs the simulation. Two uses:

- :meth:`ArmKinematics.solve`: iterate to a far target (homing, tests).
- :class:`ResolvedRateIK`: the per-tick path. Once per policy step it corrects the commanded
  joints toward the current target (one Newton step on the full pose error) and factors the
  Jacobian; each tick then maps the target's small change to joint increments with that
  factor. Over one policy step the target moves at most about a millimetre, so the Jacobian's
  change is second order (micrometres) and the next step's correction removes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.sim import names

Array = NDArray[np.float64]


@dataclass(frozen=True)
class IKResult:
    """Outcome of :meth:`ArmKinematics.solve`."""

    q: Array
    """Joint angles, rad (6,)."""
    position_error_m: float
    """Remaining position error, m."""
    rotation_error_rad: float
    """Remaining rotation error, rad."""
    iterations: int
    """Iterations used."""
    converged: bool
    """Whether both errors fell under their tolerances."""


def quat_from_rotvec(rotvec: Array) -> Array:
    """Unit quaternion (w, x, y, z) of a rotation vector, rad."""
    angle = float(np.linalg.norm(rotvec))
    out = np.array([1.0, 0.0, 0.0, 0.0])
    if angle > 0:
        mujoco.mju_axisAngle2Quat(out, rotvec / angle, angle)
    return out


def rotvec_between(q_target: Array, q_current: Array) -> Array:
    """World-frame rotation vector that turns ``q_current`` into ``q_target``, rad."""
    body = np.zeros(3)
    mujoco.mju_subQuat(body, q_target, q_current)  # q_current · exp(body) = q_target
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, q_current)
    out: Array = rot.reshape(3, 3) @ body
    return out


class ArmKinematics:
    """Forward kinematics and Jacobian of one site of the arm."""

    def __init__(self, model: mujoco.MjModel, site: str = names.PEG_TIP_SITE) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.site = model.site(site).id
        self.qadr = np.array([model.joint(j).qposadr[0] for j in names.JOINTS])
        self.dadr = np.array([model.joint(j).dofadr[0] for j in names.JOINTS])
        self.lower = model.jnt_range[[model.joint(j).id for j in names.JOINTS], 0]
        self.upper = model.jnt_range[[model.joint(j).id for j in names.JOINTS], 1]
        a0, d0 = int(self.qadr[0]), int(self.dadr[0])
        contiguous = self.qadr.tolist() == list(range(a0, a0 + 6))
        self._qidx: slice | Array = slice(a0, a0 + 6) if contiguous else self.qadr
        contiguous = self.dadr.tolist() == list(range(d0, d0 + 6))
        self._didx: slice | Array = slice(d0, d0 + 6) if contiguous else self.dadr
        self._jac = np.zeros((6, 6))
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._quat = np.zeros(4)

    def forward(self, q: Array) -> tuple[Array, Array]:
        """Site position (3,) m and orientation quaternion (4,) at joint angles ``q``."""
        self.data.qpos[self._qidx] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mju_mat2Quat(self._quat, self.data.site_xmat[self.site])
        return self.data.site_xpos[self.site].copy(), self._quat.copy()

    def jacobian(self) -> Array:
        """6×6 Jacobian (linear; angular, world frame) at the last :meth:`forward` call."""
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
        jac = self._jac
        jac[:3] = self._jacp[:, self._didx]
        jac[3:] = self._jacr[:, self._didx]
        return jac.copy()

    def pose_error(self, q: Array, pos: Array, quat: Array) -> Array:
        """(position error m, rotation error rad) of ``q`` to the target, world frame (6,)."""
        p, r = self.forward(q)
        return np.concatenate((pos - p, rotvec_between(quat, r)))

    def solve(
        self,
        q_seed: Array,
        pos: Array,
        quat: Array,
        tol_pos_m: float = 1e-7,
        tol_rot_rad: float = 1e-7,
        max_iters: int = 200,
        damping: float = 1e-3,
    ) -> IKResult:
        """Damped least squares from ``q_seed`` to the target pose; joint limits respected."""
        q = np.array(q_seed, dtype=np.float64)
        err = self.pose_error(q, pos, quat)
        iterations = 0
        for iterations in range(1, max_iters + 1):  # noqa: B007 (reported after the loop)
            jac = self.jacobian()
            lam = damping * damping
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam * np.eye(6), err)
            q = np.clip(q + dq, self.lower, self.upper)
            err = self.pose_error(q, pos, quat)
            if np.linalg.norm(err[:3]) < tol_pos_m and np.linalg.norm(err[3:]) < tol_rot_rad:
                break
        pe, re = float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))
        return IKResult(q, pe, re, iterations, pe < tol_pos_m and re < tol_rot_rad)


class ResolvedRateIK:
    """The per-tick IK of the control layer (see the module docstring)."""

    def __init__(self, kinematics: ArmKinematics, damping: float = 1e-4) -> None:
        self.kin = kinematics
        self._damp = damping * damping * np.eye(6)
        self.q = np.zeros(6)  # commanded joint angles, rad
        self.map: Array = np.eye(6)  # maps a world pose change (6,) to joint increments (6,)

    def reset(self, q: Array) -> None:
        """Start from the commanded joint angles ``q``."""
        self.q[:] = q

    def correct(self, pos: Array, quat: Array) -> Array:
        """One Newton step of the commanded joints toward the pose target; refactor the map."""
        err = self.kin.pose_error(self.q, pos, quat)
        jac = self.kin.jacobian()
        self.map = np.asarray(np.linalg.solve(jac.T @ jac + self._damp, jac.T), dtype=np.float64)
        self.q += self.map @ err
        return self.q

    def increment(self, delta: Array) -> Array:
        """Move the commanded joints by the target's change ``delta`` (6,): m, rad (world)."""
        self.q += self.map @ delta
        return self.q
