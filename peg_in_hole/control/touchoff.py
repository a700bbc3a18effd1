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
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.controller import ComplianceController, ControlConfig
from peg_in_hole.control.force import ForceControlConfig
from peg_in_hole.control.ik import quat_from_rotvec
from peg_in_hole.control.safety import GuardConfig, SafetyMonitor
from peg_in_hole.control.steplog import StepLog
from peg_in_hole.sim.scene import hole_quat
from peg_in_hole.sim.shapes import clearing_distance, face_start, inside, outline, separation
from peg_in_hole.sim.shapes import shape as shape_of

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TouchOffConfig:
    """Where and how the face is touched."""

    points: int = 3
    """Touch points, evenly around the mouth (three fix a plane)."""
    clearance_mm: float = 1.0
    """Gap kept between the peg's footprint and the hole's outline at a touch point (a
    polygon's also to the face's outer edge), mm."""
    descent_mm: float = 0.5
    """Speed of the guarded move, as its descent in one policy step, mm (0.5: 4 mm/s at 8 Hz).
    The impact of a rigid tool on the face grows with the speed: peaks of about 30 N at 0.5 mm
    a step, 70 N at 1 mm (8 touch-offs under a ±10° tilt each); a tool float takes it (peaks
    of about 10 N at 2 mm a step, 13 N at 3 mm, 14 N at 4 mm under a ±10° tilt)."""
    contact_n: float = 5.0
    """Force along the believed axis that stops a guarded move, N."""
    lift_mm: float = 2.0
    """Height above the highest the face can be at a point, where each descent starts, mm."""
    touch_ticks: int = 5
    """Control ticks of one short step near the face: the guarded descent goes on in steps
    this long (at the same speed, ``descent_mm`` per policy step), so a touch stops within
    one of them rather than at the end of a policy step, and the peg lifts off the face in
    one of them (the moves between the points take a policy step each)."""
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
        if not isinstance(self.touch_ticks, int) or not 1 <= self.touch_ticks <= 25:
            raise ValueError(
                f"touch_off.touch_ticks must be an integer in [1, 25], got {self.touch_ticks!r}"
            )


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
    rest_wrench: Array = field(default_factory=lambda: np.zeros((0, 6)))
    """The readings of the last step, held at rest at the start in free air, N, N·m (n, 6):
    what a sensor zero reads."""


class FaceProbe:
    """Touches the face around the mouth with the arm of ``controller`` (not owned).

    Forces are read relative to the first reading of the touch-off (the peg at rest in free
    air), so an unzeroed sensor touches off as a zeroed one does, and the sensor can be
    zeroed on the touch-off's last step.
    """

    def __init__(self, controller: ComplianceController, config: TouchOffConfig) -> None:
        config.validate()
        self.config = config
        self.task_controller = controller
        self.probe = controller.sibling(config.control)
        self.fine = controller.sibling(replace(config.control, ticks_per_step=config.touch_ticks))
        """The short steps near the face (``TouchOffConfig.touch_ticks``)."""
        self._torque = 0.0
        self._base: Array | None = None
        self._holding = self.probe
        """The one of the two that drives the arm now."""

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
        measured axis, to ``end`` along that axis (hole frame, m: a start above the mouth),
        hold it there a step at rest and hand the arm back to the task's controller.

        ``given_normal`` (world) skips the touches and takes that axis as measured: a training
        shortcut for a touch-off whose measured axis is within 0.06° of the true one, at a
        fraction of its simulated time (the moves to the start are made all the same)."""
        cfg, probe = self.config, self.probe
        probe.take_over(self.task_controller)
        self._torque, self._base, self._holding = 0.0, None, probe
        axis = hole_rot[:, 2]
        time_s, peak, touched = 0.0, 0.0, True
        above = rise_m + cfg.lift_mm * 1e-3
        points: list[Array] = []
        for k in range(cfg.points if given_normal is None else 0):
            phi = 2.0 * math.pi * k / cfg.points
            spot = mouth + hole_rot @ np.array(
                [radius_m * math.cos(phi), radius_m * math.sin(phi), 0]
            )
            # Over the point from the start or from above the last one: a straight line
            # between two poses clear of the face's plane stays clear of it.
            t, f = self._move_to(probe, spot + axis * above)
            hit, t_down, f_down = self._descend(axis, above + rise_m + 2e-3)
            touched &= hit
            points.append(probe.tcp_pose()[0])
            t_up, f_up = self._move_to(self.fine, spot + axis * above)  # up off the face
            time_s, peak = time_s + t + t_down + t_up, max(peak, f, f_down, f_up)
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
        # Straight to the start, turning on the way: the peg's lowest point above the face's
        # plane changes linearly along the move, clear of it at both ends.
        t, f = self._move_to(probe, goal, rotvec)
        time_s, peak = time_s + t, max(peak, f)
        log = self._step(probe, goal, rotvec)  # a step at rest: the arm catches up with it
        time_s, peak = time_s + log.ticks * probe.config.tick_s, max(peak, self._peak(log))
        self.task_controller.take_over(probe)
        tilt = math.degrees(float(np.linalg.norm(rotvec)))
        return TouchOff(
            rotation, rotvec, pts, tilt, time_s, peak, self._torque, touched, log.wrench
        )

    def _step(
        self,
        mover: ComplianceController,
        pos: Array,
        rotvec: Array | None = None,
        halt: SafetyMonitor | None = None,
        yield_normal: Array | None = None,
        relative: bool = False,
    ) -> StepLog:
        """One step of ``mover`` (the probe or its short steps; it takes the arm over from
        the other) to a pose (the orientation: tool-down turned by ``rotvec``; None: as it
        is; ``relative``: ``pos`` is the motion), with the controller's ``halt`` and
        ``yield_normal``."""
        if mover is not self._holding:
            mover.take_over(self._holding)
            self._holding = mover
        delta = np.zeros(6)
        delta[:3] = pos if relative else pos - mover.nominal[:3]
        if rotvec is not None:
            delta[3:] = rotvec - mover.nominal[3:]
        log = mover.step(delta, halt=halt, yield_normal=yield_normal)
        if self._base is None and len(log.wrench):
            self._base = log.wrench[0].copy()  # at rest in free air: the touch-off's zero
        self._torque = max(self._torque, self._peak(log, torque=True))
        return log

    def _move_to(
        self, mover: ComplianceController, pos: Array, rotvec: Array | None = None
    ) -> tuple[float, float]:
        """One step to a pose in free space; its time and peak force."""
        log = self._step(mover, pos, rotvec)
        return log.ticks * mover.config.tick_s, self._peak(log)

    def _peak(self, log: StepLog, torque: bool = False) -> float:
        """The largest |F| (or |M|) of a step's readings, relative to free air."""
        base = np.zeros(6) if self._base is None else self._base
        return _peak(log.wrench - base, torque)

    def _descend(self, axis: Array, depth_m: float) -> tuple[bool, float, float]:
        """Guarded short steps down ``axis`` until the force along it (relative to free air)
        passes the threshold (then the step's motion stops within a tick) or ``depth_m`` is
        travelled."""
        cfg, fine = self.config, self.fine
        limit = cfg.contact_n
        # the speed is the descent in one of the task's policy steps, however long the moves' steps
        policy_ticks = self.task_controller.config.ticks_per_step
        per_step = cfg.descent_mm * 1e-3 * cfg.touch_ticks / policy_ticks
        hit = False
        # the free-air reading, once: a move to the point came first and set it
        b = (np.zeros(6) if self._base is None else self._base)[:3]
        touch = SafetyMonitor(GuardConfig(), axis, above_n=limit, bias=(b[0], b[1], b[2]))
        time_s, peak, travelled = 0.0, 0.0, 0.0
        while not hit and travelled < depth_m:
            log = self._step(fine, -axis * per_step, halt=touch, yield_normal=axis, relative=True)
            hit = touch.halted
            time_s += log.ticks * fine.config.tick_s
            peak = max(peak, self._peak(log))
            travelled += per_step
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
    chamfer_mm: float = 0.0,
    edge_radius_mm: float = 0.0,
) -> tuple[float, float]:
    """Where a touch-off touches (distance from the believed axis, m) and the most the face
    can stand above its believed plane under the peg there (m), from the part's shape and size,
    the widest clearance, the wall, the mouth's chamfer and its round, and the largest hole
    position error and tilt the cell allows (the tolerances are known, the tilt is not); one
    clear error when the peg's footprint there does not fit on the top face.

    A round peg touches at its circumradius beyond the hole's (the chamfer inside the gap); a
    polygon touches as close to the mouth as its footprint, in the believed frame, keeps
    ``config.clearance_mm`` plus the position error clear of the flat face's edges at every
    tilt of the range, as the face seen along the believed axis (:func:`_face_map`) has them."""
    size, shift = size_mm * 1e-3, math.sqrt(2) * shift_mm * 1e-3
    if shape_of(shape).sides is not None:
        mouth_grow = (clearance_mm * 0.5 + face_start(chamfer_mm, edge_radius_mm)) * 1e-3
        placed = _polygon_geometry(
            np.array(outline(shape, size)),
            np.array(outline(shape, size, mouth_grow)),
            np.array(outline(shape, size, wall_mm * 1e-3)),  # the face's edge, tightest fit
            shift,
            tilt_deg,
            config,
        )
    else:
        hole_r = max(math.hypot(*v) for v in outline(shape, size, clearance_mm * 0.5e-3))
        peg_r = max(math.hypot(*v) for v in outline(shape, size))
        radius = hole_r + peg_r + config.clearance_mm * 1e-3 + shift
        fits = radius + peg_r <= hole_r + wall_mm * 1e-3 - shift
        placed = (radius, tilt_slope(tilt_deg) * (radius + peg_r)) if fits else None
    if placed is None:
        raise ValueError(
            f"task.touch_off: a {shape} peg of {size_mm} mm does not fit on the hole's "
            f"{wall_mm} mm wall beside the mouth (scene.hole.wall_mm)"
        )
    return placed


def _polygon_geometry(
    peg: Array,
    mouth: Array,
    rim: Array,
    shift: float,
    tilt_deg: tuple[float, float],
    config: TouchOffConfig,
) -> tuple[float, float] | None:
    """:func:`probe_geometry` of a polygon peg (its outline ``peg``; the face between the
    outlines ``mouth`` and ``rim``; the position error ``shift``, m): the least distance from
    the axis at which the peg's footprint, at each of the touch points (evenly around the mouth
    from +x), clears the mouth's edge and stays on the face by the margin, and the face's rise
    there; None where no distance does."""
    margin = config.clearance_mm * 1e-3 + shift
    phi = 2.0 * math.pi * np.arange(config.points) / config.points
    ways = np.stack([np.cos(phi), np.sin(phi)], axis=1)  # (points, 2)
    faces = [(mouth @ m.T, rim @ m.T) for m in map(_face_map, _tilt_samples(tilt_deg))]
    radius = max(clearing_distance(hole, peg, u, margin) for hole, _ in faces for u in ways)
    feet = [peg + radius * u for u in ways]
    slack = min(
        min(separation(hole, foot), inside(edge, foot)) for hole, edge in faces for foot in feet
    )
    if slack < margin - 1e-9:
        return None
    reach = max(float(np.linalg.norm(foot, axis=1).max()) for foot in feet) + shift
    return radius, tilt_slope(tilt_deg) * reach


def _tilt_samples(tilt_deg: tuple[float, float]) -> list[tuple[float, float]]:
    """The tilts (about x, about y) a range's extremes and its zero make, degrees."""
    lo, hi = tilt_deg
    values = sorted({lo, hi, *([0.0] if lo < 0.0 < hi else [])})
    return [(a, b) for a in values for b in values]


def _face_map(tilt: tuple[float, float]) -> Array:
    """The (2, 2) map that takes a point of a face tilted by ``tilt`` (its own frame) to where
    it lies seen along the believed, untilted axis."""
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, hole_quat(tilt))
    out: Array = flat.reshape(3, 3)[:2, :2]
    return out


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


__all__ = [
    "FaceProbe",
    "TouchOff",
    "TouchOffConfig",
    "probe_geometry",
    "tilt_slope",
]
