"""The scene's typed configs: peg, hole (:class:`~peg_in_hole.sim.shapes.HoleConfig`), servos,
contact model, cameras, tool; :meth:`SceneConfig.validate` refuses a value that would make the
physics or the images meaningless, naming the key."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from peg_in_hole.sim.materials import MATERIALS
from peg_in_hole.sim.shapes import SHAPES, HoleConfig

MAX_ITERATIONS = 1000
"""Most constraint solver iterations (the default 50 converges; more only costs time)."""
MAX_TIMESTEP_S = 0.01
"""Longest physics time step, s (the control tick is 5 ms; the arm's servos go unstable well
before 10 ms)."""
MIN_PIXELS, MAX_PIXELS = 8, 4096
"""Bounds of a camera image's width and height, pixels (the offscreen buffer matches it)."""


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class PegConfig:
    """The peg held by the robot."""

    shape: str = "cylinder"
    """Cross-section, a key of :data:`peg_in_hole.sim.shapes.REGISTRY`: "cylinder", "square" or
    "triangle"."""
    size_mm: float = 20.0
    """Diameter (cylinder) or side length (square, triangle), mm."""
    length_mm: float = 50.0
    """Length from the flange face to the tip, mm."""
    mass_kg: float = 0.25
    """Mass of the peg, kg."""


@dataclass(frozen=True)
class RobotConfig:
    """The arm's joint servos."""

    kp: tuple[float, ...] = (40000.0, 40000.0, 20000.0, 4000.0, 4000.0, 2000.0)
    """Position gains of the joint servos, N·m/rad."""
    damping_ratio: float = 1.0
    """Servo damping as a ratio of critical damping at the joint's armature."""
    armature: tuple[float, ...] = (2.0, 2.0, 1.0, 0.2, 0.2, 0.1)
    """Reflected rotor inertia of each joint, kg·m²."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("kp", "armature"):
            values = getattr(self, name)
            if len(values) != 6 or not all(math.isfinite(v) and v > 0 for v in values):
                raise ValueError(
                    f"scene.robot.{name} must be 6 finite numbers > 0 (one per joint), "
                    f"got {values!r}"
                )
        if not (math.isfinite(self.damping_ratio) and 0 < self.damping_ratio <= 10):
            raise ValueError(
                "scene.robot.damping_ratio must be a number in (0, 10] (1: critical damping), "
                f"got {self.damping_ratio!r}"
            )


@dataclass(frozen=True)
class ContactConfig:
    """Physics and contact model settings; see benchmarks/sim_throughput.py for their cost."""

    timestep_s: float = 0.001
    """Physics time step, s."""
    material: str = "aluminium_6061"
    """Material preset of the peg–hole pair (see :data:`peg_in_hole.sim.materials.MATERIALS`)."""
    cone: str = "elliptic"
    """Friction cone: "pyramidal" or "elliptic"."""
    multiccd: bool = True
    """Several contacts per convex pair (keeps flat faces from rocking on one point)."""
    iterations: int = 50
    """Constraint solver iterations."""
    ccd_tolerance: float = 1e-10
    """Tolerance of the convex collision search (GJK/EPA), m; 1e-6 is MuJoCo's default and the
    paper system's (it gives contacts from the wrong side of the peg's flat end)."""


@dataclass(frozen=True)
class CameraConfig:
    """The two cameras of the search stage (paper Fig. 7)."""

    distance_m: float = 0.25
    """Distance from the hole mouth, m."""
    elevation_deg: float = 35.0
    """Angle above the table plane, degrees."""
    fovy_deg: float = 30.0
    """Vertical field of view, degrees."""
    width: int = 128
    """Image width, pixels (the offscreen buffer matches it)."""
    height: int = 128
    """Image height, pixels."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("width", "height"):
            value = getattr(self, name)
            if not _is_int(value) or not MIN_PIXELS <= value <= MAX_PIXELS:
                raise ValueError(
                    f"scene.camera.{name} must be an integer in [{MIN_PIXELS}, {MAX_PIXELS}] "
                    f"pixels, got {value!r}"
                )
        for name, low, high, unit in (
            ("distance_m", 0, 5, "m"),
            ("elevation_deg", 0, 90, "degrees"),
            ("fovy_deg", 0, 180, "degrees"),
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and low < value < high):
                raise ValueError(
                    f"scene.camera.{name} must be in ({low}, {high}) {unit}, got {value!r}"
                )


@dataclass(frozen=True)
class ToolConfig:
    """The tool's vertical float: a passive spring between the F/T sensor and the peg.

    MuJoCo's convex contact model separates sliding surfaces at a rate of μ × the sliding
    speed; a peg held rigidly by a stiff position-servoed arm cannot follow that and the face
    contact chatters (peaks of 77–244 N at 25 N desired, benchmarks/search_contact.py). A
    float lets the peg ride it out, as the float unit of a real search tool does. The sensor
    measures the spring's force.
    """

    stiffness_n_per_m: float = 0.0
    """Spring rate along the tool axis, N/m (20 000: 25 N compresses it 1.25 mm); 0: a rigid
    tool (no float joint)."""
    damping_ratio: float = 1.0
    """Damping as a ratio of critical at the peg's mass."""


@dataclass(frozen=True)
class SceneConfig:
    """Everything the MJCF is built from."""

    peg: PegConfig = field(default_factory=PegConfig)
    """The peg."""
    hole: HoleConfig = field(default_factory=HoleConfig)
    """The hole."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    """The arm's servos."""
    contact: ContactConfig = field(default_factory=ContactConfig)
    """Physics and contact settings."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The cameras."""
    tool: ToolConfig = field(default_factory=ToolConfig)
    """The tool between the F/T sensor and the peg (rigid by default)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        p, h, c, t = self.peg, self.hole, self.contact, self.tool
        h.validate()
        if p.shape not in SHAPES:
            raise ValueError(f"scene.peg.shape must be one of {SHAPES}, got {p.shape!r}")
        for name, value in (
            ("scene.peg.size_mm", p.size_mm),
            ("scene.peg.length_mm", p.length_mm),
            ("scene.peg.mass_kg", p.mass_kg),
            ("scene.contact.timestep_s", c.timestep_s),
            ("scene.contact.ccd_tolerance", c.ccd_tolerance),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if c.material not in MATERIALS:
            raise ValueError(
                f"scene.contact.material must be one of {tuple(MATERIALS)}, got {c.material!r}"
            )
        if c.cone not in ("pyramidal", "elliptic"):
            raise ValueError(
                f"scene.contact.cone must be one of ('pyramidal', 'elliptic'), got {c.cone!r}"
            )
        if c.timestep_s > MAX_TIMESTEP_S:
            raise ValueError(
                f"scene.contact.timestep_s must be in (0, {MAX_TIMESTEP_S:g}] s, got {c.timestep_s!r}"
            )
        if not _is_int(c.iterations) or not 1 <= c.iterations <= MAX_ITERATIONS:
            raise ValueError(
                f"scene.contact.iterations must be an integer in [1, {MAX_ITERATIONS}], "
                f"got {c.iterations!r}"
            )
        self.robot.validate()
        self.camera.validate()
        if p.length_mm <= h.depth_mm * 0.5:
            raise ValueError("scene.peg.length_mm must exceed half the hole depth")
        if not (math.isfinite(t.stiffness_n_per_m) and t.stiffness_n_per_m >= 0):
            raise ValueError(
                "scene.tool.stiffness_n_per_m must be a finite number >= 0 (0: a rigid tool), "
                f"got {t.stiffness_n_per_m!r}"
            )
        if not (math.isfinite(t.damping_ratio) and t.damping_ratio >= 0):
            raise ValueError(
                f"scene.tool.damping_ratio must be a finite number >= 0, got {t.damping_ratio!r}"
            )
