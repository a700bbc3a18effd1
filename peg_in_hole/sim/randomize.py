"""Domain randomization: per-sample looks for rendering and per-episode physics, in place.

Both randomizers edit a compiled ``mujoco.MjModel`` in place from a seeded
``numpy.random.Generator`` and put the nominal values back with ``restore()``:

- :class:`SceneRandomizer` (:class:`VisualRandomizationConfig`): light, object colours and
  camera poses of a rendered sample (the auto-labelled segmentation data);
- :class:`PhysicsRandomizer` (:class:`PhysicsRandomizationConfig`): pair friction, peg mass,
  hole pose error and the F/T sensor's bias and noise of an episode. Its ranges are empty by
  default: it then changes nothing and draws nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from peg_in_hole.sim import names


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
        m.cam_pos[:] = s["cam_pos"] + rng.normal(0, c.camera_shift_mm * 1e-3, s["cam_pos"].shape)
        for k in range(m.ncam):
            turn = rng.normal(0, math.radians(c.camera_turn_deg), 3)
            dq = np.zeros(4)
            mujoco.mju_axisAngle2Quat(
                dq, turn / (np.linalg.norm(turn) + 1e-12), float(np.linalg.norm(turn))
            )
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, s["cam_quat"][k], dq)
            m.cam_quat[k] = out


@dataclass(frozen=True)
class PhysicsRandomizationConfig:
    """Ranges of the per-episode physics, each ``(low, high)`` drawn uniformly.

    A range left at its default (the nominal value at both ends) changes nothing and draws
    nothing; any other range, even ``(v, v)``, draws one value per quantity per episode.
    """

    friction_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the sliding friction of every peg–hole pair (``pair_friction[:, :2]``)."""
    peg_mass_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the peg body's mass and inertia (the same shape, another density)."""
    hole_shift_mm: tuple[float, float] = (0.0, 0.0)
    """Error of the hole's position, along world x and along world y (one draw each), mm: the
    hole body and the block under it move; the nominal pose stays the estimate."""
    ft_force_bias_n: tuple[float, float] = (0.0, 0.0)
    """Constant bias of each F/T force axis, N (sampled, not applied to the model: the sensor
    model adds it)."""
    ft_torque_bias_nm: tuple[float, float] = (0.0, 0.0)
    """Constant bias of each F/T torque axis, N·m (sampled, not applied to the model)."""
    ft_noise_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the F/T sensor's noise standard deviation (sampled, not applied to the
    model)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first range out of order or out of range."""
        for f in fields(self):
            lo, hi = getattr(self, f.name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(
                    f"physics.{f.name} must be finite with low <= high, got {(lo, hi)!r}"
                )
            if f.name.endswith("_scale") and lo <= 0:
                raise ValueError(f"physics.{f.name} must be > 0, got {(lo, hi)!r}")

    def active(self) -> tuple[str, ...]:
        """The fields that differ from their defaults (the ones :class:`PhysicsRandomizer`
        draws), in field order."""
        nominal = PhysicsRandomizationConfig()
        return tuple(
            f.name for f in fields(self) if getattr(self, f.name) != getattr(nominal, f.name)
        )


class PhysicsRandomizer:
    """Per-episode physics for a scene model, edited in place; ``restore()`` puts back nominal.

    The solver's constant scalings (``body_invweight0`` and the like, from ``mj_setConst``)
    keep their nominal values, as in MuJoCo Playground's randomizers.
    """

    def __init__(self, model: mujoco.MjModel, config: PhysicsRandomizationConfig) -> None:
        config.validate()
        self.model, self.config = model, config
        self._peg = model.body(names.PEG_BODY).id
        self._hole = model.body(names.HOLE_BODY).id
        self._base = model.geom(names.HOLE_BASE_GEOM).id
        self._saved = {
            "pair_friction": model.pair_friction.copy(),
            "body_mass": model.body_mass.copy(),
            "body_inertia": model.body_inertia.copy(),
            "body_pos": model.body_pos.copy(),
            "geom_pos": model.geom_pos.copy(),
        }

    def restore(self) -> None:
        """The nominal physics."""
        m, s = self.model, self._saved
        m.pair_friction[:] = s["pair_friction"]
        m.body_mass[:] = s["body_mass"]
        m.body_inertia[:] = s["body_inertia"]
        m.body_pos[:] = s["body_pos"]
        m.geom_pos[:] = s["geom_pos"]

    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """Restore, then draw and apply one episode's values; returns them by name."""
        self.restore()
        m, c, s = self.model, self.config, self._saved
        out: dict[str, float] = {}
        active = c.active()
        if "friction_scale" in active:
            out["friction_scale"] = float(rng.uniform(*c.friction_scale))
            m.pair_friction[:, :2] = s["pair_friction"][:, :2] * out["friction_scale"]
        if "peg_mass_scale" in active:
            out["peg_mass_scale"] = float(rng.uniform(*c.peg_mass_scale))
            m.body_mass[self._peg] = s["body_mass"][self._peg] * out["peg_mass_scale"]
            m.body_inertia[self._peg] = s["body_inertia"][self._peg] * out["peg_mass_scale"]
        if "hole_shift_mm" in active:
            shift = rng.uniform(*c.hole_shift_mm, size=2)
            out["hole_shift_x_mm"], out["hole_shift_y_mm"] = (float(v) for v in shift)
            m.body_pos[self._hole, :2] = s["body_pos"][self._hole, :2] + shift * 1e-3
            m.geom_pos[self._base, :2] = s["geom_pos"][self._base, :2] + shift * 1e-3
        if "ft_force_bias_n" in active:
            bias = rng.uniform(*c.ft_force_bias_n, size=3)
            out.update({f"ft_force_bias_{a}_n": float(v) for a, v in zip("xyz", bias, strict=True)})
        if "ft_torque_bias_nm" in active:
            bias = rng.uniform(*c.ft_torque_bias_nm, size=3)
            out.update(
                {f"ft_torque_bias_{a}_nm": float(v) for a, v in zip("xyz", bias, strict=True)}
            )
        if "ft_noise_scale" in active:
            out["ft_noise_scale"] = float(rng.uniform(*c.ft_noise_scale))
        return out
