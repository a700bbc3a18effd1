"""``robust``'s entry_walk: after a hand-off, a peg the chamfer holds at the entry walks by feel
from where it is until it drops in, instead of pressing there till the step limit."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import system_config

TIGHT_SQUARE = {"scene.peg.shape": "square", "scene.hole.clearance_mm": 0.1}
BESIDE = {"offset_mm": (0.5, 0.3)}  # on the mouth's edge, as a hand-off can leave it


def _handed_over(walk: int | None) -> InsertionEnv:
    """The robust insertion taking the peg over where it rests beside the mouth (no walk at
    its reset: the hand-off is where the episode starts), ``task.handoff_feel_after`` ``walk``."""
    keys = {**TIGHT_SQUARE, "task.feel_after": None, "task.handoff_feel_after": walk}
    env = InsertionEnv(system_config("insertion", "robust", keys, bundled=False))
    env.reset(seed=3, options=BESIDE)
    env.take_over(env)  # the same arm, taken over with no reset, as after a search
    return env


def _press(env: InsertionEnv) -> tuple[bool, list[int]]:
    """The PI force law alone (zero action) to the episode's end: whether it inserted, and the
    steps whose info holds a walk by feel."""
    walked = []
    for step in range(1, 31):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        if "feel_search" in info:
            walked.append(step)
            assert info["max_force_n"] >= info["feel_search"]["max_force_n"]  # its peak counts
        if terminated or truncated:
            return bool(info["is_success"]), walked
    raise AssertionError("the episode did not end at its step limit")


def test_robust_walks_a_peg_still_at_the_entry_into_the_bore() -> None:
    assert system_config("insertion", "robust").task.handoff_feel_after == 2
    env = _handed_over(2)
    inserted, walked = _press(env)
    env.close()
    assert inserted and walked == [2]


def test_without_it_the_peg_stays_at_the_entry() -> None:
    env = _handed_over(None)
    inserted, walked = _press(env)
    env.close()
    assert not inserted and walked == []


def test_the_walk_needs_the_depth_that_says_the_peg_entered() -> None:
    keys = {"task.bore_depth_mm": 0.0, "task.handoff_feel_after": 2}
    with pytest.raises(ValueError, match=r"task\.handoff_feel_after"):
        system_config("insertion", "robust", keys).validate()
