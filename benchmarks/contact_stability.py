"""Contact stability of force control alone on random starts, for several contact dampings.

    python benchmarks/contact_stability.py [--starts 12] [--dampratios 1 2 4]

Each start puts the peg 1 mm above the mouth with a lateral offset uniform in ±1 mm and runs
16 policy steps of zero action (the PI law presses at 25 N; most starts land on the rim). A
start "chatters" when F_z over its last 100 ticks has a standard deviation above 1 N. Prints,
per solref damping ratio of the aluminium pair: chattering starts, force-limit trips and the
median and largest peak |F_z|.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import peg_in_hole.sim.materials as materials
from peg_in_hole.envs import InsertionEnv


def run(dampratio: float, starts: int) -> tuple[int, int, float, float]:
    base = materials.MATERIALS["aluminium_6061"]
    materials.MATERIALS["aluminium_6061"] = replace(base, dampratio=dampratio)
    try:
        env = InsertionEnv(**{"task.max_steps": 16, "task.end_on_force_limit": True})
    finally:
        materials.MATERIALS["aluminium_6061"] = base
    rng = np.random.default_rng(0)
    chatter = trips = 0
    peaks = []
    for _ in range(starts):
        env.reset(seed=int(rng.integers(2**31)))
        fz = []
        for _ in range(16):
            *_, terminated, truncated, info = env.step(np.zeros(6, dtype=np.float32))
            assert env.last_log is not None
            fz.append(env.last_log.wrench[:, 2])
            if terminated or truncated:
                break
        f = np.concatenate(fz)
        trips += bool(info["force_limit"])
        chatter += bool(f[-100:].std() > 1.0)
        peaks.append(float(np.abs(f).max()))
    return chatter, trips, float(np.median(peaks)), float(max(peaks))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--starts", type=int, default=12)
    parser.add_argument("--dampratios", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    args = parser.parse_args()
    print(f"{'dampratio':>9}{'chatter':>9}{'trips':>7}{'median peak N':>15}{'max peak N':>12}")
    for dr in args.dampratios:
        c, t, med, top = run(dr, args.starts)
        print(f"{dr:>9g}{c:>6}/{args.starts:<2}{t:>7}{med:>15.1f}{top:>12.1f}")


if __name__ == "__main__":
    main()
