"""The level views of a tilted hole (vision/rectify.py, the search's task.view_rectification)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.vision.rectify import BACKGROUND, plane_maps, rectify
from peg_in_hole.vision.render import PEG

MOUTH = np.array([0.45, 0.1, 0.08])


def _camera(elevation_deg: float, azimuth_deg: float, distance: float = 0.25) -> tuple:
    """A camera looking at the mouth from ``distance``: position, axes as columns, fovy."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    back = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    pos = MOUTH + distance * back
    z = back  # the camera looks along −z
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return pos, np.column_stack((x, y, z)), 18.0


def _pixel(point: np.ndarray, camera: tuple, size: int = 64) -> tuple[int, int]:
    pos, rot, fovy = camera
    f = 0.5 * size / math.tan(math.radians(fovy) / 2)
    s = (point - pos) @ rot
    row, col = -f * s[1] / -s[2] + size / 2 - 0.5, f * s[0] / -s[2] + size / 2 - 0.5
    return round(float(row)), round(float(col))


def test_no_turn_maps_every_pixel_onto_itself() -> None:
    maps = plane_maps([_camera(35, 0), _camera(35, 90)], (64, 64), MOUTH, np.eye(3))
    assert (maps == np.arange(64 * 64)).all()


def test_a_point_of_the_tilted_face_lands_where_the_level_face_would_show_it() -> None:
    camera = _camera(35, 20)
    a, b = math.radians(8.0), math.radians(-5.0)
    about_x = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    about_y = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    turn = about_x @ about_y
    maps = plane_maps([camera], (64, 64), MOUTH, turn)
    for angle in np.linspace(0, 2 * np.pi, 12, endpoint=False):
        level = MOUTH + 0.006 * np.array([math.cos(angle), math.sin(angle), 0.0])
        tilted = MOUTH + turn @ (level - MOUTH)  # the same point of the face, tilted
        row, col = _pixel(level, camera)
        source = maps[0, row * 64 + col]
        # within the rounding of the two pixel grids
        src_row, src_col = divmod(int(source), 64)
        want_row, want_col = _pixel(tilted, camera)
        assert abs(src_row - want_row) <= 1 and abs(src_col - want_col) <= 1


def test_rectify_reads_through_the_maps_and_fills_outside_with_background() -> None:
    masks = np.arange(2 * 4 * 4, dtype=np.uint8).reshape(2, 4, 4)
    maps = np.full((2, 16), -1, dtype=np.int64)
    maps[0, 5], maps[1, 0] = 10, 15
    out = rectify(masks, maps)
    assert out[0, 1, 1] == masks[0, 2, 2] and out[1, 0, 0] == masks[1, 3, 3]
    assert (out[0].ravel()[np.arange(16) != 5] == BACKGROUND).all()


def test_view_rectification_needs_the_touch_off() -> None:
    with pytest.raises(ValueError, match=r"task\.view_rectification needs task\.touch_off"):
        SearchEnv(paper_config("search", **{"task.view_rectification": True}))


def test_a_rectified_search_shows_its_peg_where_the_turned_cameras_see_it() -> None:
    keys = {
        "task.touch_off": True,
        "task.touch_off_from_truth": True,
        "task.view_rectification": True,
        "randomize.hole_tilt_deg": [-10.0, 10.0],
    }
    env = SearchEnv(override(SearchEnvConfig(), keys))
    obs, _ = env.reset(seed=3)
    seen, shown = env.views.seen(env.data), obs["masks"]
    turned = env.views._turned_labels(env.data)
    assert ((shown == PEG) == (turned == PEG)).all()
    assert (shown != seen).mean() > 0.01  # the tilt moved the views
    flat = override(SearchEnvConfig(), {**keys, "randomize.hole_tilt_deg": [0.0, 0.0]})
    level = SearchEnv(flat)
    obs, _ = level.reset(seed=3)
    assert (
        obs["masks"] == level.views.seen(level.data)
    ).mean() > 0.99  # a level hole: nothing to turn
    env.close()
    level.close()
