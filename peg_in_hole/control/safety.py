"""Safety in the control layer: raw F/T limits, and the search's guards on its motion.

Two configs, two levels acting on the F/T readings tick by tick:

- **Raw limits** (:class:`LimitsConfig`, ``control.limits``: ``max_force_n``,
  ``max_torque_nm``): ``ComplianceController.step`` cuts the step short at the first reading
  past either and flags it (``StepLog.safety_tripped``), in either tick loop; the episode ends.
- **Guards** (:class:`GuardConfig`, ``control.guard``), which a :class:`SafetyMonitor` (the
  step's ``halt`` callback) applies to the search's moves: the mean of the last
  ``average_samples`` readings against its own limits (:attr:`SafetyMonitor.tripped`, a
  failure too), a guarded move on the force across the tool axis (``lateral_n``), the yield
  at a halt, and the search's drop halt (the normal force below a threshold for some readings
  running, or below a floor once). When it fires, the rest of the step's motion is dropped
  (the force law goes on).

A task builds one monitor and, each step::

    log = controller.step(delta, halt=monitor, yield_normal=monitor.yield_normal)
    tripped = log.safety_tripped or monitor.tripped

The touch-off's descent and the walk by feel halt their moves with monitors too.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LimitsConfig:
    """The raw force/torque limits of the control layer: a reading past one ends the episode."""

    max_force_n: float = 150.0
    """Safety limit on |F|, N; above it the step is cut short and flagged."""
    max_torque_nm: float = 3.0
    """Safety limit on |M|, N·m."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("max_force_n", "max_torque_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"control.limits.{name} must be a finite number > 0, got {value!r}"
                )


@dataclass(frozen=True)
class GuardConfig:
    """The guards on the search's motion (:class:`SafetyMonitor`): an averaged monitor, a
    guarded move and a yield at a halt; all off by default (the insertion runs without them)."""

    average_samples: int = 0
    """Readings averaged by the monitor, at 200 Hz (3: 15 ms); 0: no averaged monitor (the
    search uses 3). Sliding the peg across the face gives single-sample spikes (the contact
    solver's stick-slip) that a raw limit takes for a collision; F/T safety on a real cell acts
    on the filtered signal."""
    average_max_force_n: float = 150.0
    """Limit on |F| of the average, N (the paper's limit); past it the episode ends."""
    average_max_torque_nm: float = 3.0
    """Limit on |M| of the average, N·m."""
    lateral_n: float = 0.0
    """A guarded move: the step's motion stops when one reading's contact force across the
    tool axis passes this, N (sliding friction gives about 10 N on top of the arm's 8–9 N at
    rest); 0: off (the search stage: 20, the paper system's 30). A peg whose leading edge has dipped into the mouth
    catches the far rim, and position control in the plane would push on until the safety
    limit stops the episode."""
    yield_at_halt: bool = False
    """When the motion halts, also move the position target in the plane onto where the tip
    is, so an arm stopped against the bore stops pushing on it (off: the target stays up to a
    tick's travel past the wall; the shipped policy was trained that way)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("average_max_force_n", "average_max_torque_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"control.guard.{name} must be a finite number > 0, got {value!r}")
        samples = self.average_samples
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 0:
            raise ValueError(
                f"control.guard.average_samples must be an integer >= 0, got {samples!r}"
            )
        if not (math.isfinite(self.lateral_n) and self.lateral_n >= 0):
            raise ValueError(
                f"control.guard.lateral_n must be a finite number >= 0, got {self.lateral_n!r}"
            )
        if not isinstance(self.yield_at_halt, bool):
            raise ValueError(
                f"control.guard.yield_at_halt must be true or false, got {self.yield_at_halt!r}"
            )


class SafetyMonitor:
    """The per-tick watch on the F/T readings of one policy step (a step's ``halt``).

    ``axis`` is the tool axis (the hole's axis), a unit vector, world; the force along it is
    taken less ``bias`` (3,: a free-air reading; zero by default). The watch stops the step's
    motion at the first reading that passes one of its rules:

    - the drop halt: the force along ``axis`` below ``threshold_n`` for ``halt_samples``
      readings running, or below ``floor_n`` once (the search's drop detector);
    - the touch halt: the force along ``axis`` above ``above_n`` once (a touch-off's descent);
    - the guards of ``config`` (:class:`GuardConfig`): the guarded move across the axis, and
      the averaged monitor, whose trip is also a failure (:attr:`tripped`).

    The defaults turn each rule off. The rules are data, so the compiled tick loop checks them
    in C (:meth:`watch_values`) with the same arithmetic as :meth:`watch`, the Python loop's.
    ``ComplianceController.step`` resets the watch when a step starts.
    """

    def __init__(
        self,
        config: GuardConfig,
        axis: Array,
        *,
        threshold_n: float = -math.inf,
        halt_samples: int = 1,
        floor_n: float = -math.inf,
        above_n: float = math.inf,
        bias: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        config.validate()
        if not isinstance(halt_samples, int) or halt_samples < 1:
            raise ValueError(f"halt_samples must be an integer >= 1, got {halt_samples!r}")
        self.config = config
        self._ax, self._ay, self._az = (float(v) for v in axis)
        self._bx, self._by, self._bz = (float(v) for v in bias)
        self._threshold = threshold_n
        self._need = halt_samples
        self._floor = floor_n
        self._above = above_n
        self._window = config.average_samples
        self._f2 = config.average_max_force_n**2
        self._m2 = config.average_max_torque_nm**2
        guard = config.lateral_n
        self._guard2 = guard**2 if guard else math.inf
        self._recent: deque[tuple[float, ...]] = deque(maxlen=self._window)
        self._values: Array | None = None
        self._low = 0
        self._guarded = False
        self.tripped = False
        """The averaged wrench passed its limits during this step (a failure, like the raw
        limit's ``StepLog.safety_tripped``)."""
        self.halted = False
        """The watch stopped this step's motion."""
        self.yield_normal: Array | None = (
            np.array([self._ax, self._ay, self._az]) if config.yield_at_halt else None
        )
        """The step's ``yield_normal``: the axis where ``yield_at_halt`` is set, else None."""

    def set_axis(self, axis: Array) -> None:
        """Watch along another tool axis (a hole axis measured by a touch-off)."""
        self._ax, self._ay, self._az = (float(v) for v in axis)
        self._values = None  # the compiled loop's copy of the rules: made again when asked
        if self.yield_normal is not None:
            self.yield_normal = np.array([self._ax, self._ay, self._az])

    def reset(self) -> None:
        """Start a policy step: forget the readings, the counts, the halt and the trip."""
        self._recent.clear()
        self._low = 0
        self._guarded = False
        self.tripped = False
        self.halted = False

    def watch(self, w: tuple[float, ...]) -> bool:
        """Take one reading (F N, M N·m, world axes); True: stop the step's motion."""
        recent, window = self._recent, self._window
        recent.append(w)
        normal = (
            (w[0] - self._bx) * self._ax
            + (w[1] - self._by) * self._ay
            + (w[2] - self._bz) * self._az
        )
        self._low = self._low + 1 if normal < self._threshold else 0
        if normal < self._floor:
            self._low = self._need
        pushed = normal > self._above
        if w[0] * w[0] + w[1] * w[1] + w[2] * w[2] - normal * normal > self._guard2:
            self._guarded = True
        if window and len(recent) == window:
            m0, m1, m2, m3, m4, m5 = (sum(r[i] for r in recent) / window for i in range(6))
            if m0 * m0 + m1 * m1 + m2 * m2 > self._f2 or m3 * m3 + m4 * m4 + m5 * m5 > self._m2:
                self.tripped = True
        self.halted = self.tripped or pushed or self._guarded or self._low >= self._need
        return self.halted

    def watch_values(self, layout: dict[str, slice], size: int) -> Array:
        """The rules as the compiled loop's watch array of ``size`` (``layout``: name →
        slice), made once and again only after :meth:`set_axis`."""
        if self._values is not None:
            return self._values
        values = np.zeros(size)
        values[layout["axis"]] = (self._ax, self._ay, self._az)
        values[layout["bias"]] = (self._bx, self._by, self._bz)
        values[layout["below"]] = self._threshold
        values[layout["need"]] = self._need
        values[layout["floor"]] = self._floor
        values[layout["above"]] = self._above
        values[layout["guard_sq"]] = self._guard2
        values[layout["window"]] = self._window
        values[layout["average_force_sq"]] = self._f2
        values[layout["average_torque_sq"]] = self._m2
        self._values = values
        return values

    def settle(self, halted: bool, tripped: bool) -> None:
        """Take the compiled loop's outcome of the step: whether it halted, and whether the
        average tripped."""
        self.halted, self.tripped = halted, tripped


def refuse_search_only(guard: GuardConfig) -> None:
    """The guards (``control.guard``: the averaged monitor, the guarded move, the yield at a
    halt) watch the search's moves (:class:`SafetyMonitor`); the insertion's steps run without
    them, so a setting of one here would change nothing: refuse it in one clear line."""
    neutral = GuardConfig()
    for name in ("average_samples", "lateral_n", "yield_at_halt"):
        value, off = getattr(guard, name), getattr(neutral, name)
        if value != off:
            raise ValueError(
                f"control.guard.{name} only acts on the search's moves; the insertion's must "
                f"be {off!r}, got {value!r}"
            )
