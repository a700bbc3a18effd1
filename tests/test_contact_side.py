"""The convex collision search's tolerance: contacts from the wrong side of the peg's flat end.

One tick of a tilted search (development seed 80, trial 150 of ``benchmarks/search_tilt.py``,
the tick of a 115 N spike across the axis) is replayed here with only its two geoms: the peg's
cylinder resting on a chamfer collar's top face, 0.07 µm deep. At MuJoCo's default tolerance
(1e-6 m) the search reports the contact with its normal along the hole's axis instead of against
it, so the solver pushes the peg into the face and its friction drives the peg sideways; at
Table 9's tolerance (1e-10 m) every normal points from the peg into the face.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.experiments.robustness import ACCURATE
from peg_in_hole.sim.scene import SceneConfig, build_spec

PEG_POS = (0.4480990400772995, 0.09426821265536721, 0.10451029215002805)
PEG_QUAT = (
    -0.06930753628279802,
    0.9974795889554955,
    -2.8828071171271858e-05,
    -0.015196519355652829,
)
COLLAR_POS = (0.4498734740338751, 0.07456987266489842, 0.07593365114847692)
COLLAR_QUAT = (0.7162963766845634, 0.04817344582164248, -0.6943552100845153, -0.04969569493149282)
COLLAR_VERTICES = (
    (-0.0004884098307229578, 0.015248870477080345, 0.016775649040937424),
    (-0.0005056545487605035, -0.014751124195754528, 0.016775649040937424),
    (0.000494345382321626, -0.014751698821783066, 0.016775649040937424),
    (0.0005110151832923293, 0.014248295687139034, 0.016775649040937424),
    (-0.0004884098307229578, 0.015248870477080345, -0.016775649040937424),
    (-0.0005056545487605035, -0.014751124195754528, -0.016775649040937424),
    (0.000494345382321626, -0.014751698821783066, -0.016775649040937424),
    (0.0005110151832923293, 0.014248295687139034, -0.016775649040937424),
)
"""The collar's vertices in its principal frame (as the compiled scene holds them), m."""
HOLE_AXIS = (-0.0303, 0.1383, 0.9899)
"""The tilted hole's axis in that tick (the collar's top face normal), world."""


def _normals(tolerance: float, shift_m: float = 0.0) -> np.ndarray:
    """Contact normals (peg → collar) of the replayed pair, one row per contact."""

    def words(values: tuple[float, ...]) -> str:
        return " ".join(repr(float(v)) for v in values)

    peg = tuple(p + shift_m * a for p, a in zip(PEG_POS, HOLE_AXIS, strict=True))
    xml = f"""
    <mujoco>
      <option ccd_tolerance="{tolerance!r}"/>
      <asset><mesh name="collar" vertex="{words(tuple(np.ravel(COLLAR_VERTICES)))}"/></asset>
      <worldbody>
        <body pos="{words(peg)}" quat="{words(PEG_QUAT)}">
          <freejoint/>
          <geom name="peg" type="cylinder" size="0.01 0.025" contype="0" conaffinity="0"/>
        </body>
        <geom name="collar" type="mesh" mesh="collar" pos="{words(COLLAR_POS)}"
              quat="{words(COLLAR_QUAT)}" contype="0" conaffinity="0"/>
      </worldbody>
      <contact><pair geom1="peg" geom2="collar" condim="3"/></contact>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return np.array([data.contact[k].frame[:3] for k in range(data.ncon)]).reshape(-1, 3)


def test_default_tolerance_puts_the_contact_on_the_wrong_side() -> None:
    normals = _normals(1e-6)
    assert len(normals) >= 1
    assert (normals @ HOLE_AXIS).max() > 0.9, "MuJoCo's default no longer gives the wrong side"


@pytest.mark.parametrize("shift_um", [0.0, 0.1, -0.1])
def test_table9_tolerance_keeps_every_contact_on_the_face(shift_um: float) -> None:
    normals = _normals(ACCURATE["scene.contact.ccd_tolerance"], shift_um * 1e-6)
    assert len(normals) >= 1
    assert (normals @ HOLE_AXIS).max() < -0.9  # every normal from the peg into the face


def test_scene_carries_the_tolerance_and_names_a_bad_one() -> None:
    assert build_spec().compile().opt.ccd_tolerance == 1e-10  # robust's, the default
    paper = paper_config("insertion").scene  # MuJoCo's default
    assert build_spec(paper).compile().opt.ccd_tolerance == 1e-6
    cfg = override(SceneConfig(), {"contact.ccd_tolerance": 1e-10})
    assert build_spec(cfg).compile().opt.ccd_tolerance == 1e-10
    with pytest.raises(ValueError, match=r"contact\.ccd_tolerance must be a finite number > 0"):
        build_spec(override(SceneConfig(), {"contact.ccd_tolerance": 0.0}))
