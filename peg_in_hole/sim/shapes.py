"""Peg outlines and the convex pieces of the hole around them.

All lengths in metres. The hole's frame has its origin at the mouth centre and z out of the
hole; the hole runs from z = 0 down to z = −depth. The hole's outline is the peg's outline grown
by half the diametral clearance; every edge of it carries one box (the wall) and, with a chamfer,
one convex collar whose inner face slopes at 45° from the outline at z = −chamfer to the outline
grown by the chamfer at z = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SHAPES = ("cylinder", "square", "triangle")
"""Valid peg shapes."""


def outline(
    shape: str, size: float, grow: float = 0.0, sides: int = 8
) -> list[tuple[float, float]]:
    """Counter-clockwise vertices of a shape's cross-section grown outward by ``grow``.

    ``size`` is the diameter (cylinder) or the side length (square, triangle). The cylinder's
    outline is the regular ``sides``-gon whose faces touch the grown circle, so the clearance
    to every face is exactly ``grow``. Outlines are symmetric about the x axis.
    """
    if shape == "cylinder":
        apothem, n = size / 2 + grow, sides
    elif shape == "square":
        apothem, n = size / 2 + grow, 4
    elif shape == "triangle":
        apothem, n = size / (2 * math.sqrt(3)) + grow, 3
    else:
        raise ValueError(f"shape must be one of {SHAPES}, got {shape!r}")
    radius = apothem / math.cos(math.pi / n)
    # Cylinder and square: a face centred on +x; triangle: a vertex on +x.
    start = 0.0 if shape == "triangle" else math.pi / n
    return [
        (
            radius * math.cos(start + 2 * math.pi * k / n),
            radius * math.sin(start + 2 * math.pi * k / n),
        )
        for k in range(n)
    ]


@dataclass(frozen=True)
class Piece:
    """One convex collision piece of the hole, in the hole's frame."""

    kind: str
    """"box" or "mesh"."""
    pos: tuple[float, float, float]
    """Centre (box) or frame origin (mesh), m."""
    yaw: float
    """Rotation about the hole's z axis, rad."""
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Box half-sizes along (outward normal, edge, z), m."""
    vertices: tuple[tuple[float, float, float], ...] = ()
    """Mesh vertices in the piece frame (x outward normal, y along the edge, z up), m."""


def hole_pieces(
    polygon: list[tuple[float, float]], depth: float, wall: float, chamfer: float
) -> list[Piece]:
    """The walls (and chamfer collars) around ``polygon``, ``wall`` thick, ``depth`` deep."""
    pieces: list[Piece] = []
    n = len(polygon)
    ext = wall * math.tan(math.pi / n)  # extension past each vertex that closes the outer corners
    for k in range(n):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % n]
        length = math.hypot(x1 - x0, y1 - y0)
        yaw = math.atan2(y1 - y0, x1 - x0) - math.pi / 2  # outward normal of a CCW edge
        nx, ny = math.cos(yaw), math.sin(yaw)
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        half_len = length / 2 + ext
        wall_top = -chamfer
        wall_h = depth - chamfer
        pieces.append(
            Piece(
                "box",
                (mx + nx * wall / 2, my + ny * wall / 2, wall_top - wall_h / 2),
                yaw,
                size=(wall / 2, half_len, wall_h / 2),
            )
        )
        if chamfer > 0:
            # Collar cross-section (outward distance, z): (0, −c), (wall, −c), (wall, 0), (c, 0),
            # extruded along the edge. A piece never reaches inside the hole's outline, so the
            # overlap of neighbouring collars past a vertex only closes the corner.
            verts = []
            for s in (-1.0, 1.0):
                verts += [
                    (0.0, s * half_len, -chamfer),
                    (wall, s * half_len, -chamfer),
                    (wall, s * half_len, 0.0),
                    (chamfer, s * half_len, 0.0),
                ]
            pieces.append(Piece("mesh", (mx, my, 0.0), yaw, vertices=tuple(verts)))
    return pieces


def peg_prism_vertices(
    shape: str, size: float, length: float
) -> tuple[tuple[float, float, float], ...]:
    """Vertices of a prism peg from z = 0 (flange side) to z = ``length`` (tip)."""
    pts = outline(shape, size)
    return tuple((x, y, z) for z in (0.0, length) for x, y in pts)
