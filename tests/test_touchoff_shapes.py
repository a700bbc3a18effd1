"""Every peg shape touches off (control/touchoff.py): where a polygon's footprint fits on the
face beside the mouth, and that its touches read a tilted face's axis without entering it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from peg_in_hole.control.touchoff import TouchOff, TouchOffConfig, probe_geometry
from peg_in_hole.envs.base import MujocoTaskEnv
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.search import SearchEnv
from peg_in_hole.sim.shapes import face_start, outline, separation

FITS = (1.0, 0.5, 0.3, 0.1)
"""The tables' clearances, mm."""
TILTED = {"randomize.hole_tilt_deg": (-10.0, 10.0), "randomize.hole_shift_mm": (-0.3, 0.3)}
"""A face tilted by up to 10° about each axis, the mouth 0.3 mm off (``--randomize
--tilt-range 10``'s geometry)."""


@pytest.mark.parametrize(
    ("shape", "expected_mm"),
    [
        # a square's side 20 mm: its footprint at 120° clears the hole's edge at 10.5 mm by 1 mm
        ("square", (10.5 + 10.0 + 1.0) / math.cos(math.radians(30))),
        # a triangle's: the peg's face towards the hole's vertex (2 × 6.27 mm out), 1 mm clear
        ("triangle", 2 * (20 / (2 * math.sqrt(3)) + 0.5) + 20 / (2 * math.sqrt(3)) + 1.0),
    ],
)
def test_a_polygon_touches_where_its_footprint_clears_the_mouth(
    shape: str, expected_mm: float
) -> None:
    radius, rise = probe_geometry(shape, 20.0, 1.0, 30.0, 0.0, (0.0, 0.0), TouchOffConfig())
    assert radius * 1e3 == pytest.approx(expected_mm, abs=1e-9)
    assert rise == 0.0  # a level face stands nowhere above its believed plane


def test_the_cylinder_touches_where_it_always_has() -> None:
    # its circumradius beyond the hole's (both 8-gons' corners), 1 mm and the shift further
    config, shift = TouchOffConfig(), math.sqrt(2) * 0.3
    hole_r, peg_r = 10.5 / math.cos(math.pi / 8), 10.0 / math.cos(math.pi / 8)
    radius, rise = probe_geometry("cylinder", 20.0, 1.0, 30.0, 0.3, (-10.0, 10.0), config, 1.0)
    assert radius * 1e3 == pytest.approx(hole_r + peg_r + 1.0 + shift, abs=1e-9)
    slope = math.hypot(math.tan(math.radians(10)), math.tan(math.radians(10)))
    assert rise * 1e3 == pytest.approx(slope * (hole_r + 2 * peg_r + 1.0 + shift), abs=1e-9)


@pytest.mark.parametrize("shape", ["cylinder", "square", "triangle"])
@pytest.mark.parametrize("fit", FITS)
@pytest.mark.parametrize("tilt", [0.5, 10.0])
def test_every_shape_fits_on_the_face_at_every_fit(shape: str, fit: float, tilt: float) -> None:
    # the search's hole (1 mm chamfer) and the insertion's (sharp), both 30 mm walls
    for chamfer, edge in ((1.0, 0.0), (0.0, 0.0), (1.0, 0.8)):
        radius, rise = probe_geometry(
            shape, 20.0, fit, 30.0, 0.3, (-tilt, tilt), TouchOffConfig(), chamfer, edge
        )
        assert 0.015 < radius < 0.03 and 0.0 < rise < 0.011


@pytest.mark.parametrize("shape", ["cylinder", "square", "triangle"])
def test_a_peg_that_cannot_fit_on_the_face_is_refused(shape: str) -> None:
    with pytest.raises(ValueError, match=f"a {shape} peg of 20.0 mm does not fit"):
        probe_geometry(shape, 20.0, 1.0, 8.0, 0.3, (-10.0, 10.0), TouchOffConfig(), 1.0)


def _touch_offs(env: MujocoTaskEnv, seeds: range) -> list[tuple[dict[str, Any], np.ndarray]]:
    """Each seed's touch-off info and touched points in its real hole frame, m (points, 3)."""
    assert env.probe is not None
    run, out = env.probe.run, []

    def keep(*args: Any) -> TouchOff:
        touch = run(*args)
        out.append(touch)
        return touch

    env.probe.run = keep  # type: ignore[method-assign, assignment]
    return [
        (env.reset(seed=seed)[1]["touch_off"], env.to_true_hole(out[-1].points)) for seed in seeds
    ]


def _assert_on_the_face(env: MujocoTaskEnv, points: np.ndarray) -> None:
    """Every touch stopped on the real face, its footprint clear of the mouth and its chamfer."""
    h, p = env.scene.hole, env.scene.peg
    grow = (h.clearance_mm * 0.5 + face_start(h.chamfer_mm, h.edge_radius_mm)) * 1e-3
    mouth = np.array(outline(p.shape, p.size_mm * 1e-3, grow))
    foot = np.array(outline(p.shape, p.size_mm * 1e-3))
    for point in points:
        assert point[2] > 0.0  # the tip's centre above the face, not down in the mouth
        assert separation(mouth, foot + point[:2]) > 0.5e-3


@pytest.mark.parametrize("shape", ["square", "triangle"])
@pytest.mark.parametrize("fit", [1.0, 0.1])
def test_the_search_touches_a_tilted_face_off_with_any_peg(shape: str, fit: float) -> None:
    # The assembly's touch-off: the search's chamfered hole, its tool float, 4 mm a step.
    keys: dict[str, Any] = {"scene.peg.shape": shape, "scene.hole.clearance_mm": fit, **TILTED}
    env = SearchEnv(**{"task.observation": "force-position", "task.touch_off": True, **keys})
    for info, points in _touch_offs(env, range(3)):
        assert info["touched"] and info["axis_error_deg"] < 0.1
        assert info["max_force_n"] < 20.0  # the float takes the touches' impact
        _assert_on_the_face(env, points)
    env.close()


@pytest.mark.parametrize("shape", ["square", "triangle"])
def test_the_insertion_touches_a_tilted_face_off_with_any_peg(shape: str) -> None:
    # A rigid tool on a sharp-edged hole at 0.5 mm a step: peaks of about 30-40 N.
    keys: dict[str, Any] = {"scene.peg.shape": shape, "scene.hole.clearance_mm": 0.1, **TILTED}
    env = InsertionEnv(**{"task.touch_off": True, **keys})
    for info, points in _touch_offs(env, range(2)):
        assert info["touched"] and info["axis_error_deg"] < 0.05
        assert info["max_force_n"] < 60.0
        _assert_on_the_face(env, points)
    env.close()
