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
        self.site = model.site(names.FT_SITE).id
        adr_f = int(model.sensor_adr[model.sensor(names.FORCE_SENSOR).id])
        adr_m = int(model.sensor_adr[model.sensor(names.TORQUE_SENSOR).id])
        if adr_m != adr_f + 3:
            raise ValueError("the model's torque sensor must follow its force sensor")
        self.adr = adr_f
        """Index of the force reading in ``sensordata`` (the torque follows it)."""
        peg = model.body(names.PEG_BODY).id
        weight = float(model.body_subtreemass[peg]) * -model.opt.gravity  # (3,) world, N
        self.weight = [float(v) for v in weight]
        """The peg's weight, world, N (3 floats)."""
        com = model.body_ipos[peg] - model.site_pos[self.site]  # site frame, m
        self.com = [float(v) for v in com]
        """The peg's centre of mass from the sensor site, site frame, m (3 floats)."""
        self.bias = [float(v) for v in config.bias]
        self._std = np.array(config.noise_std, dtype=np.float64)
        self.noisy = bool(self._std.any())
        self.rng = np.random.default_rng(seed)
        self.values: tuple[float, ...] = (0.0,) * 6  # the held reading, as floats
        self.force_sq = 0.0  # |F|² of the held reading, N²
        self.torque_sq = 0.0  # |M|² of the held reading, N²·m²

    def set_errors(
        self, bias: tuple[float, ...] | None = None, noise_std: tuple[float, ...] | None = None
    ) -> None:
        """This episode's bias and noise (6 values each); None puts back the config's."""
        self.bias = [float(v) for v in (self.config.bias if bias is None else bias)]
        std = self.config.noise_std if noise_std is None else noise_std
        self._std = np.array(std, dtype=np.float64)
        self.noisy = bool(self._std.any())

    def zero(self, offset: NDArray[np.float64]) -> None:
        """Take ``offset`` (6,), the mean of readings with nothing touching the peg, as the
        sensor's zero and subtract it from every reading after it, as a real cell's zeroing
        does (UR's ``zeroFtSensor``): the bias then becomes what the readings' noise left of
        it. A new episode's :meth:`set_errors` undoes it."""
        self.bias = [float(b - o) for b, o in zip(self.bias, offset, strict=True)]

    @property
    def wrench(self) -> NDArray[np.float64]:
        """The held reading (6,): N, N·m, world axes (a new array of :attr:`values`)."""
        return np.array(self.values)

    def read(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """Take a sample now and hold it; returns the held wrench (6,)."""
        self.read_floats(data)
        return self.wrench

    def draw_noise(self, samples: int) -> NDArray[np.float64]:
        """Noise for the next ``samples`` readings (samples, 6), drawn at once: the same
        numbers as drawing them one reading at a time."""
        out: NDArray[np.float64] = self._std * self.rng.standard_normal((samples, 6))
        return out

    def read_floats(
        self, data: mujoco.MjData, noise: list[float] | None = None
    ) -> tuple[float, ...]:
        """:meth:`read` as six floats (the control tick's fast path). ``noise`` (six floats, from :meth:`draw_noise`) replaces
        the draw of a noisy sensor."""
        r0, r1, r2, r3, r4, r5, r6, r7, r8 = data.site_xmat[self.site].tolist()  # site → world
        fx, fy, fz, mx, my, mz = data.sensordata[self.adr : self.adr + 6].tolist()
        # MuJoCo reports what the flange exerts on the peg, in the sensor frame. The
        # environment's wrench on the peg balances it and the peg's weight (the peg's
        # acceleration is negligible at these speeds). Plain floats: see PIForceController.
        wx, wy, wz = self.weight
        cx, cy, cz = self.com
        rx, ry, rz = (
            r0 * cx + r1 * cy + r2 * cz,
            r3 * cx + r4 * cy + r5 * cz,
            r6 * cx + r7 * cy + r8 * cz,
        )
        bx, by, bz, bmx, bmy, bmz = self.bias
        f0 = wx - (r0 * fx + r1 * fy + r2 * fz) + bx
        f1 = wy - (r3 * fx + r4 * fy + r5 * fz) + by
        f2 = wz - (r6 * fx + r7 * fy + r8 * fz) + bz
        # Torque of the weight (−w) about the sensor origin is r × (−w).
        m0 = -(r0 * mx + r1 * my + r2 * mz) + (ry * wz - rz * wy) + bmx
        m1 = -(r3 * mx + r4 * my + r5 * mz) + (rz * wx - rx * wz) + bmy
        m2 = -(r6 * mx + r7 * my + r8 * mz) + (rx * wy - ry * wx) + bmz
        if self.noisy:
            n0, n1, n2, n3, n4, n5 = self.draw_noise(1)[0].tolist() if noise is None else noise
            f0, f1, f2, m0, m1, m2 = f0 + n0, f1 + n1, f2 + n2, m0 + n3, m1 + n4, m2 + n5
        self.values = (f0, f1, f2, m0, m1, m2)
        self.force_sq = f0 * f0 + f1 * f1 + f2 * f2
        self.torque_sq = m0 * m0 + m1 * m1 + m2 * m2
        return self.values

    def load_values(self, values: tuple[float, ...], force_sq: float, torque_sq: float) -> None:
        """Hold a reading taken by the compiled tick loop."""
        self.values, self.force_sq, self.torque_sq = values, force_sq, torque_sq
