"""Peg shapes (one registry), the convex pieces of the hole around them, and the plane geometry
of convex outlines (separation, containment) that puts a touch-off's footprint on the face.

All lengths in metres. The hole's frame has its origin at the mouth centre and z out of the
hole; the hole runs from z = 0 down to z = −depth. The hole's outline is the peg's outline grown
by half the diametral clearance; every edge of it carries one box (the wall) and, with a chamfer,
one convex collar whose inner face slopes at 45° from the outline at z = −chamfer to the outline
grown by the chamfer at z = 0.

A peg's body frame has its origin on the flange face and z along the peg to the tip.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.sim.rounding import written_all

_ROUND_TANGENT = math.tan(math.pi / 8)
"""A round between the 45° chamfer and the top face meets each of them this many radii from
the edge."""
ROUND_FACETS = 6
"""Flat facets of a rounded edge (7.5° each)."""

Polygon = NDArray[np.float64]
"""A polygon's vertices (n, 2), counter-clockwise, or points or vectors of the plane."""

PegGeom = Callable[["Shape", mujoco.MjSpec, mujoco.MjsBody, float, float], mujoco.MjsGeom]
"""Adds a shape's peg geom to a body: (shape, spec, body, size, length) → the geom."""


@dataclass(frozen=True)
class Shape:
    """One peg cross-section: its outline, how its peg is modelled, how it is drawn."""

    name: str
    """Registry key (``PegConfig.shape``)."""
    size_per_apothem: float
    """``size`` / the outline's apothem (centre to face): 2 for a diameter or a square's side,
    2√3 for an equilateral triangle's side."""
    sides: int | None
    """Faces of the outline; None for a round section, whose outline has as many faces as the
    caller asks for (the hole's pieces)."""
    face_on_x: bool
    """True: a face centred on +x (cylinder, square); False: a vertex on +x (triangle)."""
    peg_geom: PegGeom
    """Adds the peg's collision geom to the peg body in the spec."""

    def outline(self, size: float, grow: float = 0.0, sides: int = 8) -> list[tuple[float, float]]:
        """Counter-clockwise vertices of the cross-section grown outward by ``grow``.

        ``size`` is the diameter (round) or the side length (polygon). A round outline is the
        regular ``sides``-gon whose faces touch the grown circle, so the clearance to every
        face is exactly ``grow``. Outlines are symmetric about the x axis.
        """
        n = sides if self.sides is None else self.sides
        apothem = size / self.size_per_apothem + grow
        radius = apothem / math.cos(math.pi / n)
        start = math.pi / n if self.face_on_x else 0.0
        return [
            (
                radius * math.cos(start + 2 * math.pi * k / n),
                radius * math.sin(start + 2 * math.pi * k / n),
            )
            for k in range(n)
        ]

    def drawing(self, size: float, points: int = 64) -> list[tuple[float, float]]:
        """The true cross-section for figures, m: a round section as ``points`` points on its
        circle, a polygon as its outline (the last point does not repeat the first)."""
        if self.sides is None:
            r = size / self.size_per_apothem
            return [
                (r * math.cos(2 * math.pi * k / points), r * math.sin(2 * math.pi * k / points))
                for k in range(points)
            ]
        return self.outline(size)

    def add_peg(
        self, spec: mujoco.MjSpec, body: mujoco.MjsBody, size: float, length: float
    ) -> mujoco.MjsGeom:
        """Add the peg's geom (and any mesh asset it needs) to ``body``; returns the geom."""
        return self.peg_geom(self, spec, body, size, length)

    def prism_vertices(self, size: float, length: float) -> tuple[tuple[float, float, float], ...]:
        """Vertices of the prism of the outline from z = 0 (flange side) to z = ``length``."""
        pts = self.outline(size)
        return tuple((x, y, z) for z in (0.0, length) for x, y in pts)


PEG_MESH = "peg_mesh"
"""Mesh asset of a prism peg."""


def _cylinder(
    shape: Shape, spec: mujoco.MjSpec, body: mujoco.MjsBody, size: float, length: float
) -> mujoco.MjsGeom:
    return body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[size / 2, length / 2, 0.0],
        pos=[0, 0, length / 2],
    )


def _box(
    shape: Shape, spec: mujoco.MjSpec, body: mujoco.MjsBody, size: float, length: float
) -> mujoco.MjsGeom:
    return body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[size / 2, size / 2, length / 2],
        pos=[0, 0, length / 2],
    )


def _prism(
    shape: Shape, spec: mujoco.MjSpec, body: mujoco.MjsBody, size: float, length: float
) -> mujoco.MjsGeom:
    vertices = [v for xyz in shape.prism_vertices(size, length) for v in xyz]
    spec.add_mesh(name=PEG_MESH, uservert=written_all(vertices))
    return body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=PEG_MESH)


REGISTRY: dict[str, Shape] = {
    s.name: s
    for s in (
        Shape("cylinder", size_per_apothem=2.0, sides=None, face_on_x=True, peg_geom=_cylinder),
        Shape("square", size_per_apothem=2.0, sides=4, face_on_x=True, peg_geom=_box),
        Shape(
            "triangle", size_per_apothem=2 * math.sqrt(3), sides=3, face_on_x=False, peg_geom=_prism
        ),
    )
}
"""The peg shapes, by name."""

SHAPES = tuple(REGISTRY)
"""Valid peg shapes."""


def shape(name: str) -> Shape:
    """The shape ``name``; unknown names get one line listing the valid ones."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"shape must be one of {SHAPES}, got {name!r}") from None


def outline(name: str, size: float, grow: float = 0.0, sides: int = 8) -> list[tuple[float, float]]:
    """:meth:`Shape.outline` of the shape ``name``."""
    return shape(name).outline(size, grow, sides)


def peg_prism_vertices(
    name: str, size: float, length: float
) -> tuple[tuple[float, float, float], ...]:
    """:meth:`Shape.prism_vertices` of the shape ``name``."""
    return shape(name).prism_vertices(size, length)


MAX_PIECES = 64
"""Most wall pieces of a cylindrical hole (each adds collision pairs; 64 leaves corner gaps of
0.01 mm on a 20 mm peg)."""
MAX_TILT_DEG = 45.0
"""Largest tilt of the hole's axis about each world axis, degrees (``--tilt-range``'s bound)."""


@dataclass(frozen=True)
class HoleConfig:
    """The hole block fixed on the table."""

    clearance_mm: float = 1.0
    """Diametral clearance between peg and hole, mm (paper §4.2: 1 mm)."""
    depth_mm: float = 15.0
    """Depth from the mouth to the bottom face, mm (at least the success depth)."""
    chamfer_mm: float = 0.0
    """45° chamfer at the mouth, mm (0 for a sharp edge)."""
    edge_radius_mm: float = 0.0
    """Radius of the round that breaks the edge between the chamfer and the top face, mm (0: a
    sharp edge; needs a chamfer). A peg resting on a thin crescent of the face at a sharp edge
    gets its contact through the chamfer, 45° off the face's normal; a round keeps it within
    30° (docs/robust-skills.md, "The gentle press and the rim's edge")."""
    wall_mm: float = 30.0
    """Thickness of the wall pieces around the outline, mm (the top face's width)."""
    pieces: int = 8
    """Wall pieces of a cylindrical hole (faces of the polygon around the circle). Every face is
    clearance/2 from the peg; the corners leave gaps of R(1/cos(π/n) − 1): 0.87 mm for 8 pieces
    on a 20 mm peg (0.37 mm for 12, which chattered more often on the rim: see the README)."""
    position: tuple[float, float, float] = (0.45, 0.10, 0.08)
    """World position of the mouth centre, m."""
    tilt_deg: tuple[float, float] = (0.0, 0.0)
    """Tilt of the hole's axis about world x then y, degrees."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("depth_mm", "wall_mm", "clearance_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"scene.hole.{name} must be a finite number > 0, got {value!r}")
        if not (0 <= self.chamfer_mm < min(self.depth_mm, self.wall_mm)):
            raise ValueError(
                f"scene.hole.chamfer_mm must be in [0, {min(self.depth_mm, self.wall_mm):g}), "
                f"got {self.chamfer_mm!r}"
            )
        most = self.chamfer_mm * math.sqrt(2) / _ROUND_TANGENT  # the round's ends on the chamfer
        if not (math.isfinite(self.edge_radius_mm) and 0 <= self.edge_radius_mm <= most):
            raise ValueError(
                f"scene.hole.edge_radius_mm must be in [0, {most:.3g}] (the chamfer's length over "
                f"tan 22.5°; 0 without a chamfer), got {self.edge_radius_mm!r}"
            )
        if not isinstance(self.pieces, int) or not 4 <= self.pieces <= MAX_PIECES:
            raise ValueError(
                f"scene.hole.pieces must be an integer in [4, {MAX_PIECES}], got {self.pieces!r}"
            )
        if len(self.position) != 3 or not all(math.isfinite(v) for v in self.position):
            raise ValueError(
                f"scene.hole.position must be 3 finite numbers (m), got {self.position!r}"
            )
        if len(self.tilt_deg) != 2 or not all(
            math.isfinite(v) and abs(v) <= MAX_TILT_DEG for v in self.tilt_deg
        ):
            raise ValueError(
                f"scene.hole.tilt_deg must be 2 angles in [-{MAX_TILT_DEG:g}, {MAX_TILT_DEG:g}] degrees, "
                f"got {self.tilt_deg!r}"
            )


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
    polygon: list[tuple[float, float]],
    depth: float,
    wall: float,
    chamfer: float,
    edge_radius: float = 0.0,
) -> list[Piece]:
    """The walls (and chamfer collars) around ``polygon``, ``wall`` thick, ``depth`` deep; with
    ``edge_radius``, each collar's edge between the chamfer and the top face rounded."""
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
            section = [(0.0, -chamfer), (wall, -chamfer), (wall, 0.0), *_edge(chamfer, edge_radius)]
            verts = tuple((x, s * half_len, z) for s in (-1.0, 1.0) for x, z in section)
            pieces.append(Piece("mesh", (mx, my, 0.0), yaw, vertices=verts))
    return pieces


def face_start(chamfer: float, edge_radius: float = 0.0) -> float:
    """How far out from the hole's outline the flat top face begins: past the chamfer and the
    round of its edge (any length unit, the arguments'; 0 for a sharp edge)."""
    return chamfer + edge_radius * _ROUND_TANGENT


def _edge(chamfer: float, radius: float) -> list[tuple[float, float]]:
    """The collar's cross-section (outward distance, z) from the top face down onto the
    chamfer: the sharp edge (chamfer, 0), or a round of ``radius`` in ROUND_FACETS facets."""
    if radius <= 0:
        return [(chamfer, 0.0)]
    cx, cz = chamfer + radius * _ROUND_TANGENT, -radius  # the round's centre
    turns = (math.pi / 2 + math.pi / 4 * k / ROUND_FACETS for k in range(ROUND_FACETS + 1))
    return [(cx + radius * math.cos(a), cz + radius * math.sin(a)) for a in turns]


def edge_normals(polygon: Polygon) -> Polygon:
    """The outward unit normals (n, 2) of a counter-clockwise polygon's edges."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    out: Polygon = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    return out


def separation(a: Polygon, b: Polygon) -> float:
    """How far apart two convex polygons are along their best separating axis (their edges'
    normals); negative when they overlap."""
    axes = np.concatenate([edge_normals(a), edge_normals(b)])
    pa, pb = a @ axes.T, b @ axes.T
    return float(np.maximum(pb.min(0) - pa.max(0), pa.min(0) - pb.max(0)).max())


def inside(outer: Polygon, polygon: Polygon) -> float:
    """How far ``polygon`` stays inside the convex ``outer`` (negative: it pokes out)."""
    n = edge_normals(outer)
    return float(((outer * n).sum(1) - (polygon @ n.T).max(0)).min())


def clearing_distance(hole: Polygon, peg: Polygon, way: Polygon, margin: float) -> float:
    """The least distance along the unit ``way`` from the hole's centre at which the peg
    (centred there) is ``margin`` clear of the hole along one of the separating axes."""
    normals = np.concatenate([edge_normals(hole), edge_normals(peg)])
    axes = np.concatenate([normals, -normals])
    along = axes @ way
    need = margin + (hole @ axes.T).max(0) - (peg @ axes.T).min(0)
    ok = along > 1e-9
    return max(0.0, float((need[ok] / along[ok]).min()))
