"""Find a tilted hole's axis by touching its top face: the classic three-point touch-off.

A robot that does not know how its fixture is tilted measures it: a guarded move down onto
the face at three points around the mouth, each stopped within a tick of the first contact,
gives three points of the face's plane, and the plane's normal is the hole's axis. A flat peg
end held level meets a tilted plane first at its uphill edge, so each touch reads the plane's
height at its centre plus the same offset (peg radius × slope) at all three points: the fitted
plane is lifted by that offset, but its normal is exact.

The moves run on a position-only controller (no force law: it would keep pushing in free
space) on the arm the task's controller drives; :meth:`ComplianceController.take_over` hands
the arm back and forth, with no reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.controller import ComplianceController, ControlConfig
from peg_in_hole.control.force import ForceControlConfig
from peg_in_hole.control.ik import quat_from_rotvec
from peg_in_hole.sim.shapes import outline

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TouchOffConfig:
    """Where and how the face is touched."""

    points: int = 3
    """Touch points, evenly around the mouth (three fix a plane)."""
    clearance_mm: float = 1.0
    """Gap kept between the peg's footprint and the hole's outline at a touch point, mm."""
    descent_mm: float = 0.5
    """Descent of one policy step of the guarded move, mm (4 mm/s at 8 Hz). The impact of a
    rigid tool on the face grows with the speed: peaks of about 30 N at 0.5 mm a step, 70 N at
    1 mm (8 touch-offs under a ±10° tilt each); 0.5 mm costs about 8 s for three points."""
    contact_n: float = 5.0
    """Force along the believed axis that stops a guarded move, N."""
    lift_mm: float = 2.0
    """Height above the highest the face can be at a point, where each descent starts, mm."""
    control: ControlConfig = field(
        default_factory=lambda: ControlConfig(force=ForceControlConfig(ki=(0.0,) * 6))
    )
    """The moves' control: position only (the force law off)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not isinstance(self.points, int) or self.points < 3:
            raise ValueError(f"touch_off.points must be an integer >= 3, got {self.points!r}")
        for name in ("clearance_mm", "descent_mm", "contact_n", "lift_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"touch_off.{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class TouchOff:
    """A touch-off's outcome."""

    rotation: Array
    """World rotation (3, 3) that turns the believed hole frame's axes onto the measured one's
    (the least rotation that takes the believed axis onto the face's normal)."""
    rotvec: Array
    """The same rotation as a world rotation vector, rad (3,)."""
    points: Array
    """The touched points, world, m (points, 3)."""
    tilt_deg: float
    """Measured angle between the believed and the real axis, degrees."""
    time_s: float
    """Simulated time the moves took, s."""
    max_force_n: float
    """Largest |F| read during the moves, N."""
    max_torque_nm: float
    """Largest |M| read during the moves, N·m."""
    touched: bool
    """Every guarded move met the face (False: the estimate is the believed axis)."""


class FaceProbe:
    """Touches the face around the mouth with the arm of ``controller`` (not owned)."""

    def __init__(self, controller: ComplianceController, config: TouchOffConfig) -> None:
        config.validate()
        self.config = config
        self.task_controller = controller
        self.probe = controller.sibling(config.control)
        self._torque = 0.0

    def run(
        self,
        mouth: Array,
        hole_rot: Array,
        radius_m: float,
        rise_m: float,
        end: Array,
        given_normal: Array | None = None,
    ) -> TouchOff:
        """Touch the face at ``radius_m`` from the believed axis (``hole_rot``'s z through
        ``mouth``), each descent starting ``rise_m`` (the most the face can stand above its
        believed plane there) plus the lift above it; then carry the peg, turned onto the
        measured axis, to ``end`` along that axis (hole frame, m: a start above the mouth) and
        hand the arm back to the task's controller.

        ``given_normal`` (world) skips the touches and takes that axis as measured: a training
        shortcut for a touch-off whose measured axis is within 0.06° of the true one, at a
        fraction of its simulated time (the moves to the start are made all the same)."""
        cfg, probe = self.config, self.probe
        probe.take_over(self.task_controller)
        self._torque = 0.0
        axis = hole_rot[:, 2]
        time_s, peak, touched = 0.0, 0.0, True
        above = rise_m + cfg.lift_mm * 1e-3
        height = float((probe.nominal[:3] - mouth) @ axis)
        if height < above:  # straight up first: the face may stand high around the mouth
            time_s, peak = self._move_to(probe.nominal[:3] + axis * (above - height))
        points: list[Array] = []
        for k in range(cfg.points if given_normal is None else 0):
            phi = 2.0 * math.pi * k / cfg.points
            spot = mouth + hole_rot @ np.array(
                [radius_m * math.cos(phi), radius_m * math.sin(phi), 0]
            )
            t, f = self._move_to(spot + axis * above)
            time_s, peak = time_s + t, max(peak, f)
            hit, t, f = self._descend(axis, above + rise_m + 2e-3)
            time_s, peak = time_s + t, max(peak, f)
            touched &= hit
            points.append(probe.tcp_pose()[0])
            t, f = self._move_to(spot + axis * above)
            time_s, peak = time_s + t, max(peak, f)
        pts = np.array(points).reshape(-1, 3)
        if given_normal is not None:
            normal = np.asarray(given_normal, dtype=float)
        else:
            normal = _plane_normal(pts, axis) if touched else axis
        rotvec = _least_rotation(axis, normal)
        flat = np.zeros(9)
        mujoco.mju_quat2Mat(flat, quat_from_rotvec(rotvec))
        rotation = flat.reshape(3, 3)
        goal = mouth + rotation @ hole_rot @ end
        for pos in (goal + axis * max(above - float((goal - mouth) @ axis), 0.0), goal):
            t, f = self._move_to(pos, rotvec)  # over the mouth first, then down its axis
            time_s, peak = time_s + t, max(peak, f)
        t, f = self._move_to(goal, rotvec)  # a step at rest: the arm catches up with it
        time_s, peak = time_s + t, max(peak, f)
        self.task_controller.take_over(probe)
        tilt = math.degrees(float(np.linalg.norm(rotvec)))
        return TouchOff(rotation, rotvec, pts, tilt, time_s, peak, self._torque, touched)

    def _move_to(self, pos: Array, rotvec: Array | None = None) -> tuple[float, float]:
        """One step to a pose in free space (the orientation: tool-down turned by ``rotvec``)."""
        probe = self.probe
        delta = np.zeros(6)
        delta[:3] = pos - probe.nominal[:3]
        if rotvec is not None:
            delta[3:] = rotvec - probe.nominal[3:]
        log = probe.step(delta)
        self._torque = max(self._torque, _peak(log.wrench, torque=True))
        return log.ticks * probe.config.tick_s, _peak(log.wrench)

    def _descend(self, axis: Array, depth_m: float) -> tuple[bool, float, float]:
        """Guarded moves down ``axis`` until the force along it passes the threshold (then
        the step's motion stops within a tick) or ``depth_m`` is travelled."""
        cfg, probe = self.config, self.probe
        limit = cfg.contact_n
        down = np.zeros(6)
        down[:3] = -axis * cfg.descent_mm * 1e-3
        hit = False

        def halt(sample: tuple[float, ...]) -> bool:
            nonlocal hit
            hit = hit or (sample[0] * axis[0] + sample[1] * axis[1] + sample[2] * axis[2]) > limit
            return hit

        time_s, peak, travelled = 0.0, 0.0, 0.0
        while not hit and travelled < depth_m:
            log = probe.step(down, halt=halt, yield_normal=axis)
            self._torque = max(self._torque, _peak(log.wrench, torque=True))
            time_s += log.ticks * probe.config.tick_s
            peak = max(peak, _peak(log.wrench))
            travelled += cfg.descent_mm * 1e-3
        return hit, time_s, peak


def tilt_slope(tilt_deg: tuple[float, float]) -> float:
    """The steepest face a tilt range allows (both axes at its extreme): rise per run."""
    t = math.tan(math.radians(max(abs(v) for v in tilt_deg)))
    return math.hypot(t, t)


def probe_geometry(
    shape: str,
    size_mm: float,
    clearance_mm: float,
    wall_mm: float,
    shift_mm: float,
    tilt_deg: tuple[float, float],
    config: TouchOffConfig,
) -> tuple[float, float]:
    """Where a touch-off touches (distance from the believed axis, m) and the most the face
    can stand above its believed plane under the peg there (m), from the part's shape and size,
    the widest clearance, the wall, and the largest hole position error and tilt the cell
    allows (the tolerances are known, the tilt is not); one clear error when the peg's
    footprint there does not fit on the top face."""
    hole_r = max(math.hypot(*v) for v in outline(shape, size_mm * 1e-3, clearance_mm * 0.5e-3))
    peg_r = max(math.hypot(*v) for v in outline(shape, size_mm * 1e-3))
    shift = math.sqrt(2) * shift_mm * 1e-3
    radius = hole_r + peg_r + config.clearance_mm * 1e-3 + shift
    if radius + peg_r > hole_r + wall_mm * 1e-3 - shift:
        raise ValueError(
            f"task.touch_off: a {shape} peg of {size_mm} mm does not fit on the hole's "
            f"{wall_mm} mm wall beside the mouth (scene.hole.wall_mm)"
        )
    return radius, tilt_slope(tilt_deg) * (radius + peg_r)


def _peak(wrench: Array, torque: bool = False) -> float:
    """The largest |F| (or |M|) of a step's readings."""
    finite = wrench[np.isfinite(wrench).all(axis=1)]
    part = finite[:, 3:] if torque else finite[:, :3]
    return float(np.linalg.norm(part, axis=1).max()) if len(finite) else 0.0


def _plane_normal(points: Array, up: Array) -> Array:
    """The unit normal of the least-squares plane through ``points``, on ``up``'s side."""
    centred = points - points.mean(axis=0)
    normal: Array = np.linalg.svd(centred)[2][-1]
    return normal if normal @ up > 0 else -normal


def _least_rotation(a: Array, b: Array) -> Array:
    """The rotation vector of the least rotation that turns unit vector ``a`` onto ``b``."""
    cross = np.cross(a, b)
    s, c = float(np.linalg.norm(cross)), float(np.clip(a @ b, -1.0, 1.0))
    if s < 1e-12:
        return np.zeros(3)
    out: Array = cross / s * math.atan2(s, c)
    return out


__all__ = ["FaceProbe", "TouchOff", "TouchOffConfig", "probe_geometry", "tilt_slope"]
