"""Contact stability of force control alone on random starts, for several contact dampings.

    python benchmarks/contact_stability.py [--starts 40] [--material NAME]
        [--timeconsts 0.002 0.004] [--dampratios 1 3]

Each start puts the peg 1 mm above the mouth with a lateral offset uniform in ±1 mm and runs
16 policy steps of zero action (the PI law presses at 25 N; most starts land on the rim). A
start "chatters" when F_z over its last 100 ticks has a standard deviation above 1 N. Prints,
per solref time constant and damping ratio of the material's pair: chattering starts,
force-limit trips and the median and largest peak |F_z|.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import peg_in_hole.sim.materials as materials
from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs import InsertionEnv, InsertionEnvConfig


def run(
    dampratio: float | None,
    starts: int,
    timeconst: float | None,
    name: str = "aluminium_6061",
    changes: dict[str, str] | None = None,
) -> tuple[int, int, float, float]:
    base = materials.MATERIALS[name]
    tc = base.timeconst_s if timeconst is None else timeconst
    dr = base.dampratio if dampratio is None else dampratio
    materials.MATERIALS[name] = replace(base, dampratio=dr, timeconst_s=tc)
    try:
        cfg = override(
            InsertionEnvConfig(),
            {
                "task.max_steps": 16,
                "task.end_on_force_limit": True,
                "scene.contact.material": name,
                **(changes or {}),
            },
        )
        env = InsertionEnv(cfg)
    finally:
        materials.MATERIALS[name] = base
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
    parser.add_argument("--starts", type=int, default=40)
    parser.add_argument("--dampratios", type=float, nargs="+", help="default: the preset's")
    parser.add_argument("--timeconsts", type=float, nargs="+", help="solref time constants, s")
    parser.add_argument("--material", default="aluminium_6061", choices=tuple(materials.MATERIALS))
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="env config keys")
    args = parser.parse_args()
    print(f"material {args.material} {' '.join(args.set or [])}")
    print(
        f"{'timeconst':>9}{'dampratio':>10}{'chatter':>9}{'trips':>7}{'median peak N':>15}{'max peak N':>12}"
    )
    preset = materials.MATERIALS[args.material]
    for tc in args.timeconsts or [preset.timeconst_s]:
        for dr in args.dampratios or [preset.dampratio]:
            c, t, med, top = run(
                dr, args.starts, tc, args.material, parse_assignments(args.set or [])
            )
            print(f"{tc:>9g}{dr:>10g}{c:>6}/{args.starts:<2}{t:>7}{med:>15.1f}{top:>12.1f}")


if __name__ == "__main__":
    main()
