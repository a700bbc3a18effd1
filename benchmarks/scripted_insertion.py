"""Acceptance runs of the physical and control layers (issue 3), one episode per case.

    python benchmarks/scripted_insertion.py [--json FILE]
    python benchmarks/scripted_insertion.py --clearance 0.1 --shape triangle --offset 0 --policy zero

Without case arguments it runs the whole matrix: zero lateral offset at clearances 1.0, 0.5,
0.3, 0.2 and 0.1 mm for every shape with both `zero` (force control alone) and `scripted`; a
1 mm chamfer with a 1 mm offset at 1 mm clearance under `zero`; a 2 mm offset without chamfer
under `zero` (must not enter: the hole is solid around its outline). Every case prints its
outcome, depth, peak force and the deepest contact penetration of any tick.
"""

from __future__ import annotations

import argparse
import itertools
import json
from typing import Any

import numpy as np

from peg_in_hole.agents.policies import make_policy
from peg_in_hole.config import override
from peg_in_hole.envs import InsertionEnv, InsertionEnvConfig
from peg_in_hole.envs.registry import task
from peg_in_hole.sim.shapes import SHAPES

CLEARANCES = (1.0, 0.5, 0.3, 0.2, 0.1)


def run_case(
    shape: str, clearance: float, offset: float, chamfer: float, policy: str
) -> dict[str, Any]:
    """One episode from offset (offset, 0) mm; returns its outcome and peaks."""
    changes = {
        "scene.peg.shape": shape,
        "scene.hole.clearance_mm": clearance,
        "scene.hole.chamfer_mm": chamfer,
    }
    env = InsertionEnv(override(InsertionEnvConfig(), changes))
    env.controller.record_penetration = True
    act = make_policy(task("insertion"), policy, env)
    obs, _ = env.reset(seed=0, options={"offset_mm": (offset, 0.0)})
    peak_pen, peak_force, max_depth = 0.0, 0.0, 0.0
    done, info = False, dict[str, Any]()
    while not done:
        obs, _, terminated, truncated, info = env.step(act(obs))
        done = terminated or truncated
        log = env.last_log
        assert log is not None and log.penetration_m is not None
        peak_pen = max(peak_pen, float(log.penetration_m.max()))
        peak_force = max(peak_force, float(np.linalg.norm(log.wrench[:, :3], axis=1).max()))
        max_depth = max(max_depth, info["depth_mm"])
    return {
        "shape": shape,
        "clearance_mm": clearance,
        "offset_mm": offset,
        "chamfer_mm": chamfer,
        "policy": policy,
        "success": bool(info["is_success"]),
        "steps": int(info["steps"]),
        "max_depth_mm": max_depth,
        "peak_force_n": peak_force,
        "peak_penetration_mm": peak_pen * 1e3,
    }


def matrix() -> list[tuple[str, float, float, float, str]]:
    """The acceptance cases of issue 3."""
    cases = [
        (shape, c, 0.0, 0.0, policy)
        for shape, c, policy in itertools.product(SHAPES, CLEARANCES, ("zero", "scripted"))
    ]
    cases += [("cylinder", 1.0, 1.0, 1.0, "zero"), ("cylinder", 1.0, 2.0, 0.0, "zero")]
    return cases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--shape", choices=SHAPES)
    parser.add_argument("--clearance", type=float)
    parser.add_argument("--offset", type=float)
    parser.add_argument("--chamfer", type=float)
    parser.add_argument("--policy", choices=("zero", "scripted"))
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    one = [args.shape, args.clearance, args.offset, args.chamfer, args.policy]
    if any(v is not None for v in one):
        cases = [
            (
                args.shape or "cylinder",
                args.clearance or 1.0,
                args.offset or 0.0,
                args.chamfer or 0.0,
                args.policy or "zero",
            )
        ]
    else:
        cases = matrix()
    rows = []
    print(
        f"{'shape':<9}{'clear':>6}{'offset':>7}{'chamf':>6} {'policy':<9}{'result':<8}"
        f"{'steps':>6}{'depth mm':>10}{'F peak N':>10}{'pen mm':>9}"
    )
    for case in cases:
        r = run_case(*case)
        rows.append(r)
        print(
            f"{r['shape']:<9}{r['clearance_mm']:>6g}{r['offset_mm']:>7g}{r['chamfer_mm']:>6g} "
            f"{r['policy']:<9}{'success' if r['success'] else 'no':<8}{r['steps']:>6}"
            f"{r['max_depth_mm']:>10.3f}{r['peak_force_n']:>10.2f}{r['peak_penetration_mm']:>9.4f}"
        )
    print(f"deepest penetration of any case: {max(r['peak_penetration_mm'] for r in rows):.4f} mm")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(rows, handle, indent=2)


if __name__ == "__main__":
    main()
