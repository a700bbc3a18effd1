"""What the F/T sensor says about where the hole is, before the peg has moved.

    python benchmarks/search_moment.py

The peg (20 mm across) pressed on the top face overhangs the mouth (20.5 mm across, plus the
chamfer) wherever the start offset is under about 21 mm, which is most of Table 1's domain. The
face then carries the end face on one side only, and the centre of pressure moves away from the
hole: the moments at the sensor point the way to the hole. This is why the force-only search
policy is far above the paper's force-only row. Printed: the wrench at rest after the env's
settle steps, at starts along x (d_y = 0) and along y (d_x = 5 mm), in the sensor frame.
"""

from __future__ import annotations

import numpy as np

from peg_in_hole.config import override
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig


def wrench_at(env: SearchEnv, dx: float, dy: float) -> np.ndarray:
    """The tared F/T reading after the press-on, at start offset (dx, dy) mm."""
    env.reset(seed=0, options={"offset_mm": (dx, dy)})
    return np.array(env.controller.sensor.wrench, dtype=np.float64)


def main() -> None:
    env = SearchEnv(override(SearchEnvConfig(), {"task.observation": "force"}))
    print("start offset (mm)   F_x     F_y     F_z   M_x (N·m) M_y (N·m)")
    for dx, dy in [(x, 0.0) for x in (-19.0, -15.0, -10.0, -5.0, 5.0, 10.0, 15.0, 19.0)] + [
        (5.0, y) for y in (-4.0, -2.0, 2.0, 4.0)
    ]:
        f = wrench_at(env, dx, dy)
        print(
            f"({dx:+5.1f}, {dy:+4.1f})      {f[0]:6.2f}  {f[1]:6.2f}  {f[2]:6.2f}"
            f"   {f[3]:+.3f}    {f[4]:+.3f}"
        )
    env.close()


if __name__ == "__main__":
    main()
