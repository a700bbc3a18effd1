"""The ``peg-in-hole`` command: parses arguments into configs and calls library functions."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.insertion import InsertionEnvConfig
from peg_in_hole.experiments.policies import ALGORITHMS
from peg_in_hole.rewards import (
    T_NORMS,
    TABLE_1_DY_WIDTH_MM,
    InsertionRewardConfig,
    SearchRewardConfig,
)
from peg_in_hole.sim.shapes import SHAPES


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


def _insertion_config(args: argparse.Namespace) -> InsertionEnvConfig:
    changes: dict[str, object] = {}
    if args.clearance is not None:
        changes["scene.hole.clearance_mm"] = args.clearance
    if args.shape is not None:
        changes["scene.peg.shape"] = args.shape
    if args.offset is not None:
        changes["task.offset_mm"] = args.offset
    if args.chamfer is not None:
        changes["scene.hole.chamfer_mm"] = args.chamfer
    changes.update(parse_assignments(args.set or []))
    return override(InsertionEnvConfig(), changes)


def _evaluate_insertion(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.evaluate import EvalConfig, evaluate, format_table

    cfg = EvalConfig(
        policy=args.policy,
        algo=args.algo,
        groups=args.groups,
        trials=args.trials,
        seed=args.seed,
        env=_insertion_config(args),
    )
    cfg.validate()
    out = Path(args.out)
    summary = evaluate(cfg, out=out, json_path=args.json)
    label = f"{Path(args.policy).stem} {cfg.env.scene.hole.clearance_mm:g} mm"
    print(format_table([(label, summary)]))
    print(f"figures and summary.json in {out}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.evaluate import EvalConfig, evaluate, format_table

    rows = []
    for clearance in (1.0, 0.5, 0.3):
        env = override(InsertionEnvConfig(), {"scene.hole.clearance_mm": clearance})
        cfg = EvalConfig(policy="scripted", seed=args.seed, env=env)
        out = Path(args.out) / f"scripted_{clearance:g}mm"
        rows.append((f"scripted {clearance:g} mm", evaluate(cfg, out=out)))
    print("PegInHole-Insertion-v0, scripted insertion, 5 groups x 50 trials (paper Table 4 layout)")
    print(format_table(rows))
    print(f"figures and summary.json under {args.out}/")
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
    demo.add_argument("--out", default="runs/demo", help="folder for figures and summaries")
    demo.add_argument("--seed", type=int, default=2024, help="seed of the trials' starts")
    demo.set_defaults(func=_demo)

    evaluate = sub.add_parser("evaluate", help="the 5x50 evaluation protocol")
    esub = evaluate.add_subparsers(dest="task", required=True)
    ins = esub.add_parser("insertion", help="PegInHole-Insertion-v0")
    ins.add_argument("--policy", default="scripted", help="zero, scripted or a model .zip")
    ins.add_argument("--algo", default="ppo", choices=ALGORITHMS, help="algorithm of a model")
    ins.add_argument("--groups", type=int, default=5)
    ins.add_argument("--trials", type=int, default=50)
    ins.add_argument("--seed", type=int, default=2024)
    ins.add_argument("--clearance", type=float, help="diametral clearance, mm")
    ins.add_argument("--shape", choices=SHAPES, help="peg shape")
    ins.add_argument("--offset", type=float, help="start offset range, mm")
    ins.add_argument("--chamfer", type=float, help="45° chamfer at the mouth, mm")
    ins.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
    ins.add_argument("--json", help="also write the summary JSON here")
    ins.add_argument("--out", default="runs/evaluate", help="folder for figures and summary")
    ins.set_defaults(func=_evaluate_insertion)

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
