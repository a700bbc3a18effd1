"""Physical interaction layer: the scene (UR5e, F/T sensor, tool, peg, hole) built as an MjSpec
from configs, the peg shapes, the domain randomizers."""

from peg_in_hole.sim.materials import MATERIALS, Material, material
from peg_in_hole.sim.randomize import (
    PhysicsRandomizationConfig,
    PhysicsRandomizer,
    SceneRandomizer,
    VisualRandomizationConfig,
)
from peg_in_hole.sim.scene import (
    CameraConfig,
    ContactConfig,
    PegConfig,
    RobotConfig,
    SceneConfig,
    ToolConfig,
    build_mjcf,
    build_model,
    build_spec,
)
from peg_in_hole.sim.shapes import SHAPES, HoleConfig, Shape, shape

__all__ = [
    "MATERIALS",
    "SHAPES",
    "CameraConfig",
    "ContactConfig",
    "HoleConfig",
    "Material",
    "PegConfig",
    "PhysicsRandomizationConfig",
    "PhysicsRandomizer",
    "RobotConfig",
    "SceneConfig",
    "SceneRandomizer",
    "Shape",
    "ToolConfig",
    "VisualRandomizationConfig",
    "build_mjcf",
    "build_model",
    "build_spec",
    "material",
    "shape",
]
