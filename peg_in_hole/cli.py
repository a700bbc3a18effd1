"""The ``peg-in-hole`` command: parses arguments into configs and calls library functions."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from peg_in_hole.rewards import (
    T_NORMS,
    TABLE_1_DY_WIDTH_MM,
    InsertionRewardConfig,
    SearchRewardConfig,
)


def _rewards_surfaces(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.reward_surfaces import (
        format_surface,
        plot_surface,
        reward_surfaces,
    )

    search = SearchRewardConfig()
    if args.literal_dy:
        search = SearchRewardConfig.paper_literal()
    search = replace(search, fuzzy=replace(search.fuzzy, t_norm=args.t_norm))
    insertion = InsertionRewardConfig().with_t_norm(args.t_norm)
    out = Path(args.out)
    for surface in reward_surfaces(search, insertion, points=args.points):
        print(format_surface(surface))
        path = plot_surface(surface, out / f"{surface.name}.png")
        print(f"  -> {path}\n")
    return 0


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="peg-in-hole",
        description="Staged peg-in-hole assembly: rewards, training, evaluation.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    def surfaces_args(p: argparse.ArgumentParser, default_out: str) -> None:
        p.add_argument("--out", default=default_out, help="folder for the PNG heat maps")
        p.add_argument("--points", type=int, default=9, help="grid points per axis (>= 2)")
        p.add_argument("--t-norm", choices=T_NORMS, default="min", help="rule firing operator")
        p.add_argument(
            "--literal-dy",
            action="store_true",
            help=f"use Table 1's literal d_y width ({TABLE_1_DY_WIDTH_MM} mm) instead of uniform",
        )
        p.set_defaults(func=_rewards_surfaces)

    demo = sub.add_parser("demo", help="the main job on its bundled defaults")
    surfaces_args(demo, "runs/demo")

    rewards = sub.add_parser("rewards", help="inspect the reward functions")
    rsub = rewards.add_subparsers(dest="rewards_command", required=True)
    surfaces_args(
        rsub.add_parser("surfaces", help="print the fuzzy reward surfaces and write heat maps"),
        "runs/reward_surfaces",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; errors in the input reach the user as one line, exit status 2."""
    args = _build_parser().parse_args(argv)
    if getattr(args, "points", 2) < 2:
        print("error: --points must be an integer >= 2", file=sys.stderr)
        return 2
    try:
        return int(args.func(args))
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
