"""The control process's wall clock: ticks at a fixed rate, each one's lateness measured.

:class:`TickClock` schedules tick ``k`` at ``start + k · period`` (absolute times, so a late tick
does not push the ones after it) and waits for it: a short sleep, then a spin over the last
``spin_s`` (``time.sleep`` alone overshoots by tens of µs to a millisecond). Each tick records
how late it began. :class:`PacedArm` puts any :class:`~peg_in_hole.control.backend.ArmBackend`
on that clock: every :meth:`~PacedArm.advance` waits for its tick first, and a ``watch``
callback sees every tick (the control process checks the decision link there).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.backend import ArmBackend

Array = NDArray[np.float64]


class TickClock:
    """Fixed-rate ticks on ``time.perf_counter``; ``lateness_s`` holds every tick's lateness."""

    def __init__(self, period_s: float, spin_s: float = 0.0015) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = period_s
        self.spin_s = spin_s
        self.start_s = time.perf_counter()
        self.tick = 0
        """The next tick's number."""
        self._late: list[float] = []

    def restart(self) -> None:
        """Tick 0 is now (lateness records are kept)."""
        self.start_s = time.perf_counter()
        self.tick = 0

    def rebase(self) -> None:
        """The next tick is due now: work done off the clock (a reset) is not lateness."""
        self.start_s = time.perf_counter() - self.tick * self.period_s

    @contextmanager
    def paused(self) -> Iterator[None]:
        """Time spent inside is not the loop's: the schedule moves on by it (a simulated
        camera's rendering, which a real camera does on its own hardware)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.start_s += time.perf_counter() - start

    def due_s(self, tick: int) -> float:
        """The ``perf_counter`` time tick ``tick`` is due."""
        return self.start_s + tick * self.period_s

    def wait(self) -> float:
        """Wait for the next tick; record and return how late it begins, s (0: on time)."""
        due = self.due_s(self.tick)
        now = time.perf_counter()
        if due - now > self.spin_s:
            time.sleep(due - now - self.spin_s)
        while (now := time.perf_counter()) < due:
            pass
        late = now - due
        if late > self.period_s:  # an overrun: go on from now rather than burst to catch up
            self.start_s += late
        self._late.append(late)
        self.tick += 1
        return late

    @property
    def lateness_s(self) -> Array:
        """Every tick's lateness so far, s."""
        return np.asarray(self._late)

    def report(self, miss_s: float | None = None) -> dict[str, Any]:
        """p50/p99/max lateness in ms, a histogram, and ticks later than ``miss_s`` (default:
        one period)."""
        return lateness_report(self.lateness_s, self.period_s if miss_s is None else miss_s)


HISTOGRAM_MS = (0.0, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, float("inf"))
"""Edges of the lateness histogram, ms."""


def lateness_report(late_s: Array, miss_s: float) -> dict[str, Any]:
    """Summary of a lateness record: count, p50/p99/max (ms), the histogram on
    ``HISTOGRAM_MS`` and how many were later than ``miss_s``."""
    ms = np.asarray(late_s, dtype=np.float64) * 1e3
    if ms.size == 0:
        return {"ticks": 0}
    counts, _ = np.histogram(ms, bins=np.array(HISTOGRAM_MS))
    return {
        "ticks": int(ms.size),
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
        "over_period": int((ms > miss_s * 1e3).sum()),
        "histogram_ms": {
            f"{lo:g}-{hi:g}": int(c)
            for lo, hi, c in zip(HISTOGRAM_MS[:-1], HISTOGRAM_MS[1:], counts, strict=True)
        },
    }


class PacedArm:
    """An arm backend whose ticks run on a :class:`TickClock` (the wall clock).

    Everything is the inner arm's; :meth:`advance` first waits for the tick, then calls
    ``watch`` (which may raise to stop the motion at this tick), and keeps the last joint
    targets commanded (:attr:`commanded`) so a stop can go on from them.
    """

    def __init__(
        self, inner: ArmBackend, clock: TickClock, watch: Callable[[], None] | None = None
    ) -> None:
        self.inner, self.clock, self.watch = inner, clock, watch
        self.commanded: list[float] = []
        """The joint targets the arm holds (the last :meth:`command` while not frozen)."""
        self.frozen = False
        """Hold :attr:`commanded` and ignore new targets (set by ``watch`` on a lost link)."""

    def __getattr__(self, name: str) -> Any:  # everything else is the inner arm's
        return getattr(self.inner, name)

    @property
    def time_s(self) -> float:
        return self.inner.time_s

    def reset(self, q: Array) -> None:
        """Reset the inner arm; its clock starts again: tick 0 is due now."""
        self.inner.reset(q)
        self.clock.restart()
        self.commanded = [float(v) for v in q]

    def joints(self) -> list[float]:
        return self.inner.joints()

    def wrench(self) -> tuple[float, ...]:
        return self.inner.wrench()

    def command(self, q: list[float]) -> None:
        if not self.frozen:
            self.commanded = list(q)
        self.inner.command(self.commanded)

    def begin_step(self, ticks: int) -> None:
        self.inner.begin_step(ticks)

    def advance(self) -> tuple[float, ...]:
        self.clock.wait()
        if self.watch is not None:
            self.watch()
        return self.inner.advance()

    def tip_pose(self) -> tuple[Array, Array]:
        return self.inner.tip_pose()

    def tip_position(self) -> Array:
        return self.inner.tip_position()

    def unstable(self) -> bool:
        return self.inner.unstable()


def realtime_priority(priority: int = 10) -> bool:
    """Put this process under SCHED_FIFO at ``priority``; False where the OS refuses."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError):  # not Linux, or not permitted
        return False
    return True


def stats(values: list[float]) -> dict[str, float]:
    """p50, p99 and max of ``values`` (empty: an empty dict)."""
    if not values:
        return {}
    v = np.asarray(values)
    return {
        "p50": float(np.percentile(v, 50)),
        "p99": float(np.percentile(v, 99)),
        "max": float(v.max()),
    }


__all__ = ["HISTOGRAM_MS", "PacedArm", "TickClock", "lateness_report", "realtime_priority", "stats"]
