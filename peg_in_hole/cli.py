"""The ``peg-in-hole`` command: parses arguments into configs and calls library functions."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from peg_in_hole.agents.algorithms import ALGORITHMS
from peg_in_hole.agents.training import load_train_config, train
from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.registry import TASKS, TaskSpec, task
from peg_in_hole.envs.search import MASK_SOURCES, OBS_MODES, SearchEnv, SearchEnvConfig
from peg_in_hole.experiments.bundling import bundle_run
from peg_in_hole.experiments.paper import TABLE_4, paper_row
from peg_in_hole.experiments.protocol import EvalConfig, evaluate, format_table
from peg_in_hole.experiments.reward_surfaces import format_surface, plot_surface, reward_surfaces
from peg_in_hole.experiments.runner import reproduce
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.io import check_writable, write_json
from peg_in_hole.locks import LockBusyError
from peg_in_hole.rewards import (
    T_NORMS,
    TABLE_1_DY_WIDTH_MM,
    InsertionRewardConfig,
    SearchRewardConfig,
)
from peg_in_hole.sim.shapes import SHAPES
from peg_in_hole.vision.dataset import make_dataset
from peg_in_hole.vision.training import (
    VisionTrainConfig,
    evaluate_unet,
    format_scores,
    train_unet,
)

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
}
"""The command line's shortcuts for a task's env config keys (any key: --set KEY=VALUE)."""
TRAIN_FLAGS = {"insertion": (), "search": ("--observation", "--masks")}  # train's too (env.*)
# train's options a resumed run takes from its own config.json:
RESUME_FIXED = ("algo", "seed", "n_envs", "config", "out", "observation", "masks")


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _env_changes(spec: TaskSpec, args: argparse.Namespace, flags: list[Flag]) -> dict[str, object]:
    changes: dict[str, object] = {}
    for flag, key, *_ in flags:
        value = getattr(args, _dest(flag), None)
        if value is not None:
            changes[key] = value
    return changes


def _rewards_surfaces(args: argparse.Namespace) -> int:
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


def _evaluate(args: argparse.Namespace) -> int:
    spec = task(args.task)
    changes = _env_changes(spec, args, TASK_FLAGS[spec.name])
    sets = parse_assignments(args.set or [])
    if args.policy == "bundled":  # what the shipped policy runs with, unless the user says
        changes = {**{k: v for k, v in spec.bundled_env.items() if k not in sets}, **changes}
    changes.update(sets)
    cfg = EvalConfig(
        task=spec.name,
        policy=args.policy,
        algo=args.algo,
        groups=args.groups,
        trials=args.trials,
        seed=args.seed,
        env=override(spec.config_class(), changes),
        unnormalized=args.unnormalized,
    )
    cfg.validate()
    check_writable(args.out, args.json)
    summary = evaluate(cfg, out=Path(args.out), json_path=args.json)
    print(format_table([(f"{spec.label_prefix}{Path(args.policy).stem}", summary)]))
    if "detector" in summary:
        det = summary["detector"]
        print(
            f"range violations {summary['range_violations']}; detector: {det['fired']} fired, "
            f"precision {det['precision']}, recall {det['recall']} over {det['episodes']} episodes"
        )
    print(f"figures and summary.json in {args.out}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    cfg = EvalConfig(task="insertion", policy="bundled", seed=args.seed)
    check_writable(args.out)
    summary = evaluate(cfg, out=Path(args.out))
    print(
        f"PegInHole-Insertion-v0, bundled PPO policy, 1 mm clearance, ±1 mm offset, "
        f"5 groups x 50 trials, seed {args.seed} (paper Table 4)"
    )
    print(format_table([("PPO, this project", summary)]))
    print(paper_row("PPO, paper Table 4", TABLE_4["PPO"]))
    print(f"figures and summary.json in {args.out}/")
    return 0


def _train(args: argparse.Namespace) -> int:
    spec = task(args.task)
    if args.resume:
        run = Path(args.resume)
        fixed = [f"--{k.replace('_', '-')}" for k in RESUME_FIXED if getattr(args, k, None)]
        if fixed:
            raise ValueError(
                f"--resume continues the run as its config.json records it; {', '.join(fixed)} "
                "cannot change it (only --timesteps extends it): start a new run with --out"
            )
        if not (run / "config.json").is_file():
            raise ValueError(f"--resume {run}: no training run there (config.json is missing)")
        cfg = load_train_config(run / "config.json", parse_assignments(args.set or []))
        if args.timesteps is not None:
            cfg = override(cfg, {"timesteps": args.timesteps})
        out = run
    else:
        changes: dict[str, object] = {}
        for key in ("algo", "seed", "timesteps", "n_envs"):
            value = getattr(args, key)
            if value is not None:
                changes[key] = value
        flags = [f for f in TASK_FLAGS[spec.name] if f[0] in TRAIN_FLAGS[spec.name]]
        env = _env_changes(spec, args, flags)
        changes.update({f"env.{k}": v for k, v in env.items()})
        changes.update(parse_assignments(args.set or []))
        cfg = load_train_config(args.config, changes, task_name=spec.name)
        name = f"{spec.run_prefix}{cfg.algo}_seed{cfg.seed}"
        out = Path(args.out) if args.out else Path("runs") / "train" / name
    command = "peg-in-hole " + " ".join(sys.argv[1:]) if sys.argv else None
    check_writable(out)
    result = train(cfg, out, resume=bool(args.resume), command=command)
    best = result["best_selection"]
    print(
        f"trained {cfg.algo} for {result['num_timesteps']} steps in {result['wall_time_s']:.0f} s"
    )
    if result["num_timesteps"] > cfg.timesteps:
        print(
            f"note: {result['num_timesteps']} steps, not {cfg.timesteps}: the algorithm collects "
            "whole rollouts (PPO: ppo.n_steps per env before each update)"
        )
    if best:
        print(
            f"best on the selection seeds: success {100 * best['success_rate']:.1f}%, "
            f"{best['mean_steps']:.1f} steps, p95 peak force {best['p95_peak_force_n']:.1f} N "
            f"(at {best['num_timesteps']} steps)"
        )
    print(f"run folder: {out} (best/model.zip, curves.png, tb/)")
    return 0


def _bundle(args: argparse.Namespace) -> int:
    command = "peg-in-hole " + " ".join(sys.argv[1:])
    manifest, rows = bundle_run(Path(args.run), args.seed, command, force=args.force)
    print(format_table(rows))
    print(f"bundled into {manifest.parent} ({manifest})")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    spec = SPECS[args.result](args.quick)
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / "reproduce" / (spec.name + ("_quick" if args.quick else ""))
    )
    if args.quick:
        print(
            "--quick: budgets shrunk (12,000 steps per training, 2x10 trials); not the paper's protocol"
        )
    cells = Path(args.cells) if args.cells else Path("runs") / "reproduce"
    check_writable(out)
    check_writable(cells)
    reproduce(spec, out, quick=args.quick, cells_root=cells)
    print((out / f"{spec.name}.md").read_text())
    print(f"table and JSON in {out}/ (cells cached under {cells}/cells/)")
    return 0


def _vision_dataset(args: argparse.Namespace) -> int:
    overrides = parse_assignments(args.set or [])
    check_writable(args.out)
    changes: dict[str, object] = {"task.observation": "force-position", **overrides}
    env = SearchEnv(override(SearchEnvConfig(), changes))
    folder = make_dataset(env, args.n, args.out, seed=args.seed, env_overrides=overrides)
    env.close()
    print(f"{args.n} samples (2 views each, RGB + labels) in {folder}/data.npz, manifest.json")
    return 0


def _vision_train(args: argparse.Namespace) -> int:
    cfg = override(VisionTrainConfig(), parse_assignments(args.set or []))
    if args.epochs is not None:
        cfg = replace(cfg, epochs=args.epochs)
    result = train_unet(args.data, args.out, cfg)
    print(
        f"trained on {result['train_samples']} samples in {result['wall_time_s']:.0f} s; "
        f"held-out split ({result['val_samples']} samples):"
    )
    print(format_scores(result["validation"]))
    print(f"weights: {args.out}")
    return 0


def _vision_evaluate(args: argparse.Namespace) -> int:
    result = evaluate_unet(args.weights, args.data)
    print(
        f"{result['samples']} samples ({result['frames']} frames) of {args.data}, % (mean of peg and hole):"
    )
    print(format_scores(result))
    if args.json:
        write_json(args.json, {"weights": args.weights or "shipped", "data": args.data, **result})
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
    train_p = sub.add_parser("train", help="train a policy with Stable-Baselines3")
    tsub = train_p.add_subparsers(dest="task", required=True)
    for spec in TASKS.values():
        ev = esub.add_parser(spec.name, help=spec.env_id)
        ev.add_argument(
            "--policy",
            default="bundled",
            help=f"{', '.join(spec.policies)} (bundled: the shipped PPO) or a model .zip",
        )
        ev.add_argument("--algo", default="ppo", choices=ALGORITHMS, help="algorithm of a model")
        ev.add_argument(
            "--unnormalized",
            action="store_true",
            help="run a model whose vecnormalize.pkl is missing on raw observations, on purpose",
        )
        ev.add_argument("--groups", type=int, default=5)
        ev.add_argument("--trials", type=int, default=50)
        ev.add_argument("--seed", type=int, default=2024)
        tr = tsub.add_parser(spec.name, help=spec.env_id)
        tr.add_argument("--algo", choices=ALGORITHMS, help="default ppo")
        tr.add_argument("--seed", type=int, help="default 0")
        tr.add_argument("--timesteps", type=int, help="environment steps, all envs together")
        tr.add_argument("--n-envs", type=int, dest="n_envs", help="parallel subprocess envs")
        for flag, _key, kind, choices, text in TASK_FLAGS[spec.name]:
            ev.add_argument(flag, type=kind, choices=choices, dest=_dest(flag), help=text)
            if flag in TRAIN_FLAGS[spec.name]:
                tr.add_argument(flag, type=kind, choices=choices, dest=_dest(flag), help=text)
        for p in (ev, tr):
            p.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
        ev.add_argument("--json", help="also write the summary JSON here")
        ev.add_argument(
            "--out",
            default=f"runs/evaluate{'_' + spec.name if spec.name != 'insertion' else ''}",
            help="folder for figures and summary",
        )
        ev.set_defaults(func=_evaluate)
        tr.add_argument("--config", help="JSON file of config keys")
        tr.add_argument(
            "--out", help=f"run folder (default runs/train/{spec.run_prefix}ALGO_seedN)"
        )
        tr.add_argument(
            "--resume", metavar="DIR", help="continue the run in DIR from its checkpoint"
        )
        tr.set_defaults(func=_train)

    rep = sub.add_parser("reproduce", help="reproduce a table or figure of the paper")
    rep.add_argument("result", choices=tuple(SPECS))
    rep.add_argument("--quick", action="store_true", help="shrunk budgets (about 15 minutes)")
    rep.add_argument(
        "--out", help="folder for the table and figures (default runs/reproduce/RESULT)"
    )
    rep.add_argument(
        "--cells",
        help="folder whose cells/ caches trained cells, shared by every result and by parallel runs "
        "(default runs/reproduce)",
    )
    rep.set_defaults(func=_reproduce)

    vision = sub.add_parser("vision", help="the segmentation network of the search stage")
    vsub = vision.add_subparsers(dest="vision_command", required=True)
    vd = vsub.add_parser("dataset", help="render auto-labelled search states")
    vd.add_argument("--n", type=int, required=True, help="samples (each: both camera views)")
    vd.add_argument("--out", required=True, help="dataset folder")
    vd.add_argument("--seed", type=int, default=0)
    vd.add_argument("--set", action="append", metavar="KEY=VALUE", help="any search env config key")
    vd.set_defaults(func=_vision_dataset)
    vt = vsub.add_parser("train", help="train the U-Net on a dataset folder")
    vt.add_argument("--data", required=True, help="dataset folder")
    vt.add_argument("--out", default="runs/vision/unet.pt", help="weights file")
    vt.add_argument("--epochs", type=int)
    vt.add_argument("--set", action="append", metavar="KEY=VALUE", help="any training config key")
    vt.set_defaults(func=_vision_train)
    ve = vsub.add_parser("evaluate", help="score U-Net weights on a (held-out) dataset folder")
    ve.add_argument("--data", required=True, help="dataset folder")
    ve.add_argument("--weights", help="weights file (default: the shipped weights)")
    ve.add_argument("--json", help="also write the scores here")
    ve.set_defaults(func=_vision_evaluate)

    bundle = sub.add_parser("bundle", help="evaluate a run's selected model and ship it")
    bundle.add_argument("run", help="a finished training run folder")
    bundle.add_argument("--seed", type=int, default=2024, help="evaluation seed (never trained on)")
    bundle.add_argument(
        "--force",
        action="store_true",
        help="ship the model even if it evaluates worse than the policy shipped now",
    )
    bundle.set_defaults(func=_bundle)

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
    except LockBusyError as err:
        print(f"busy: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # a file the command had to read or write
        print(f"error: {err.strerror or err}: {err.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: finished results and the last checkpoint are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
