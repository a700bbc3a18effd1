"""The command line's task options: shortcuts for env config keys, per task."""

from __future__ import annotations

import argparse
import math

from peg_in_hole.envs.registry import TaskSpec
from peg_in_hole.envs.search import MASK_SOURCES, OBS_MODES
from peg_in_hole.sim.randomize import randomize_keys
from peg_in_hole.sim.shapes import SHAPES

Flag = tuple[str, str, type, tuple[str, ...] | None, str]
"""A task's own option: flag, env config key, type, choices, help."""
TASK_FLAGS: dict[str, list[Flag]] = {
    "insertion": [
        ("--clearance", "scene.hole.clearance_mm", float, None, "diametral clearance, mm"),
        ("--shape", "scene.peg.shape", str, SHAPES, "peg shape"),
        ("--offset", "task.offset_mm", float, None, "start offset range, mm"),
        ("--chamfer", "scene.hole.chamfer_mm", float, None, "45° chamfer at the mouth, mm"),
    ],
    "search": [
        ("--observation", "task.observation", str, OBS_MODES, "observation mode of the env"),
        (
            "--masks",
            "task.masks",
            str,
            MASK_SOURCES,
            "where the masks come from (default: unet for the bundled policy, else ground-truth)",
        ),
        ("--offset-x", "task.offset_x_mm", float, None, "start offset range on x, mm"),
        ("--offset-y", "task.offset_y_mm", float, None, "start offset range on y, mm"),
        ("--max-steps", "task.max_steps", int, None, "step limit"),
    ],
    "assembly": [
        (
            "--masks",
            "search.task.masks",
            str,
            MASK_SOURCES,
            "where the search's masks come from (default: unet for the bundled policies)",
        ),
        ("--search-steps", "search.task.max_steps", int, None, "the search stage's step limit"),
        ("--clearance", "scene.hole.clearance_mm", float, None, "diametral clearance, mm"),
    ],
    "assembly-insertion": [
        (
            "--masks",
            "search.task.masks",
            str,
            MASK_SOURCES,
            "masks the hand-offs' search sees (default: unet, as in the assembly)",
        ),
        (
            "--search-policy",
            "search_policy",
            str,
            None,
            "the search policy that makes the hand-offs: bundled, spiral or a model .zip",
        ),
    ],
}
"""The command line's shortcuts for a task's env config keys (any key: --set KEY=VALUE)."""
TRAIN_FLAGS = {
    "insertion": (),
    "search": ("--observation", "--masks"),
    "assembly": ("--masks",),
    "assembly-insertion": ("--masks", "--search-policy"),
}  # train's too (env.*)
# train's options a resumed run takes from its own config.json:
RESUME_FIXED = (
    "system",
    "algo",
    "seed",
    "n_envs",
    "config",
    "out",
    "observation",
    "masks",
    "search_policy",
    "randomize",
    "tilt_range",
    "init_from",
)


def dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def env_changes(spec: TaskSpec, args: argparse.Namespace, flags: list[Flag]) -> dict[str, object]:
    changes: dict[str, object] = {}
    for flag, key, *_ in flags:
        value = getattr(args, dest(flag), None)
        if value is not None:
            changes[key] = value
    return changes


def add_randomize_flags(parser: argparse.ArgumentParser) -> None:
    """``--randomize`` and ``--tilt-range`` (every task: its env config's ``randomize``)."""
    parser.add_argument(
        "--randomize",
        action="store_true",
        help="domain randomization at its default ranges (peg_in_hole/sim/randomize.py)",
    )
    parser.add_argument(
        "--tilt-range",
        type=float,
        metavar="DEG",
        dest="tilt_range",
        help="the hole's axis tilted uniformly within ±DEG about world x and y, unknown to the robot",
    )


def randomize_changes(args: argparse.Namespace) -> dict[str, object]:
    """The env config keys ``--randomize`` and ``--tilt-range`` set."""
    out: dict[str, object] = {}
    if getattr(args, "randomize", False):
        out.update(randomize_keys())
    tilt = getattr(args, "tilt_range", None)
    if tilt is not None:
        if not (math.isfinite(tilt) and 0 <= tilt <= 45):
            raise ValueError(f"--tilt-range must be degrees in [0, 45], got {tilt!r}")
        out["randomize.hole_tilt_deg"] = (-tilt, tilt)
    return out
