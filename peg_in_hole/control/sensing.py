"""The wrist F/T sensor as the control layer sees it (paper §4.3).

The sensor samples at 300 Hz; the 200 Hz control tick keeps 10 of every 15 samples by holding
the newest sample at each tick (samples 0, 1, 3, 4, 6, 7, 9, 10, 12, 13 of each 15). A reading
is the wrench the environment exerts on the peg, in world axes, about the sensor's origin, with
the peg's own weight tared away, plus a configured bias and Gaussian noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.sim import names


@dataclass(frozen=True)
class SensorConfig:
    """Sampling, noise and bias of the F/T sensor."""

    rate_hz: float = 300.0
    """Sampling rate of the sensor, Hz (UR5e built-in sensor: 300 Hz)."""
    noise_std: tuple[float, float, float, float, float, float] = (0.0,) * 6
    """Standard deviation of the Gaussian noise on each axis: N, N, N, N·m, N·m, N·m."""
    bias: tuple[float, float, float, float, float, float] = (0.0,) * 6
    """Constant offset on each axis: N, N, N, N·m, N·m, N·m."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"sensor.rate_hz must be > 0, got {self.rate_hz!r}")
        for name in ("noise_std", "bias"):
            value = getattr(self, name)
            if len(value) != 6 or not all(math.isfinite(v) for v in value):
                raise ValueError(f"sensor.{name} must be six finite numbers, got {value!r}")
        if any(v < 0 for v in self.noise_std):
            raise ValueError(f"sensor.noise_std must be >= 0, got {self.noise_std!r}")


def latch_schedule(rate_hz: float, tick_s: float, physics_dt: float, ticks: int) -> list[int]:
    """For each of ``ticks`` control intervals, the physics step after which to latch a sample.

    Entry j is the number of physics steps into interval j (which ends at tick j + 1) after which
    the newest sensor sample at tick j + 1 has been taken; it is in 1 … steps per tick. The
    sensor must sample at least once per tick (``ControlConfig.validate`` checks it).
    """
    steps = round(tick_s / physics_dt)
    out = []
    for j in range(ticks):
        t_tick = (j + 1) * tick_s
        sample = math.floor(t_tick * rate_hz + 1e-9) / rate_hz  # newest sample at the tick
        into = math.floor((sample - j * tick_s) / physics_dt + 1e-9)
        out.append(min(max(into, 1), steps))
    return out


class ForceTorqueSensor:
    """Turns MuJoCo's ``<force>``/``<torque>`` readings into the tared world-frame wrench."""

    def __init__(
        self, model: mujoco.MjModel, config: SensorConfig | None = None, seed: int | None = None
    ) -> None:
        config = SensorConfig() if config is None else config
        config.validate()
        self.config = config
        self._site = model.site(names.FT_SITE).id
        adr_f = int(model.sensor_adr[model.sensor(names.FORCE_SENSOR).id])
        adr_m = int(model.sensor_adr[model.sensor(names.TORQUE_SENSOR).id])
        self._adr_f, self._adr_m = adr_f, adr_m
        peg = model.body(names.PEG_BODY).id
        self._weight = float(model.body_subtreemass[peg]) * -model.opt.gravity  # (3,) world, N
        self._com_local = model.body_ipos[peg] - model.site_pos[self._site]  # site frame, m
        self._bias = np.array(config.bias, dtype=np.float64)
        self._std = np.array(config.noise_std, dtype=np.float64)
        self._noisy = bool(self._std.any())
        self.rng = np.random.default_rng(seed)
        self.wrench = np.zeros(6)  # the held reading

    def read(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """Take a sample now and hold it; returns the held wrench (6,), a view."""
        rot = data.site_xmat[self._site].reshape(3, 3)  # site → world
        sd = data.sensordata
        # MuJoCo reports what the flange exerts on the peg, in the sensor frame. The
        # environment's wrench on the peg balances it and the peg's weight (the peg's
        # acceleration is negligible at these speeds).
        f_parent = rot @ sd[self._adr_f : self._adr_f + 3]
        m_parent = rot @ sd[self._adr_m : self._adr_m + 3]
        rx, ry, rz = rot @ self._com_local  # sensor origin → peg COM, world
        gx, gy, gz = -self._weight  # the peg's weight, N
        w = self.wrench
        w[:3] = self._weight - f_parent
        w[3] = -m_parent[0] - (ry * gz - rz * gy)
        w[4] = -m_parent[1] - (rz * gx - rx * gz)
        w[5] = -m_parent[2] - (rx * gy - ry * gx)
        w += self._bias
        if self._noisy:
            w += self._std * self.rng.standard_normal(6)
        return w
