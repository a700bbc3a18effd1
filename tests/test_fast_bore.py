"""``robust``'s fast_bore: past the entry the insertion's force law lowers the peg faster, so
the bore takes fewer steps; above it, and from every reset on, the law is the config's."""

from __future__ import annotations

import numpy as np

from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import system_config

CENTRED = {"offset_mm": (0.0, 0.0)}


def _steps_to_insert(env: InsertionEnv) -> tuple[int, list[float]]:
    """The PI force law alone (zero action) till the episode ends: the steps it took (it must
    insert) and the force law's K_i along z at each step."""
    gains = [env.controller.force.axes[2][2]]
    for step in range(1, 31):
        _, _, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
        gains.append(env.controller.force.axes[2][2])
        if terminated or truncated:
            assert info["is_success"]
            return step, gains
    raise AssertionError("the force law alone did not insert in 30 steps")


def test_past_the_entry_the_bore_takes_fewer_steps() -> None:
    config = system_config("insertion", "robust", bundled=False)
    assert config.task.bore_depth_mm == 1.5
    fast = InsertionEnv(config)
    fast.reset(seed=4, options=CENTRED)
    fast_steps, gains = _steps_to_insert(fast)
    paper_ki = config.control.force.ki[2]
    assert gains[0] == paper_ki and gains[-1] == config.task.bore_axial[0]  # switched on the way
    fast.reset(seed=4, options=CENTRED)  # a new episode starts on the config's gains
    assert fast.controller.force.axes[2][2] == paper_ki
    fast.close()

    off = {"task.bore_depth_mm": 0.0, "task.handoff_feel_after": None}  # the walk needs the depth
    slow = InsertionEnv(system_config("insertion", "robust", off))
    slow.reset(seed=4, options=CENTRED)
    slow_steps, slow_gains = _steps_to_insert(slow)
    slow.close()
    assert set(slow_gains) == {paper_ki}
    assert fast_steps <= slow_steps - 3, (fast_steps, slow_steps)
