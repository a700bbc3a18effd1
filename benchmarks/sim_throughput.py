"""Simulation speed of PegInHole-Insertion-v0 with the peg in contact, on one core.

    python benchmarks/sim_throughput.py [--steps 600] [--variants]

Prints, from one run: the environment's real-time factor (simulated seconds per wall second)
with the peg pressed on the mouth's rim at 25 N; the same model's bare ``mj_step`` over the same
simulated time from the same contact state; and the share of the environment's time spent
outside ``mj_step`` (IK, force law, sensor model, observation, reward). With ``--variants`` it
also prices the contact-model choices (hole pieces, friction cone, multiccd, time step).
Targets (issue 3): real-time factor >= 40 in contact, outside-mj_step share <= 20%.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mujoco
import numpy as np

from peg_in_hole.config import override
from peg_in_hole.envs import InsertionEnv, InsertionEnvConfig


def contact_env(changes: dict[str, object]) -> InsertionEnv:
    """An env whose episodes start 1 mm off the axis, so the peg lands on the rim and stays."""
    return InsertionEnv(override(InsertionEnvConfig(), {"task.max_steps": 10**6, **changes}))


def measure(changes: dict[str, object], steps: int, repeat: int = 3) -> dict[str, float]:
    """Env and bare-physics wall time over ``steps`` policy steps in contact, best of ``repeat``.

    Each repeat times the env, then the bare ``mj_step`` over the same simulated time from the
    state the env reached (servos holding), so both see the same contacts; the shares use the
    best (least disturbed) time of each.
    """
    env = contact_env(changes)
    env.reset(seed=0, options={"offset_mm": (1.0, 0.0)})
    zero = np.zeros(6, dtype=np.float32)
    for _ in range(8):  # land and settle on the rim
        env.step(zero)
    contacts = env.data.ncon
    inside = [0.0]
    plain = mujoco.mj_step

    def timed(m: mujoco.MjModel, d: mujoco.MjData, nstep: int = 1) -> None:
        t0 = time.perf_counter()
        plain(m, d, nstep)
        inside[0] += time.perf_counter() - t0

    env_walls, inside_walls, bare_walls = [], [], []
    m, d = env.model, env.data
    for _ in range(repeat):
        sim0 = d.time
        inside[0] = 0.0
        mujoco.mj_step = timed  # the env's own mj_step calls, timed from outside
        try:
            start = time.perf_counter()
            for _ in range(steps):
                env.step(zero)
            env_walls.append(time.perf_counter() - start)
        finally:
            mujoco.mj_step = plain
        inside_walls.append(inside[0] / env_walls[-1])
        sim = d.time - sim0
        state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
        mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
        n = round(sim / m.opt.timestep)
        start = time.perf_counter()
        mujoco.mj_step(m, d, n)
        bare_walls.append(time.perf_counter() - start)
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_INTEGRATION)
    best = int(np.argmin(env_walls))
    env_wall, bare_wall = env_walls[best], min(bare_walls)
    return {
        "env_rtf": sim / env_wall,
        "bare_rtf": sim / bare_wall,
        "outside_share": 1.0 - bare_wall / env_wall,
        "outside_calls_share": 1.0 - inside_walls[best],
        "contacts": float(contacts),
        "us_per_physics_step": bare_wall / n * 1e6,
    }


VARIANTS: list[tuple[str, dict[str, object]]] = [
    ("default (8 pieces, elliptic, multiccd, 1 ms)", {}),
    ("12 pieces", {"scene.hole.pieces": 12}),
    ("16 pieces", {"scene.hole.pieces": 16}),
    ("pyramidal cone", {"scene.contact.cone": "pyramidal"}),
    ("multiccd off", {"scene.contact.multiccd": False}),
    ("0.5 ms time step", {"scene.contact.timestep_s": 0.0005}),
    ("square peg", {"scene.peg.shape": "square"}),
    ("triangle peg (mesh)", {"scene.peg.shape": "triangle"}),
    ("1 mm chamfer", {"scene.hole.chamfer_mm": 1.0}),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=600, help="policy steps timed per case")
    parser.add_argument("--variants", action="store_true", help="also price contact choices")
    parser.add_argument("--repeat", type=int, default=3, help="timed repeats per case (best kept)")
    args = parser.parse_args()
    cases = VARIANTS if args.variants else VARIANTS[:1]
    print("outside (bare): 1 − bare mj_step time / env time, same simulated time and contact state")
    print("outside (calls): share of env time not spent inside its own mj_step calls")
    print(
        f"{'case':<46}{'env RTF':>9}{'bare RTF':>10}{'outside (bare)':>16}{'outside (calls)':>17}"
        f"{'µs/mj_step':>11}{'ncon':>6}"
    )
    for name, changes in cases:
        r = measure(changes, args.steps, args.repeat)
        print(
            f"{name:<46}{r['env_rtf']:>9.1f}{r['bare_rtf']:>10.1f}{100 * r['outside_share']:>15.1f}%"
            f"{100 * r['outside_calls_share']:>16.1f}%{r['us_per_physics_step']:>11.1f}{r['contacts']:>6.0f}"
        )


if __name__ == "__main__":
    main()
