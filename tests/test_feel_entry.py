"""``robust``'s feel_entry: an insertion that begins the episode walks by feel into the mouth
first, so a tight polygon that lands on the face beside the mouth still goes in."""

from __future__ import annotations

import numpy as np

from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import system_config

TIGHT_SQUARE = {"scene.peg.shape": "square", "scene.hole.clearance_mm": 0.1}
START = {"offset_mm": (0.8, -0.6)}  # on the face beside the mouth, not over it


def _press(env: InsertionEnv, steps: int = 30) -> bool:
    """The PI force law alone (zero action) until the episode ends; whether it inserted."""
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        if terminated or truncated:
            return bool(info["is_success"])
    return False


def test_the_robust_insertion_walks_into_the_mouth_before_its_first_step() -> None:
    config = system_config("insertion", "robust", TIGHT_SQUARE, bundled=False)
    assert config.task.feel_after == 0
    env = InsertionEnv(config)
    _, info = env.reset(seed=3, options=START)
    assert info["feel_search"]["found"]
    assert info["depth_mm"] > 0.0  # the tip starts below the mouth's plane, in the bore
    assert _press(env)
    env.close()


def test_without_it_the_same_start_rests_on_the_face() -> None:
    config = system_config(
        "insertion", "robust", {**TIGHT_SQUARE, "task.feel_after": None}, bundled=False
    )
    env = InsertionEnv(config)
    _, info = env.reset(seed=3, options=START)
    assert "feel_search" not in info and info["depth_mm"] < 0.0
    assert not _press(env)
    env.close()
