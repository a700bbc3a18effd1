"""Names of the model's joints, bodies, sites, sensors and geoms: the one place they are spelled."""

from __future__ import annotations

JOINTS = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)
"""The UR5e's six revolute joints, base to wrist; each has a position actuator of the same name."""

LINK_BODIES = tuple(f"{j}_link" for j in JOINTS)
"""The moving link bodies; link i turns about joint i."""

FLANGE_SITE = "flange"
"""Tool flange of the arm (DH frame 6)."""
FT_SITE = "ft_sensor"
"""Force/torque sensor frame, between the flange and the peg."""
PEG_BODY = "peg"
"""The peg's body; the sensor measures the wrench the flange passes to it."""
PEG_TIP_SITE = "peg_tip"
"""Centre of the peg's end face, the point the controller steers (TCP)."""
HOLE_BODY = "hole"
"""The hole block's body; its pose is the hole's pose."""
HOLE_MOUTH_SITE = "hole_mouth"
"""Centre of the hole's opening in the top face, axis along the hole."""
HOLE_BOTTOM_SITE = "hole_bottom"
"""Centre of the hole's bottom face."""
HOLE_BASE_GEOM = "hole_block_base"
"""The block under the hole body, from the table up to the hole's bottom (visual only)."""
FORCE_SENSOR = "ft_force"
"""MuJoCo force sensor at :data:`FT_SITE`, N, sensor frame."""
TORQUE_SENSOR = "ft_torque"
"""MuJoCo torque sensor at :data:`FT_SITE`, N·m, sensor frame."""
TOOL_FLOAT_JOINT = "tool_float"
"""Optional passive slide joint along the tool axis between the sensor and the peg."""
PEG_GEOM_PREFIX = "peg_col"
"""Prefix of the peg's collision geoms."""
HOLE_GEOM_PREFIX = "hole_col"
"""Prefix of the hole's collision pieces."""
CAMERAS = ("front", "side")
"""The two cameras, 90° apart in the xoy plane, looking at the hole mouth."""
