"""Find the hole's mouth by feel, where the hole is not quite where the robot believes it.

A touched-off fixture is known to a few tenths of a millimetre; a tight fit leaves the peg a
few hundredths of play. Lowered onto the believed axis, the peg then rests on the rim: part
of its end face stands on the top face, the rest hangs over the hole. The face pushes back
only under the part that stands on it, so the centre of pressure lies off the peg's axis, on
the side away from the hole. The wrist sensor sees it in the moments: a force ``F`` (the
face's push, mostly along the axis) acting at a point ``(x, y)`` of the peg's end, ``L`` below
the sensor, reads ``M_x = y·F_z + L·F_y`` and ``M_y = −x·F_z − L·F_x`` about the sensor
(lateral forces at the tip counted through the lever ``L``). So

    x = −(M_y + L·F_x) / F_z,    y = (M_x − L·F_y) / F_z,

and the hole lies the other way. The search presses the peg on the face with a light force,
reads where it rests, steps a little the other way, and does it again until the peg drops:
the tip falls below the height it touched at. Each step stops within a tick of the peg
losing its support (the axial force falling away), so the peg is not dragged over the mouth
into the far wall.

The same reading finds the hole from farther away. A peg that stands a few millimetres off a
mouth its own size hangs mostly over it and rests on a crescent of the face, so the centre of
pressure points straight away from the hole. Started with ``first_step_mm`` (the search
stage's finish, :attr:`~peg_in_hole.envs.search_config.SearchTaskConfig.feel_after`), the
step halves each time the direction read turns back on the last one, down to ``step_mm``: a
walk that closes in on the mouth like a bisection. The wrench is read in the hole's frame (the
measured one after a touch-off), so a tilted face does not shift the centre of pressure by
the lever times the tilt's sine.

The moves run on their own controller on the arm the task's controller drives, as the
touch-off's do (:mod:`peg_in_hole.control.touchoff`): a force law along the axis only (it
lowers the peg at the approach speed until it rests with ``press_n``), position control
across it. :meth:`~peg_in_hole.control.controller.ComplianceController.take_over` hands the
arm back and forth, with no reset.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.controller import ComplianceController
from peg_in_hole.control.force import ForceControlConfig
from peg_in_hole.control.safety import GuardConfig, SafetyMonitor

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FeelConfig:
    """How the hole is felt for: the press the peg rests with, its lateral steps, and the fall
    that counts as in the mouth (docs/robust-skills.md, "Finding the hole by feel")."""

    press_n: float = 8.0
    """Force the peg rests on the face with while the moments are read, N."""
    approach_mm_s: float = 1.0
    """Speed the force law lowers the peg at until it rests on the face, mm/s (a rigid tool
    meets the face with about 20 N at 1 mm/s and 30 N at 2 mm/s)."""
    step_mm: float = 0.1
    """Lateral step towards the hole after each reading, mm (the smallest, with
    ``first_step_mm``)."""
    first_step_mm: float = 0.0
    """The first lateral step, mm, halved at each reversal of the direction read down to
    ``step_mm``; 0: ``step_mm`` throughout."""
    drop_mm: float = 0.15
    """How far the tip must fall below the height it touched the face at to count as in the
    mouth, mm (a fall of that much with no support is not a tilt of the peg on the rim)."""
    unload: float = 0.4
    """A lateral step stops within a tick once the force along the axis falls below this
    fraction of ``press_n`` (the peg is losing its support over the mouth)."""
    max_steps: int = 60
    """Policy steps (``ticks_per_step`` control ticks each) the search may take, 7.5 s at
    8 Hz."""
    tare: bool = False
    """Zero the sensor in free air on the way down: the first reading with nothing under the
    peg is taken as the sensor's offset and subtracted from every reading after it (a real
    cell zeroes its F/T sensor this way before it feels). A force offset ``b`` across the axis
    shifts the centre of pressure read by ``L·b / press_n``: 2.5 mm for 0.4 N at a 50 mm lever
    and the 8 N press, which walks the peg the wrong way. False: the readings as the sensor gives them."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("press_n", "approach_mm_s", "step_mm", "drop_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"feel.{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.first_step_mm) and self.first_step_mm >= 0):
            raise ValueError(
                f"feel.first_step_mm must be a finite number >= 0, got {self.first_step_mm!r}"
            )
        if not (math.isfinite(self.unload) and 0 <= self.unload < 1):
            raise ValueError(f"feel.unload must be in [0, 1), got {self.unload!r}")
        if not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ValueError(f"feel.max_steps must be an integer >= 1, got {self.max_steps!r}")


@dataclass(frozen=True)
class Feel:
    """A search by feel's outcome."""

    found: bool
    """The peg dropped into the mouth (False: the step budget ran out, or the safety limits
    tripped, with the peg where it was)."""
    steps: int
    """Policy steps the search took."""
    readings: int
    """Centres of pressure read (lateral steps made)."""
    time_s: float
    """Simulated time the moves took, s."""
    max_force_n: float
    """Largest |F| read during the moves, N."""
    max_torque_nm: float
    """Largest |M| read during the moves, N·m."""
    tripped: bool
    """The control layer's safety limits tripped (or the simulation diverged) during the
    moves, which then stopped where they were."""

    def record(self) -> dict[str, Any]:
        """The outcome as an episode's info and a trial's record hold it."""
        return asdict(self)


def centre_of_pressure(wrench: Array, lever_m: float, frame: Array | None = None) -> Array:
    """Where on the peg's end a contact wrench (F, M about the sensor, world axes; the peg's
    end ``lever_m`` below the sensor along ``frame``'s z, the columns of a rotation; None:
    world, the peg tool-down) acts, relative to the peg's axis: (x, y) along ``frame``'s x and
    y, m. Zero when nothing pushes along the axis."""
    f, m = wrench[:3], wrench[3:]
    if frame is not None:
        f, m = frame.T @ f, frame.T @ m
    if f[2] <= 1e-6:
        return np.zeros(2)
    return np.array([-(m[1] + lever_m * f[0]) / f[2], (m[0] - lever_m * f[1]) / f[2]])


def axis_from_chamfer(
    force: Array, height_mm: float, clearance_mm: float, chamfer_mm: float, min_push_n: float
) -> Array:
    """Where the hole's axis lies from a tip resting in the mouth's 45° chamfer, relative to the
    tip, mm, across the axis (``force``: the contact force on the peg in the hole's frame;
    ``height_mm``: the tip's height above the mouth's plane, negative below it). The chamfer
    pushes the peg towards the axis, and at depth ``d`` its face lies ``clearance/2 + chamfer
    − d`` from the bore: so far along the push. Zero where the push across the axis is under
    ``min_push_n`` (no direction to read) or the tip is already in the bore."""
    lateral = np.asarray(force[:2], dtype=float)
    push = float(np.linalg.norm(lateral))
    reach = clearance_mm / 2 + chamfer_mm + min(height_mm, 0.0)
    if push < min_push_n or reach <= 0:
        return np.zeros(2)
    return lateral / push * reach


class FeelSearch:
    """Feels for the mouth with the arm of ``controller`` (not owned); ``lever_m``: the
    distance from the F/T sensor's origin to the peg's end."""

    def __init__(
        self, controller: ComplianceController, config: FeelConfig, lever_m: float
    ) -> None:
        config.validate()
        self.config = config
        self.lever_m = lever_m
        self.task_controller = controller
        tick = controller.config.tick_s
        base = controller.config.force
        law = ForceControlConfig(
            desired_wrench=(0.0, 0.0, config.press_n, 0.0, 0.0, 0.0),
            ki=(0.0, 0.0, base.ki[2], 0.0, 0.0, 0.0),
            rho=base.rho,
            max_step=(*base.max_step[:2], config.approach_mm_s * 1e-3 * tick, *base.max_step[3:]),
            max_offset=base.max_offset,
        )
        self.probe = controller.sibling(replace(controller.config, force=law))
        self.offset: Array | None = None
        """The last run's tare (the wrench read in free air, world axes), None without one."""

    def run(self, mouth: Array, hole_rot: Array, recentre: bool = True) -> Feel:
        """Put the peg over the believed axis (``hole_rot``'s z through ``mouth``; with
        ``recentre`` False: where it is), lower it onto whatever is there and feel towards the
        mouth until it drops in; then hand the arm back to the task's controller. The press is
        along world z (a hole tilted by a few degrees at most, as a touched-off one is once
        measured)."""
        cfg, probe = self.config, self.probe
        probe.take_over(self.task_controller)
        axis = hole_rot[:, 2]
        time_s, force, torque, steps, readings = 0.0, 0.0, 0.0, 0, 0
        # the peg unloads as it drops into the mouth: the motion stops at the first reading
        unloading = SafetyMonitor(GuardConfig(), axis, threshold_n=cfg.unload * cfg.press_n)

        def move(lateral: Array, guarded: bool) -> Array:
            nonlocal time_s, force, torque, steps
            delta = np.zeros(6)
            delta[:3] = hole_rot @ np.array([lateral[0], lateral[1], 0.0])
            log = probe.step(delta, halt=unloading if guarded else None)
            steps += 1
            time_s += log.ticks * probe.config.tick_s
            finite = log.wrench[np.isfinite(log.wrench).all(axis=1)]
            if len(finite):
                force = max(force, float(np.linalg.norm(finite[:, :3], axis=1).max()))
                torque = max(torque, float(np.linalg.norm(finite[:, 3:], axis=1).max()))
            tripped.append(bool(log.safety_tripped or log.unstable))
            return np.asarray(log.wrench[-5:].mean(axis=0), dtype=np.float64)

        tripped: list[bool] = []
        self.offset = None  # the sensor's reading in free air, once taken
        if recentre:
            tip = (probe.tcp_pose()[0] - mouth) @ hole_rot
            move(-tip[:2], guarded=False)  # over the believed axis, already on the way down
        touched: float | None = None
        found = False
        step_mm = cfg.first_step_mm or cfg.step_mm
        last = np.zeros(2)
        while steps < cfg.max_steps and not any(tripped):
            wrench = move(np.zeros(2), guarded=False)
            if self.offset is not None:
                wrench = wrench - self.offset
            height = float((probe.tcp_pose()[0] - mouth) @ axis)
            if touched is None:
                if float(wrench[:3] @ axis) <= 0.5 * cfg.press_n:
                    if cfg.tare and self.offset is None and height > 0:
                        self.offset = wrench  # above the mouth, nothing under it
                    # no face under the peg well below the mouth's plane: in the mouth already
                    found = height < -2 * cfg.drop_mm * 1e-3
                    if found:
                        break
                    continue
                touched = height  # resting on the face: read where, at once
            elif height < touched - cfg.drop_mm * 1e-3:
                if float(wrench[:3] @ axis) < 0.5 * cfg.press_n:
                    found = True  # fallen, and nothing holds it up: in the mouth
                    break
                touched = height  # fallen, but resting again: an edge of the rim
            away = centre_of_pressure(wrench, self.lever_m, hole_rot)
            norm = float(np.hypot(away[0], away[1]))
            if norm < 1e-6 or steps >= cfg.max_steps:
                continue  # nothing to read (or no step left): read again, or end
            towards = -away / norm
            if float(towards @ last) < 0:  # turned back: the mouth lies between
                step_mm = max(cfg.step_mm, step_mm / 2)
            last = towards
            move(towards * step_mm * 1e-3, guarded=True)
            readings += 1
        self.task_controller.take_over(probe)
        halted = any(tripped)
        return Feel(found and not halted, steps, readings, time_s, force, torque, halted)


__all__ = ["Feel", "FeelConfig", "FeelSearch", "centre_of_pressure"]
