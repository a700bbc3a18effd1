"""The visual randomizer: a per-sample look (light, object colours, camera poses) for the
auto-labelled segmentation data, edited into a compiled model in place."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class VisualRandomizationConfig:
    """How much each rendered sample differs from the nominal scene."""

    light_intensity: tuple[float, float] = (0.35, 1.0)
    """Range of the scene light's diffuse intensity (grey level, 0–1)."""
    ambient: tuple[float, float] = (0.05, 0.35)
    """Range of the headlight's ambient level."""
    light_tilt_deg: float = 35.0
    """Largest tilt of the scene light's direction from straight down, degrees."""
    colour_jitter: float = 0.25
    """Largest change of each RGB channel of every object's colour (0–1 scale)."""
    camera_shift_mm: float = 3.0
    """Standard deviation of each camera's position jitter, mm."""
    camera_turn_deg: float = 1.0
    """Standard deviation of each camera's orientation jitter about each axis, degrees."""
    near_mouth: float = 0.2
    """Fraction of samples started within ``mouth_mm`` of the hole (dropped into the mouth)."""
    mouth_mm: float = 1.5
    """Offset range of the near-mouth samples, mm."""
    lift_mm: float = 4.0
    """Largest start gap above the face of a sample (a lifted peg), mm; the rest are pressed on."""
    lifted: float = 0.2
    """Fraction of samples with the peg lifted off the face instead of pressed on."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("light_intensity", "ambient"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi <= 1):
                raise ValueError(
                    f"randomization.{name} must be 0 <= low <= high <= 1, got {(lo, hi)!r}"
                )
        for name in ("near_mouth", "lifted"):
            v = getattr(self, name)
            if not (0 <= v <= 1):
                raise ValueError(f"randomization.{name} must be in [0, 1], got {v!r}")
        for name in (
            "light_tilt_deg",
            "colour_jitter",
            "camera_shift_mm",
            "camera_turn_deg",
            "mouth_mm",
            "lift_mm",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"randomization.{name} must be a finite number >= 0, got {v!r}")


class SceneRandomizer:
    """Draws a look for a model and puts the nominal one back; edits the model in place."""

    def __init__(self, model: mujoco.MjModel, config: VisualRandomizationConfig) -> None:
        config.validate()
        self.model, self.config = model, config
        self._saved = {
            "geom_rgba": model.geom_rgba.copy(),
            "light_diffuse": model.light_diffuse.copy(),
            "light_dir": model.light_dir.copy(),
            "cam_pos": model.cam_pos.copy(),
            "cam_quat": model.cam_quat.copy(),
            "ambient": model.vis.headlight.ambient.copy(),
        }

    def restore(self) -> None:
        """The nominal look."""
        m, s = self.model, self._saved
        m.geom_rgba[:] = s["geom_rgba"]
        m.light_diffuse[:] = s["light_diffuse"]
        m.light_dir[:] = s["light_dir"]
        m.cam_pos[:] = s["cam_pos"]
        m.cam_quat[:] = s["cam_quat"]
        m.vis.headlight.ambient[:] = s["ambient"]

    def draw(self, rng: np.random.Generator) -> None:
        """A random look: light, colours (one draw per body, so an object stays one colour),
        camera poses."""
        self.restore()
        m, c, s = self.model, self.config, self._saved
        m.light_diffuse[:] = rng.uniform(*c.light_intensity, size=(m.nlight, 1))
        tilt = math.radians(c.light_tilt_deg) * math.sqrt(rng.uniform())
        azimuth = rng.uniform(0, 2 * math.pi)
        m.light_dir[:] = [
            math.sin(tilt) * math.cos(azimuth),
            math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt),
        ]
        m.vis.headlight.ambient[:] = rng.uniform(*c.ambient)
        shift = {
            body: rng.uniform(-c.colour_jitter, c.colour_jitter, 3)
            for body in set(m.geom_bodyid.tolist())
        }
        for g in range(m.ngeom):
            m.geom_rgba[g, :3] = np.clip(
                s["geom_rgba"][g, :3] + shift[int(m.geom_bodyid[g])], 0.02, 0.98
            )
        jitter_cameras(m, s["cam_pos"], s["cam_quat"], rng, c.camera_shift_mm, c.camera_turn_deg)


def jitter_cameras(
    model: mujoco.MjModel,
    cam_pos: np.ndarray,
    cam_quat: np.ndarray,
    rng: np.random.Generator,
    shift_mm: float,
    turn_deg: float,
) -> None:
    """Put every camera of ``model`` at its pose (``cam_pos``, ``cam_quat``) moved by a random
    error: a normal shift of ``shift_mm`` per axis, then for each camera a normal turn of
    ``turn_deg`` about each axis (in that order of draws)."""
    model.cam_pos[:] = cam_pos + rng.normal(0, shift_mm * 1e-3, cam_pos.shape)
    for k in range(model.ncam):
        turn = rng.normal(0, math.radians(turn_deg), 3)
        dq = np.zeros(4)
        mujoco.mju_axisAngle2Quat(
            dq, turn / (np.linalg.norm(turn) + 1e-12), float(np.linalg.norm(turn))
        )
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, cam_quat[k], dq)
        model.cam_quat[k] = out


__all__ = ["SceneRandomizer", "VisualRandomizationConfig", "jitter_cameras"]
