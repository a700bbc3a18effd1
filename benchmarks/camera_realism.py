"""Which part of a real camera costs the search: the shipped search policy under camera realism,
whole, with its image effects only, and with its camera pose errors only; each without and with
the views registered on the peg (``task.camera_registration``).

    python benchmarks/camera_realism.py [--groups 1] [--trials 50] [--seed 2024]

Each variant replaces the search env's realism preset (``vision.realism.REALISTIC``) for this
process only; the search runs on the U-Net trained on realistic frames. Prints success and
range violations per variant and registration.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import peg_in_hole.envs.search as search_env
from peg_in_hole.config import override
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.vision.realism import REALISTIC, CameraRealismConfig

VARIANTS = {
    "whole camera": REALISTIC,
    "image effects only": replace(REALISTIC, camera_shift_mm=0.0, camera_turn_deg=0.0),
    "pose errors only": replace(
        CameraRealismConfig(),
        camera_shift_mm=REALISTIC.camera_shift_mm,
        camera_turn_deg=REALISTIC.camera_turn_deg,
    ),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--groups", type=int, default=1)
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=2024)
    args = parser.parse_args()
    spec = task("search")
    for registered in (False, True):
        env = override(
            spec.config_class(),
            {
                "task.masks": "unet",
                "task.camera_realism": True,
                "task.camera_registration": registered,
            },
        )
        for label, camera in VARIANTS.items():
            vars(search_env)["REALISTIC"] = camera  # what SearchEnv builds its CameraRealism from
            cfg = EvalConfig(
                task="search",
                policy="bundled",
                groups=args.groups,
                trials=args.trials,
                seed=args.seed,
                env=env,
            )
            s = evaluate(cfg, progress=False)
            print(
                f"{label}, {'registered' if registered else 'as seen'}: "
                f"{100 * s['success_rate']:.1f}% of {s['n_trials']}, "
                f"{s['range_violations']} out of range"
            )


if __name__ == "__main__":
    main()
