"""The PI compliant force law of paper Eq. 2, in all six directions.

``P_s = K_p·e + K_i·∫e dt`` with ``e = w_measured − w_desired`` and ``K_p = ρ·K_i``. The output
is a compliant displacement (m on x, y, z; rad about x, y, z) added to the policy's pose target:
a measured force above the desired one moves the peg along that force, away from what pushes it.

Anti-windup is back-calculation: on an axis whose per-tick change or total displacement is
clamped, the integral is reset to the value that reproduces the displacement actually output
(``K_i·∫e = P_s − K_p·e``). Loss of contact therefore moves the peg at the clamped rate, and the
integral never holds more than the displacement it produced, so re-contact does not overshoot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec6 = NDArray[np.float64]


@dataclass(frozen=True)
class ForceControlConfig:
    """Gains, set point and limits of the PI force law (paper Eq. 2, §4.3)."""

    desired_wrench: tuple[float, float, float, float, float, float] = (
        0.0,
        0.0,
        25.0,
        0.0,
        0.0,
        0.0,
    )
    """Desired contact wrench (F_x, F_y, F_z N; M_x, M_y, M_z N·m), world axes, on the peg."""
    ki: tuple[float, float, float, float, float, float] = (2e-4, 2e-4, 4e-4, 0.02, 0.02, 0.02)
    """Integral gains K_i: m/(N·s) on forces, rad/(N·m·s) on torques."""
    rho: float = 0.002
    """K_p = ρ·K_i, s (paper §4.3)."""
    max_step: tuple[float, float, float, float, float, float] = (
        5e-5,
        5e-5,
        2.5e-5,
        5e-4,
        5e-4,
        5e-4,
    )
    """Largest change of the compliant displacement in one tick: m, m, m, rad, rad, rad."""
    max_offset: tuple[float, float, float, float, float, float] = (
        0.004,
        0.004,
        0.02,
        0.05,
        0.05,
        0.05,
    )
    """Largest compliant displacement from the policy's target: m, m, m, rad, rad, rad."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("desired_wrench", "ki", "max_step", "max_offset"):
            value = getattr(self, name)
            if len(value) != 6 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"force.{name} must be six finite numbers, got {value!r}")
        if any(k < 0 for k in self.ki):
            raise ValueError(f"force.ki must be >= 0 on every axis, got {self.ki!r}")
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"force.rho must be a finite number >= 0, got {self.rho!r}")
        for name in ("max_step", "max_offset"):
            if any(v <= 0 for v in getattr(self, name)):
                raise ValueError(
                    f"force.{name} must be > 0 on every axis, got {getattr(self, name)!r}"
                )

    @classmethod
    def position_only(cls) -> ForceControlConfig:
        """Zero gains: the compliant displacement stays zero (pure position control)."""
        return cls(ki=(0.0,) * 6)


class PIForceController:
    """Discrete PI force law; :meth:`update` once per control tick of ``dt`` seconds (the
    control layer's ``ControlConfig.tick_s``).

    The per-tick arithmetic runs on Python floats over the six axes: on 6-vectors that is about
    three times cheaper than NumPy's per-call overhead (benchmarks/sim_throughput.py).
    """

    def __init__(self, config: ForceControlConfig | None = None, *, dt: float) -> None:
        config = ForceControlConfig() if config is None else config
        config.validate()
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"the force law's dt (control.tick_s) must be > 0, got {dt!r}")
        self.config = config
        self._desired = [float(v) for v in config.desired_wrench]
        self._ki = [float(v) for v in config.ki]
        self._kp = [config.rho * k for k in self._ki]
        self._max_step = [float(v) for v in config.max_step]
        self._max_offset = [float(v) for v in config.max_offset]
        self.dt = dt
        """Control tick, s."""
        self._build_axes()
        self._integral = [0.0] * 6  # ∫e dt, N·s and N·m·s
        self._change = [0.0] * 6
        self.displacement = [0.0] * 6
        """P_s as a live list of six floats, m and rad (read it, do not write it)."""

    @property
    def integral(self) -> Vec6:
        """∫e dt on each axis (6,): N·s, N·m·s (a copy)."""
        return np.array(self._integral)

    @property
    def output(self) -> Vec6:
        """The compliant displacement P_s (6,): m, rad (a copy)."""
        return np.array(self.displacement)

    def reset(self) -> None:
        """Zero the integral and the output."""
        self._integral = [0.0] * 6
        self.displacement = [0.0] * 6

    def _build_axes(self) -> None:
        self._per_axis = list(
            zip(self._desired, self._kp, self._ki, self._max_offset, self._max_step, strict=True)
        )

    @property
    def axes(self) -> list[tuple[float, float, float, float, float]]:
        """(desired, K_p, K_i, largest displacement, largest change) per axis; a new list
        whenever :meth:`set_desired` changes them."""
        return self._per_axis

    def state_floats(self) -> list[float]:
        """∫e dt, P_s and the last change of P_s, 18 floats (the compiled tick loop's input)."""
        return [*self._integral, *self.displacement, *self._change]

    def load_state(self, integral: list[float], output: list[float], change: list[float]) -> None:
        """Take the state back from the compiled tick loop (six floats each)."""
        self._integral[:] = integral
        self.displacement[:] = output
        self._change[:] = change

    def set_axis_gain(
        self, axis: int, ki: float | None = None, max_step: float | None = None
    ) -> None:
        """Run ``axis`` (0–5) with another K_i (K_p follows by ρ) and largest change per tick;
        None: the config's. The integral and the displacement carry on."""
        c = self.config
        ki = float(c.ki[axis]) if ki is None else float(ki)
        self._ki[axis], self._kp[axis] = ki, c.rho * ki
        self._max_step[axis] = float(c.max_step[axis] if max_step is None else max_step)
        self._build_axes()

    def set_desired(self, wrench: Vec6) -> None:
        """Change the desired wrench (six values, world axes)."""
        self._desired = [float(v) for v in wrench]
        self._build_axes()

    def update(self, wrench: Vec6 | tuple[float, ...] | list[float]) -> Vec6:
        """Advance one tick with the measured ``wrench`` (6,); returns the change of P_s (6,).

        The displacement itself, P_s, is :attr:`output`.
        """
        w = wrench.tolist() if isinstance(wrench, np.ndarray) else wrench
        return np.array(self.update_floats(w))

    def update_floats(self, wrench: tuple[float, ...] | list[float]) -> list[float]:
        """:meth:`update` on six floats, returning six floats (the control tick's fast path)."""
        integral, output, change, dt = self._integral, self.displacement, self._change, self.dt
        for k, (desired, kp, ki, off, lim) in enumerate(self._per_axis):
            e = wrench[k] - desired
            i = integral[k] + e * dt
            law = kp * e + ki * i
            target = off if law > off else -off if law < -off else law
            before = output[k]
            step = target - before
            step = lim if step > lim else -lim if step < -lim else step
            out = before + step
            output[k] = out
            change[k] = step
            # Back-calculate the integral where the output could not follow the law.
            integral[k] = i if out == law or ki == 0.0 else (out - kp * e) / ki
        return change
