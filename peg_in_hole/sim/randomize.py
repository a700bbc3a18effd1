"""Domain randomization: per-sample looks for rendering and per-episode physics, in place.

Both randomizers edit a compiled ``mujoco.MjModel`` in place from a seeded
``numpy.random.Generator`` and put the nominal values back with ``restore()``:

- :class:`SceneRandomizer` (:class:`VisualRandomizationConfig`, in :mod:`.looks`): light,
  object colours and camera poses of a rendered sample (the auto-labelled segmentation data);
- :class:`PhysicsRandomizer` (:class:`PhysicsRandomizationConfig`): contact, masses, servos,
  clearance and the hole's position and tilt of an episode; what belongs to the sensor and the
  control loop (F/T bias and noise, latency, force fluctuation) it draws and hands back as
  :class:`SensorErrors`. Its ranges are empty by default: it then changes nothing and draws
  nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import mujoco
import numpy as np

from peg_in_hole.sim import names
from peg_in_hole.sim.looks import SceneRandomizer, VisualRandomizationConfig
from peg_in_hole.sim.scene import hole_quat


@dataclass(frozen=True)
class PhysicsRandomizationConfig:
    """Ranges of the per-episode physics and sensing, each ``(low, high)`` drawn uniformly.

    A range left at its default (the nominal value at both ends) changes nothing and draws
    nothing; any other range, even ``(v, v)``, draws one value per quantity per episode. The
    defaults are all off; :data:`DEFAULT_RANDOMIZATION` holds the ranges ``--randomize`` turns
    on (calibration errors and part tolerances of a real cell, paper §6).
    """

    friction_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the sliding friction of every peg–hole pair (``pair_friction[:, :2]``)."""
    peg_mass_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the peg body's mass and inertia (the same shape, another density)."""
    link_mass_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on each arm link's mass and inertia, one draw per link (the model's link
    inertias are a CAD estimate)."""
    contact_timeconst_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the peg–hole pairs' contact time constant (``pair_solref[:, 0]``): above 1 a
    softer contact, below 1 a stiffer one."""
    contact_dampratio_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the peg–hole pairs' contact damping ratio (``pair_solref[:, 1]``)."""
    servo_gain_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on each joint servo's position gain, one draw per joint; its damping keeps its
    ratio of critical (the velocity gain scales with the square root)."""
    hole_shift_mm: tuple[float, float] = (0.0, 0.0)
    """Error of the hole's position, along world x and along world y (one draw each), mm: the
    hole body and the block under it move; the nominal pose stays the estimate."""
    clearance_mm: tuple[float, float] = (0.0, 0.0)
    """Diametral clearance of the hole, mm, drawn per episode in place of the scene's (each
    wall piece moves along its face's normal; (0, 0): the scene's own). Part tolerances, and
    one policy for a range of fits."""
    hole_tilt_deg: tuple[float, float] = (0.0, 0.0)
    """Tilt of the hole's axis about world x and about world y (one draw each), degrees, about
    the mouth's centre: a small range is the angular calibration error, ``--tilt-range 10``
    the paper's random hole pose (Table 9). The nominal pose stays the estimate."""
    ft_force_bias_n: tuple[float, float] = (0.0, 0.0)
    """Constant bias of each F/T force axis, N (added by the sensor model)."""
    ft_torque_bias_nm: tuple[float, float] = (0.0, 0.0)
    """Constant bias of each F/T torque axis, N·m (added by the sensor model)."""
    ft_force_noise_n: tuple[float, float] = (0.0, 0.0)
    """Standard deviation of the Gaussian noise on each F/T force axis, N (one draw for the
    three axes); replaces the sensor config's own."""
    ft_torque_noise_nm: tuple[float, float] = (0.0, 0.0)
    """Standard deviation of the Gaussian noise on each F/T torque axis, N·m (one draw)."""
    ft_noise_scale: tuple[float, float] = (1.0, 1.0)
    """Factor on the F/T sensor's noise standard deviation (after the two above)."""
    latency_ticks: tuple[int, int] = (0, 0)
    """Control latency, whole control ticks (both ends included): an action reaches the arm
    this many ticks after the policy sent it, and the previous action runs meanwhile."""
    force_fluctuation_n: tuple[float, float] = (0.0, 0.0)
    """Standard deviation of a random force on the peg, redrawn every policy step on each
    world axis, N (one draw of the deviation per episode): part tolerances and burrs."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first range out of order or out of range."""
        for f in fields(self):
            lo, hi = getattr(self, f.name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(
                    f"randomize.{f.name} must be finite with low <= high, got {(lo, hi)!r}"
                )
            if f.name.endswith("_scale") and lo <= 0:
                raise ValueError(f"randomize.{f.name} must be > 0, got {(lo, hi)!r}")
            if f.name in _NON_NEGATIVE and lo < 0:
                raise ValueError(f"randomize.{f.name} must be >= 0, got {(lo, hi)!r}")
        lo, hi = self.latency_ticks
        if not (isinstance(lo, int) and isinstance(hi, int)):
            raise ValueError(f"randomize.latency_ticks must be whole ticks, got {(lo, hi)!r}")
        if self.clearance_mm != (0.0, 0.0) and self.clearance_mm[0] <= 0:
            raise ValueError(
                f"randomize.clearance_mm must be > 0 (or (0, 0): the scene's), got {self.clearance_mm!r}"
            )
        if abs(self.hole_tilt_deg[0]) > 45 or abs(self.hole_tilt_deg[1]) > 45:
            raise ValueError(
                f"randomize.hole_tilt_deg must lie within [-45, 45], got {self.hole_tilt_deg!r}"
            )

    def active(self) -> tuple[str, ...]:
        """The fields that differ from their defaults (the ones :class:`PhysicsRandomizer`
        draws), in field order."""
        nominal = PhysicsRandomizationConfig()
        return tuple(
            f.name for f in fields(self) if getattr(self, f.name) != getattr(nominal, f.name)
        )


_NON_NEGATIVE = frozenset(
    {"ft_force_noise_n", "ft_torque_noise_nm", "latency_ticks", "force_fluctuation_n"}
)

DEFAULT_RANDOMIZATION = PhysicsRandomizationConfig(
    friction_scale=(0.7, 1.3),
    peg_mass_scale=(0.8, 1.2),
    link_mass_scale=(0.9, 1.1),
    contact_timeconst_scale=(0.8, 1.25),
    contact_dampratio_scale=(0.8, 1.2),
    servo_gain_scale=(0.9, 1.1),
    hole_shift_mm=(-0.3, 0.3),
    hole_tilt_deg=(-0.5, 0.5),
    ft_force_bias_n=(-0.5, 0.5),
    ft_torque_bias_nm=(-0.02, 0.02),
    ft_force_noise_n=(0.0, 0.3),
    ft_torque_noise_nm=(0.0, 0.01),
    latency_ticks=(0, 2),
    force_fluctuation_n=(0.0, 0.5),
)
"""What ``--randomize`` turns on. Friction ±30% (machined aluminium's static-kinetic spread);
peg mass ±20%, link inertias ±10%, servo gains ±10%; contact stiffness and damping within
a factor 1.25; the hole's position known to ±0.3 mm and its axis to ±0.5° (a touched-off fixture);
an F/T sensor with ±0.5 N / ±0.02 N·m of bias left after zeroing and up to 0.3 N / 0.01 N·m of
noise (a 6-axis strain-gauge sensor's datasheet figures); 0–2 ticks (0–10 ms) of control
latency; up to 0.5 N of random force on the peg per step."""


def randomize_keys(config: PhysicsRandomizationConfig = DEFAULT_RANDOMIZATION) -> dict[str, Any]:
    """The env config keys (``randomize.NAME``) that turn on ``config``'s active ranges."""
    return {f"randomize.{name}": getattr(config, name) for name in config.active()}


@dataclass(frozen=True)
class SensorErrors:
    """What a physics sample asks of the sensor model and the control loop (not the model)."""

    bias: tuple[float, ...] | None = None
    """F/T bias (6,), N and N·m, or None to keep the sensor config's."""
    noise_std: tuple[float, ...] | None = None
    """F/T noise standard deviation (6,), or None to keep the sensor config's."""
    noise_scale: float = 1.0
    """Factor on the noise standard deviation (after ``noise_std``)."""
    latency_ticks: int = 0
    """Control latency, ticks."""
    force_fluctuation_n: float = 0.0
    """Standard deviation of the random force on the peg per policy step, N."""


class PhysicsRandomizer:
    """Per-episode physics for a scene model, edited in place; ``restore()`` puts back nominal.

    The solver's constant scalings (``body_invweight0`` and the like, from ``mj_setConst``)
    keep their nominal values, as in MuJoCo Playground's randomizers. What belongs to the sensor
    model and the control loop (bias, noise, latency, force fluctuation) is drawn here and
    handed back as :class:`SensorErrors` for the env to apply.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        config: PhysicsRandomizationConfig,
        clearance_mm: float | None = None,
    ) -> None:
        """``clearance_mm``: the clearance the model was built with (needed when the config
        draws one)."""
        config.validate()
        if "clearance_mm" in config.active() and clearance_mm is None:
            raise ValueError("a clearance range needs the model's own clearance_mm")
        self.model, self.config = model, config
        self._built_clearance_mm = clearance_mm
        self._walls, self._normals = _wall_pieces(model)
        self._peg = model.body(names.PEG_BODY).id
        self._hole = model.body(names.HOLE_BODY).id
        self._base = model.geom(names.HOLE_BASE_GEOM).id
        self._links = [model.body(b).id for b in names.LINK_BODIES]
        self._servos = [model.actuator(j).id for j in names.JOINTS]
        self._saved = {
            "pair_friction": model.pair_friction.copy(),
            "pair_solref": model.pair_solref.copy(),
            "body_mass": model.body_mass.copy(),
            "body_inertia": model.body_inertia.copy(),
            "body_pos": model.body_pos.copy(),
            "body_quat": model.body_quat.copy(),
            "geom_pos": model.geom_pos.copy(),
            "actuator_gainprm": model.actuator_gainprm.copy(),
            "actuator_biasprm": model.actuator_biasprm.copy(),
        }
        self.errors = SensorErrors()
        """The last sample's sensor and loop errors."""

    def restore(self) -> None:
        """The nominal physics."""
        m, s = self.model, self._saved
        for name, value in s.items():
            getattr(m, name)[:] = value
        self.errors = SensorErrors()

    def sample(self, rng: np.random.Generator) -> dict[str, float]:
        """Restore, then draw and apply one episode's values; returns them by name (the
        sensor's and the loop's share is in :attr:`errors`)."""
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
        if "link_mass_scale" in active:
            for name, b in zip(names.LINK_BODIES, self._links, strict=True):
                k = float(rng.uniform(*c.link_mass_scale))
                out[f"link_mass_scale_{name}"] = k
                m.body_mass[b] = s["body_mass"][b] * k
                m.body_inertia[b] = s["body_inertia"][b] * k
        if "contact_timeconst_scale" in active:
            out["contact_timeconst_scale"] = float(rng.uniform(*c.contact_timeconst_scale))
            m.pair_solref[:, 0] = s["pair_solref"][:, 0] * out["contact_timeconst_scale"]
        if "contact_dampratio_scale" in active:
            out["contact_dampratio_scale"] = float(rng.uniform(*c.contact_dampratio_scale))
            m.pair_solref[:, 1] = s["pair_solref"][:, 1] * out["contact_dampratio_scale"]
        if "servo_gain_scale" in active:
            for joint, a in zip(names.JOINTS, self._servos, strict=True):
                k = float(rng.uniform(*c.servo_gain_scale))
                out[f"servo_gain_scale_{joint}"] = k
                m.actuator_gainprm[a, 0] = s["actuator_gainprm"][a, 0] * k
                m.actuator_biasprm[a, 1] = s["actuator_biasprm"][a, 1] * k
                m.actuator_biasprm[a, 2] = s["actuator_biasprm"][a, 2] * math.sqrt(k)
        if "clearance_mm" in active and self._built_clearance_mm is not None:
            out["clearance_mm"] = float(rng.uniform(*c.clearance_mm))
            grow = (out["clearance_mm"] - self._built_clearance_mm) * 0.5e-3  # per face, m
            m.geom_pos[self._walls, :2] = s["geom_pos"][self._walls, :2] + grow * self._normals
        if "hole_shift_mm" in active:
            shift = rng.uniform(*c.hole_shift_mm, size=2)
            out["hole_shift_x_mm"], out["hole_shift_y_mm"] = (float(v) for v in shift)
            m.body_pos[self._hole, :2] = s["body_pos"][self._hole, :2] + shift * 1e-3
            m.geom_pos[self._base, :2] = s["geom_pos"][self._base, :2] + shift * 1e-3
        if "hole_tilt_deg" in active:
            tilt = rng.uniform(*c.hole_tilt_deg, size=2)
            out["hole_tilt_x_deg"], out["hole_tilt_y_deg"] = (float(v) for v in tilt)
            turned = np.zeros(4)
            mujoco.mju_mulQuat(
                turned, hole_quat((float(tilt[0]), float(tilt[1]))), s["body_quat"][self._hole]
            )
            m.body_quat[self._hole] = turned
        errors: dict[str, object] = {}
        bias = [0.0] * 6
        if "ft_force_bias_n" in active:
            bias[:3] = rng.uniform(*c.ft_force_bias_n, size=3).tolist()
            out.update({f"ft_force_bias_{a}_n": v for a, v in zip("xyz", bias[:3], strict=True)})
        if "ft_torque_bias_nm" in active:
            bias[3:] = rng.uniform(*c.ft_torque_bias_nm, size=3).tolist()
            out.update({f"ft_torque_bias_{a}_nm": v for a, v in zip("xyz", bias[3:], strict=True)})
        if {"ft_force_bias_n", "ft_torque_bias_nm"} & set(active):
            errors["bias"] = tuple(bias)
        std: list[float] | None = None
        if "ft_force_noise_n" in active or "ft_torque_noise_nm" in active:
            fn = float(rng.uniform(*c.ft_force_noise_n))
            tn = float(rng.uniform(*c.ft_torque_noise_nm))
            out["ft_force_noise_n"], out["ft_torque_noise_nm"] = fn, tn
            std = [fn] * 3 + [tn] * 3
        if "ft_noise_scale" in active:
            out["ft_noise_scale"] = float(rng.uniform(*c.ft_noise_scale))
            errors["noise_scale"] = out["ft_noise_scale"]
        if std is not None:
            errors["noise_std"] = tuple(std)
        if "latency_ticks" in active:
            lo, hi = c.latency_ticks
            latency = int(rng.integers(lo, hi + 1))
            errors["latency_ticks"] = latency
            out["latency_ticks"] = float(latency)
        if "force_fluctuation_n" in active:
            fluctuation = float(rng.uniform(*c.force_fluctuation_n))
            errors["force_fluctuation_n"] = fluctuation
            out["force_fluctuation_n"] = fluctuation
        self.errors = SensorErrors(**errors)  # type: ignore[arg-type]
        return out


def _wall_pieces(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """The hole's wall pieces (boxes and chamfer collars, not the bottom) and each one's
    outward face normal in the hole's plane (from its yaw), (n,) and (n, 2)."""
    hole = model.body(names.HOLE_BODY).id
    ids, normals = [], []
    for g in range(model.ngeom):
        name = model.geom(g).name
        if model.geom_bodyid[g] != hole or not name.startswith(names.HOLE_GEOM_PREFIX):
            continue
        if np.hypot(*model.geom_pos[g, :2]) < 1e-9:
            continue  # the bottom plate, under the axis
        w, _, _, z = model.geom_quat[g]
        yaw = 2.0 * math.atan2(z, w)
        ids.append(g)
        normals.append((math.cos(yaw), math.sin(yaw)))
    return np.array(ids, dtype=int), np.array(normals, dtype=float).reshape(-1, 2)


__all__ = [
    "DEFAULT_RANDOMIZATION",
    "PhysicsRandomizationConfig",
    "PhysicsRandomizer",
    "SceneRandomizer",
    "SensorErrors",
    "VisualRandomizationConfig",
    "randomize_keys",
]
