"""Camera realism: what a real camera does to a clean render.

A rendered frame is exact; a real one is not. :class:`CameraRealism` draws, per episode (or
per dataset sample), an exposure gain, a colour balance, a lens blur, a noise level and a small
error of each camera's pose (the cameras are not quite where the calibration says), and
applies the image part to every frame with fresh sensor noise. The segmentation network is
scored on such frames (``vision dataset --realism``) and the search runs on them
(``task.camera_realism``). All off by default: the shipped U-Net's data are clean renders.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from peg_in_hole.sim.looks import jitter_cameras


@dataclass(frozen=True)
class CameraRealismConfig:
    """Ranges of the camera's imperfections, each ``(low, high)`` drawn uniformly."""

    noise_std: tuple[float, float] = (0.0, 0.0)
    """Standard deviation of the per-pixel Gaussian sensor noise, grey levels (0-255)."""
    blur_sigma_px: tuple[float, float] = (0.0, 0.0)
    """Gaussian blur of the lens and focus, pixels."""
    exposure: tuple[float, float] = (1.0, 1.0)
    """Gain on every pixel's intensity."""
    colour_gain: tuple[float, float] = (1.0, 1.0)
    """Gain of each colour channel (white balance), one draw per channel."""
    camera_shift_mm: float = 0.0
    """Standard deviation of each camera's position error, mm."""
    camera_turn_deg: float = 0.0
    """Standard deviation of each camera's orientation error about each axis, degrees."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for f in fields(self):
            value = getattr(self, f.name)
            pair = value if isinstance(value, tuple) else (value, value)
            lo, hi = pair
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(
                    f"camera_realism.{f.name} must be finite with 0 <= low <= high, got {value!r}"
                )

    def active(self) -> bool:
        """Anything differs from a clean render."""
        return self != CameraRealismConfig()


REALISTIC = CameraRealismConfig(
    noise_std=(2.0, 8.0),
    blur_sigma_px=(0.0, 1.0),
    exposure=(0.7, 1.3),
    colour_gain=(0.9, 1.1),
    camera_shift_mm=2.0,
    camera_turn_deg=0.5,
)
"""An industrial colour camera in a lit cell: sensor noise of 2-8 grey levels, up to a pixel of
blur, ±30% exposure, ±10% white balance per channel, a camera mounted within about 2 mm and
0.5° of where the calibration puts it."""


class CameraRealism:
    """Draws a camera's imperfections for a model (its camera poses, in place) and applies
    them to frames; :meth:`restore` puts the calibrated poses back."""

    def __init__(self, model: mujoco.MjModel, config: CameraRealismConfig) -> None:
        config.validate()
        self.model, self.config = model, config
        self._cam_pos = model.cam_pos.copy()
        self._cam_quat = model.cam_quat.copy()
        self._rng = np.random.default_rng(0)
        self.gain = np.ones(3)
        self.blur_sigma = 0.0
        self.noise_std = 0.0

    def restore(self) -> None:
        """The calibrated camera poses."""
        self.model.cam_pos[:] = self._cam_pos
        self.model.cam_quat[:] = self._cam_quat

    @contextmanager
    def calibrated(self, data: mujoco.MjData) -> Iterator[None]:
        """The calibrated camera poses for the duration, in the model and in ``data`` (what
        the renderer reads); the drawn ones back in both after."""
        drawn_pos, drawn_quat = self.model.cam_pos.copy(), self.model.cam_quat.copy()
        self.restore()
        mujoco.mj_camlight(self.model, data)
        try:
            yield
        finally:
            self.model.cam_pos[:] = drawn_pos
            self.model.cam_quat[:] = drawn_quat
            mujoco.mj_camlight(self.model, data)

    def draw(self, rng: np.random.Generator) -> dict[str, float]:
        """A camera for the next frames: exposure, colour, blur, noise level and pose errors;
        returns the drawn values by name."""
        c, m = self.config, self.model
        exposure = float(rng.uniform(*c.exposure))
        colour = rng.uniform(*c.colour_gain, size=3)
        self.gain = exposure * colour
        self.blur_sigma = float(rng.uniform(*c.blur_sigma_px))
        self.noise_std = float(rng.uniform(*c.noise_std))
        self.restore()
        jitter_cameras(m, self._cam_pos, self._cam_quat, rng, c.camera_shift_mm, c.camera_turn_deg)
        self._rng = np.random.default_rng(int(rng.integers(2**31)))
        return {
            "exposure": exposure,
            **{f"colour_gain_{ch}": float(g) for ch, g in zip("rgb", colour, strict=True)},
            "blur_sigma_px": self.blur_sigma,
            "noise_std": self.noise_std,
        }

    def apply(self, rgb: np.ndarray) -> np.ndarray:
        """The frames (..., H, W, 3) uint8 as the drawn camera sees them (fresh noise)."""
        out = rgb.astype(np.float32) * self.gain.astype(np.float32)
        if self.blur_sigma > 0:
            out = _blur(out, self.blur_sigma)
        if self.noise_std > 0:
            out += self._rng.normal(0.0, self.noise_std, out.shape).astype(np.float32)
        result: np.ndarray = np.clip(np.rint(out), 0, 255).astype(np.uint8)
        return result


def _blur(images: np.ndarray, sigma: float) -> np.ndarray:
    """Separable Gaussian blur over the two image axes (..., H, W, C), edges clamped."""
    radius = max(1, math.ceil(3 * sigma))
    x = np.arange(-radius, radius + 1, dtype=np.float32)
    kernel = np.exp(-0.5 * (x / sigma) ** 2)
    kernel /= kernel.sum()
    out = images
    for axis in (-3, -2):
        first = np.repeat(np.take(out, [0], axis=axis), radius, axis=axis)
        last = np.repeat(np.take(out, [-1], axis=axis), radius, axis=axis)
        padded = np.concatenate([first, out, last], axis=axis)
        n = out.shape[axis]
        acc = np.zeros_like(out)
        for i, w in enumerate(kernel):
            acc += w * np.take(padded, np.arange(i, i + n), axis=axis)
        out = acc
    return out


__all__ = ["REALISTIC", "CameraRealism", "CameraRealismConfig"]
