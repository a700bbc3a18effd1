"""Simulation speed of PegInHole-Insertion-v0 with the peg in contact, on one core.

    python benchmarks/sim_throughput.py [--steps 600] [--variants]

Prints, from one run: the environment's real-time factor (simulated seconds per wall second)
with the peg pressed on the mouth's rim at 25 N; the same model's bare ``mj_step`` over the same
simulated time (replaying the env's own calls and joint targets from the same state); and the
share of the environment's time spent outside ``mj_step`` (IK, force law, sensor model,
observation, reward), with the control tick loop compiled (the default where the extension
built) and in Python. With ``--variants`` it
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


def settled(changes: dict[str, object], compiled: bool) -> InsertionEnv:
    """A contact env landed and settled on the rim, with the chosen tick loop."""
    env = contact_env(changes)
    env.controller.use_compiled = compiled and env.controller.use_compiled
    env.reset(seed=0, options={"offset_mm": (1.0, 0.0)})
    zero = np.zeros(6, dtype=np.float32)
    for _ in range(8):  # land and settle on the rim
        env.step(zero)
    return env


def state_of(env: InsertionEnv) -> np.ndarray:
    """The physics state of an env (time, positions, velocities, actuators, warm start)."""
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(env.model, kind))
    mujoco.mj_getState(env.model, env.data, state, kind)
    return state


def measure(changes: dict[str, object], steps: int, repeat: int = 3) -> dict[str, float]:
    """Env and bare-physics wall time over ``steps`` policy steps in contact, best of ``repeat``.

    Three envs start from the same settled contact state: one runs the compiled tick loop
    (timed), one the Python tick loop (timed), and one the Python loop with every ``mj_step``
    call recorded from outside (targets and step counts). The loops give the same bits, so the
    three end each repeat in the same state (checked: ``identical``) and the recorded calls are
    the compiled env's too. The bare run restores the start state and replays those calls with
    the same joint targets, timing only ``mj_step``: the same physics, inputs and contacts,
    without the control layer and env around them. A second bare run holds the servos still
    over the same simulated time in one call (less solver work; for reference).
    """
    fast, slow, recorder = settled(changes, True), settled(changes, False), settled(changes, False)
    contacts = recorder.data.ncon
    m, d = recorder.model, recorder.data
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    zero = np.zeros(6, dtype=np.float32)
    plain = mujoco.mj_step
    calls: list[tuple[np.ndarray, int]] = []

    def recording(model: mujoco.MjModel, data: mujoco.MjData, nstep: int = 1) -> None:
        calls.append((data.ctrl.copy(), nstep))
        plain(model, data, nstep)

    def timed(env: InsertionEnv) -> float:
        start = time.perf_counter()
        for _ in range(steps):
            env.step(zero)
        return time.perf_counter() - start

    env_walls, python_walls, replay_walls, held_walls = [], [], [], []
    identical = True
    for _ in range(repeat):
        state = state_of(recorder)
        calls.clear()
        sim0 = d.time
        mujoco.mj_step = recording  # the env's own calls, recorded from outside
        try:
            for _ in range(steps):
                recorder.step(zero)
        finally:
            mujoco.mj_step = plain
        sim = d.time - sim0
        end_state = state_of(recorder)
        env_walls.append(timed(fast))
        python_walls.append(timed(slow))
        identical &= np.array_equal(state_of(fast), end_state)
        identical &= np.array_equal(state_of(slow), end_state)
        # Replay: same state, same targets, same calls; only mj_step is timed.
        mujoco.mj_setState(m, d, state, kind)
        replay = 0.0
        for ctrl, nstep in calls:
            d.ctrl[:] = ctrl
            t0 = time.perf_counter()
            plain(m, d, nstep)
            replay += time.perf_counter() - t0
        replay_walls.append(replay)
        # Held servos, one call, same simulated time.
        mujoco.mj_setState(m, d, state, kind)
        n = round(sim / m.opt.timestep)
        t0 = time.perf_counter()
        plain(m, d, n)
        held_walls.append(time.perf_counter() - t0)
        mujoco.mj_setState(m, d, end_state, kind)
    env_wall, python_wall = min(env_walls), min(python_walls)
    replay_wall, held_wall = min(replay_walls), min(held_walls)
    return {
        "env_rtf": sim / env_wall,
        "python_rtf": sim / python_wall,
        "bare_rtf": sim / replay_wall,
        "outside_share": 1.0 - replay_wall / env_wall,
        "outside_python_share": 1.0 - replay_wall / python_wall,
        "outside_held_share": 1.0 - held_wall / env_wall,
        "contacts": float(contacts),
        "us_per_physics_step": replay_wall / round(sim / m.opt.timestep) * 1e6,
        "identical": float(identical),
        "compiled": float(fast.controller.use_compiled),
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
    parser.add_argument("--repeat", type=int, default=5, help="timed repeats per case (best kept)")
    args = parser.parse_args()
    cases = VARIANTS if args.variants else VARIANTS[:1]
    print("env: the compiled tick loop (peg_in_hole/control/_tickloop.c); python: the same loop")
    print("in Python (PEG_IN_HOLE_TICKLOOP=python); same: both end in the recorded run's state")
    print("outside: 1 − (bare mj_step time replaying the env's calls) / (env time)")
    print("outside (held): the same against one bare mj_step call with the servos held")
    print(
        f"{'case':<46}{'env RTF':>9}{'python RTF':>12}{'bare RTF':>10}{'outside':>9}"
        f"{'outside (python)':>18}{'outside (held)':>16}{'µs/mj_step':>11}{'ncon':>6}{'same':>6}"
    )
    for name, changes in cases:
        r = measure(changes, args.steps, args.repeat)
        if not r["compiled"]:
            print("note: the compiled tick loop is not built here; 'env' ran the Python loop")
        print(
            f"{name:<46}{r['env_rtf']:>9.1f}{r['python_rtf']:>12.1f}{r['bare_rtf']:>10.1f}"
            f"{100 * r['outside_share']:>8.1f}%{100 * r['outside_python_share']:>17.1f}%"
            f"{100 * r['outside_held_share']:>15.1f}%{r['us_per_physics_step']:>11.1f}"
            f"{r['contacts']:>6.0f}{'yes' if r['identical'] else 'NO':>6}"
        )


if __name__ == "__main__":
    main()
