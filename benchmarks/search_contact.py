"""Why the search tool floats: sliding the peg across the hole's top face, rigid vs floating.

    python benchmarks/search_contact.py

MuJoCo's convex contact model lets sliding surfaces drift apart at about μ × the sliding speed
(the free-peg measurement below shows it). A peg held rigidly by a stiff position-servoed arm
cannot follow that drift, so the face contact chatters and the arm presses ever harder; a
passive spring along the tool axis (the search env's ``tool``) lets the peg ride it. For each
tool, the peg is pressed on with 25 N and slid 4 steps at three speeds from four starts
clear of the mouth; printed: the largest |F| of any tick, the spread of F_z over the ticks, and
how many slides tripped the safety limit (|F| > 150 N or |M| > 3 N·m).
"""

from __future__ import annotations

import mujoco
import numpy as np

from peg_in_hole.config import override
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig

STARTS = ((-15.0, 4.0), (12.0, -4.0), (-8.0, -3.0), (16.0, 3.0))
"""Start offsets (mm) clear of the mouth; each slide moves away from the hole along x."""


def free_peg_separation() -> float:
    """Vertical speed over sliding speed of a free peg pushed down by 25 N and dragged along."""
    xml = """<mujoco><option timestep="0.001" integrator="implicitfast" cone="elliptic" gravity="0 0 0"/>
      <worldbody><geom name="slab" type="box" size="0.05 0.05 0.01" pos="0 0 -0.01"/>
      <body name="peg" pos="0 0 0.025"><joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <geom name="peg" type="sphere" size="0.01" mass="1"/></body></worldbody>
      <contact><pair geom1="peg" geom2="slab" friction="0.4 0.4" solref="0.004 3"/></contact>
      <actuator><position joint="x" kp="100000" kv="632"/><motor joint="z"/></actuator></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    start = None
    for i in range(400):
        d.ctrl[:] = (0.024 * max(0, i - 100) * 1e-3, -25.0)
        mujoco.mj_step(m, d)
        if i == 100:
            start = d.qpos.copy()
        if i > 100 and d.ncon == 0:  # the first loss of contact ends the measurement
            break
    assert start is not None
    rise, travel = d.qpos[1] - start[1], d.qpos[0] - start[0]
    return float(rise / travel)


def slide(env: SearchEnv, speed: float) -> tuple[float, float, bool]:
    peaks, fz, tripped = [], [], False
    for dx, dy in STARTS:
        env.reset(seed=0, options={"offset_mm": (dx, dy)})
        direction = np.sign(dx)
        for _ in range(4):
            _, _, terminated, _, info = env.step(
                np.array([direction * speed / env.task.max_translation_mm, 0.0])
            )
            log = env.last_log
            assert log is not None
            peaks.append(float(np.abs(log.wrench[:, :3]).max()))
            fz.append(log.wrench[:, 2])
            if terminated:
                tripped |= bool(info["force_limit"])
                break
    return max(peaks), float(np.concatenate(fz).std()), tripped


def main() -> None:
    rise = free_peg_separation()
    print(
        f"free peg on a slab, 25 N down, dragged at 24 mm/s, mu 0.4: rose {rise:.3f} mm per mm slid"
    )
    print(
        f"{'tool':<28}{'speed mm/step':>14}{'peak |F| N':>12}{'F_z std N':>11}{'safety trip':>13}"
    )
    for label, stiffness in (
        ("rigid", 0.0),
        ("float 20 kN/m (default)", 20_000.0),
        ("float 5 kN/m", 5_000.0),
    ):
        changes = {
            "task.observation": "force-position",
            "scene.tool.stiffness_n_per_m": stiffness,
            "task.settle_steps": 10 if stiffness == 5000.0 else 3,  # a softer float loads slower
        }
        env = SearchEnv(override(SearchEnvConfig(), changes))
        for speed in (1.0, 3.0, 5.0):
            peak, spread, tripped = slide(env, speed)
            print(
                f"{label:<28}{speed:>14.1f}{peak:>12.1f}{spread:>11.1f}{'yes' if tripped else 'no':>13}"
            )


if __name__ == "__main__":
    main()
