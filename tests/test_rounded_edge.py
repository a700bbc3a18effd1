"""The round that breaks the edge between the mouth's chamfer and the top face.

A peg standing nearly over the mouth rests on a thin crescent of the top face. With a sharp
edge, MuJoCo resolves that penetration through the chamfer (the least way out of a convex
piece), so the contact's normal stands 45° off the face's and throws the peg sideways: the
tilted search's largest peaks (docs/robust-skills.md, "The gentle press and the rim's edge").
A round of ``hole.edge_radius_mm`` keeps those contacts within a few degrees to a few tens of
degrees of the face's normal.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.sim import names
from peg_in_hole.sim.scene import SceneConfig, build_model
from peg_in_hole.sim.shapes import ROUND_FACETS, Piece, hole_pieces, shape

CHAMFER, WALL, RADIUS = 1e-3, 30e-3, 0.8e-3
"""The search scene's chamfer and wall, and the round of Table 9's gentle row, m."""


def _collar(edge_radius: float) -> Piece:
    polygon = shape("cylinder").outline(20e-3, grow=0.5e-3, sides=8)
    return next(
        p for p in hole_pieces(polygon, 15e-3, WALL, CHAMFER, edge_radius) if p.kind == "mesh"
    )


def _tilts_deg(piece: Piece, crescent_m: float, depth_m: float) -> np.ndarray:
    """Angles between the face's normal and each contact's, for a peg of 20 mm whose flat end
    stands ``depth_m`` into the face and reaches ``crescent_m`` past the sharp edge (the piece's
    frame: x out of the hole, z up)."""

    def words(values: np.ndarray | tuple[float, ...]) -> str:
        return " ".join(repr(float(v)) for v in values)

    centre = (CHAMFER + crescent_m - 10e-3, 0.0, 25e-3 - depth_m)
    xml = f"""
    <mujoco>
      <option ccd_tolerance="1e-10"/>
      <asset><mesh name="collar" vertex="{words(np.ravel(piece.vertices))}"/></asset>
      <worldbody>
        <body pos="{words(centre)}"><freejoint/>
          <geom name="peg" type="cylinder" size="0.01 0.025" contype="0" conaffinity="0"/>
        </body>
        <geom name="collar" type="mesh" mesh="collar" contype="0" conaffinity="0"/>
      </worldbody>
      <contact><pair geom1="peg" geom2="collar" condim="3"/></contact>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    normals = np.array([data.contact[k].frame[:3] for k in range(data.ncon)]).reshape(-1, 3)
    return np.degrees(np.arccos(np.clip(-normals[:, 2], -1.0, 1.0)))


def test_a_sharp_edge_gives_a_thin_crescent_the_chamfers_normal() -> None:
    tilts = _tilts_deg(_collar(0.0), 0.005e-3, 0.04e-3)
    assert len(tilts) == 1
    assert tilts[0] == pytest.approx(45.0, abs=1.0)


@pytest.mark.parametrize("crescent_mm", [0.005, 0.02, 0.1, 0.3, 0.5])
@pytest.mark.parametrize("depth_mm", [0.02, 0.04, 0.07])
def test_a_rounded_edge_keeps_the_crescents_contacts_near_the_faces_normal(
    crescent_mm: float, depth_mm: float
) -> None:
    tilts = _tilts_deg(_collar(RADIUS), crescent_mm * 1e-3, depth_mm * 1e-3)
    assert (tilts < 30.0).all(), tilts  # 45° at the sharp edge


def test_the_round_is_tangent_to_both_faces_inside_the_sharp_collar() -> None:
    sharp = {(round(x, 12), round(z, 12)) for x, _, z in _collar(0.0).vertices}
    assert sharp == {(0.0, -CHAMFER), (WALL, -CHAMFER), (WALL, 0.0), (CHAMFER, 0.0)}
    section = [(x, z) for x, y, z in _collar(RADIUS).vertices if y < 0]
    assert len(section) == 3 + ROUND_FACETS + 1
    arc = np.array(section[3:])
    tangent = RADIUS * math.tan(math.pi / 8)
    assert arc[0] == pytest.approx((CHAMFER + tangent, 0.0), abs=1e-12)  # on the top face
    x, z = arc[-1]
    assert x - z == pytest.approx(CHAMFER, abs=1e-12)  # on the chamfer's slope
    assert (arc[:, 1] <= 1e-12).all() and (arc[:, 0] - arc[:, 1] >= CHAMFER - 1e-12).all()
    steps = np.diff(arc, axis=0)
    turns = np.degrees(np.arctan2(steps[:, 1], steps[:, 0]))
    assert np.diff(turns) == pytest.approx(np.full(ROUND_FACETS - 1, 45.0 / ROUND_FACETS))


def test_the_scene_rounds_every_collar_and_names_a_bad_radius() -> None:
    cfg = override(SceneConfig(), {"hole.chamfer_mm": 1.0, "hole.edge_radius_mm": 0.8})
    model = build_model(cfg)
    collars = [
        g
        for g in range(model.ngeom)
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        and model.geom(g).name.startswith(names.HOLE_GEOM_PREFIX)
    ]
    assert len(collars) == 8
    assert all(model.mesh_vertnum[model.geom_dataid[g]] == 2 * (4 + ROUND_FACETS) for g in collars)
    for keys in (
        {"hole.chamfer_mm": 1.0, "hole.edge_radius_mm": -0.1},
        {"hole.chamfer_mm": 1.0, "hole.edge_radius_mm": 4.0},
        {"hole.edge_radius_mm": 0.5},  # no chamfer to round onto
    ):
        with pytest.raises(ValueError, match=r"hole\.edge_radius_mm must be in \[0, "):
            build_model(override(SceneConfig(), keys))
