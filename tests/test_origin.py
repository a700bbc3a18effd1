"""Where the insertion counts its lateral position from: the axis read off the chamfer at a
hand-off (``task.handoff_axis_n``) and the origin taken again in the bore
(``task.recentre_depth_mm``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.control.feel import axis_from_chamfer
from peg_in_hole.envs.assembly import AssemblyEnv, AssemblyEnvConfig
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import paper_config

HANDOFFS = (((0.0, 3.0), (0.3, -2.2)), ((3.0, 3.0), (-2.4, -2.5)))
"""Search starts and the one move (mm) that leaves the peg in the chamfer, off the axis."""


def test_the_axis_lies_along_the_chamfers_push_as_far_as_the_chamfer_reaches() -> None:
    # 1 mm clearance, 1 mm chamfer, tip 0.5 mm down: the face is 1.0 mm from the bore
    np.testing.assert_allclose(axis_from_chamfer(np.array([-3.0, 0, 10]), -0.5, 1, 1, 1), [-1, 0])
    np.testing.assert_allclose(
        axis_from_chamfer(np.array([0.0, 4.0, 10]), -0.2, 1, 1, 1), [0, 1.3], atol=1e-12
    )
    assert not axis_from_chamfer(np.array([0.5, 0.5, 10]), -0.5, 1, 1, 1).any()  # too weak
    assert not axis_from_chamfer(np.array([-3.0, 0, 10]), -2.0, 1, 1, 1).any()  # in the bore


def _handoff(n: float, start: tuple[float, float], move: tuple[float, float]) -> Any:
    env = AssemblyEnv(override(AssemblyEnvConfig(), {"insertion.task.handoff_axis_n": n}))
    env.reset(seed=0, options={"offset_mm": start})
    action = np.zeros(6, dtype=np.float32)
    action[:2] = np.array(move) / 10.0  # the search's max_translation_mm
    info = env.step(action)[4]
    for _ in range(3):
        if env.stage == "insertion":
            break
        info = env.step(np.zeros(6, dtype=np.float32))[4]
    assert env.stage == "insertion" and info["handoff"]["in_mouth"]
    seen, true = env.insertion.last_raw[:2].copy(), np.array(info["handoff"]["offset_mm"][:2])
    env.close()
    return seen, true


def test_off_the_insertion_counts_from_the_tip_and_on_from_the_axis_the_chamfer_points_to() -> None:
    errors = {0.0: 0.0, 1.0: 0.0}
    for n in errors:
        for start, move in HANDOFFS:
            seen, true = _handoff(n, start, move)
            if n == 0.0:
                assert not seen.any()  # the tip is where it counts from
            errors[n] += float(np.linalg.norm(seen - true))
    assert errors[0.0] > 1.5  # both hand-offs leave the tip most of a millimetre off the axis
    assert errors[1.0] < 0.5 * errors[0.0]


def _descend(depth_mm: float) -> list[np.ndarray]:
    env = InsertionEnv(paper_config("insertion", **{"task.recentre_depth_mm": depth_mm}))
    env.reset(seed=3, options={"offset_mm": (0.3, -0.2)})
    down = np.array([0, 0, -1, 0, 0, 0], dtype=np.float32)
    raws = []
    for _ in range(4):
        env.step(down)
        raws.append(env.last_raw.copy())
    env.close()
    return raws


def test_in_the_bore_the_origin_is_taken_again_where_the_tip_is() -> None:
    before, after = _descend(0.0), _descend(1.5)
    first = next(k for k, raw in enumerate(before) if raw[2] <= -1.5)
    assert 0 < first < 3
    for k in range(first):  # the same until the tip passes the depth
        np.testing.assert_array_equal(after[k], before[k])
    assert np.abs(before[first][:2]).max() > 0.1 and not after[first][:2].any()
    # from then on it counts from there, once
    np.testing.assert_allclose(
        after[first + 1][:2], before[first + 1][:2] - before[first][:2], atol=1e-9
    )


@pytest.mark.parametrize("key", ["task.recentre_depth_mm", "task.handoff_axis_n"])
@pytest.mark.parametrize("value", [-1.0, math.nan])
def test_a_bad_setting_names_its_field(key: str, value: float) -> None:
    with pytest.raises(ValueError, match=key):
        InsertionEnv(**{key: value})
