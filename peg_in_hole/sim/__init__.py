"""Physical interaction layer: the MJCF scene (UR5e, F/T sensor, peg, hole) built from configs."""

from peg_in_hole.sim.materials import MATERIALS, Material, material
from peg_in_hole.sim.scene import (
    CameraConfig,
    ContactConfig,
    HoleConfig,
    PegConfig,
    RobotConfig,
    SceneConfig,
    build_mjcf,
    build_model,
)
from peg_in_hole.sim.shapes import SHAPES

__all__ = [
    "MATERIALS",
    "SHAPES",
    "CameraConfig",
    "ContactConfig",
    "HoleConfig",
    "Material",
    "PegConfig",
    "RobotConfig",
    "SceneConfig",
    "build_mjcf",
    "build_model",
    "material",
]
