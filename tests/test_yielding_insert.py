"""``robust``'s yielding_insert: in the bore, the insertion's force law backs the peg off a wall
the policy pushes it into, so the same push is met with a fraction of the paper's force."""

from __future__ import annotations

import numpy as np

from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import system_config
from peg_in_hole.systems import YIELDING_KI

DOWN = np.array([0, 0, -1, 0, 0, 0], dtype=np.float32)  # the largest step into the bore
INTO_WALL = np.array([1, 0, -0.2, 0, 0, 0], dtype=np.float32)  # 0.8 mm a step across it


def _wall_force(ki: tuple[float, ...] | None) -> float:
    """The mean force across the axis while the policy pushes a peg, 3 mm into the 1 mm bore,
    on into its wall once it has met it, over the last two of three steps (the robust
    insertion, its gains or ``ki``), N."""
    # the fast bore off, so the law along the axis is the paper's in both
    keys: dict[str, object] = {"task.bore_depth_mm": 0.0, "task.handoff_feel_after": None}
    if ki is not None:
        keys["control.force.ki"] = ki
    config = system_config("insertion", "robust", keys, bundled=False)
    env = InsertionEnv(config)
    _, info = env.reset(seed=5, options={"offset_mm": (0.0, 0.0)})
    while info["depth_mm"] < 3.0:
        _, _, terminated, truncated, info = env.step(DOWN)
        assert not (terminated or truncated)
    across: list[float] = []
    env.step(INTO_WALL)  # across the gap onto the wall
    for step in range(3):
        env.step(INTO_WALL)
        assert env.last_log is not None
        force = env.hole_rot.T @ env.last_log.wrench[:, :3].T  # hole frame, (3, ticks)
        if step:  # past the step that meets the wall
            across.extend(np.hypot(force[0], force[1]).tolist())
    env.close()
    return float(np.mean(across))


def test_the_robust_insertion_meets_a_push_into_the_wall_with_a_fraction_of_the_force() -> None:
    config = system_config("insertion", "robust", bundled=False)
    assert config.control.force.ki == YIELDING_KI
    paper_gains = system_config("insertion", "paper", bundled=False).control.force.ki
    robust, paper = _wall_force(None), _wall_force(paper_gains)
    assert paper > 25.0  # the paper's law lags the push: the wall takes it
    assert robust < 0.6 * paper, (robust, paper)
