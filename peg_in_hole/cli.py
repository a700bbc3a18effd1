"""The ``peg-in-hole`` command: parses arguments into configs and calls library functions."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.insertion import InsertionEnvConfig
from peg_in_hole.envs.search import MASK_SOURCES, OBS_MODES, SearchEnvConfig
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


def _evaluate_search(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.evaluate import format_table
    from peg_in_hole.experiments.search_eval import SearchEvalConfig, evaluate_search

    changes: dict[str, object] = {}
    for key, name in (
        ("task.observation", "observation"),
        ("task.masks", "masks"),
        ("task.offset_x_mm", "offset_x"),
        ("task.offset_y_mm", "offset_y"),
        ("task.max_steps", "max_steps"),
    ):
        value = getattr(args, name)
        if value is not None:
            changes[key] = value
    if args.policy == "bundled" and args.masks is None:
        changes["task.masks"] = "unet"  # the shipped policy sees the U-Net's masks
    changes.update(parse_assignments(args.set or []))
    cfg = SearchEvalConfig(
        policy=args.policy,
        groups=args.groups,
        trials=args.trials,
        seed=args.seed,
        env=override(SearchEnvConfig(), changes),
    )
    cfg.validate()
    summary = evaluate_search(cfg, out=Path(args.out), json_path=args.json)
    print(
        format_table([(f"search {Path(args.policy).stem} ({cfg.env.task.observation})", summary)])
    )
    det = summary["detector"]
    print(
        f"range violations {summary['range_violations']}; detector: {det['fired']} fired, "
        f"precision {det['precision']}, recall {det['recall']} over {det['episodes']} episodes"
    )
    print(f"figures and summary.json in {args.out}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.evaluate import EvalConfig, evaluate, format_table
    from peg_in_hole.experiments.paper import TABLE_4, paper_row

    cfg = EvalConfig(policy="bundled", seed=args.seed)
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
    from peg_in_hole.agents.training import load_train_config, train

    if args.resume:
        run = Path(args.resume)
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
        for key, name in (("env.task.observation", "observation"), ("env.task.masks", "masks")):
            value = getattr(args, name, None)
            if value is not None:
                changes[key] = value
        changes.update(parse_assignments(args.set or []))
        cfg = load_train_config(args.config, changes, task=args.task)
        name = (
            f"{cfg.algo}_seed{cfg.seed}"
            if args.task == "insertion"
            else f"search_{cfg.algo}_seed{cfg.seed}"
        )
        out = Path(args.out) if args.out else Path("runs") / "train" / name
    command = "peg-in-hole " + " ".join(sys.argv[1:]) if sys.argv else None
    result = train(cfg, out, resume=bool(args.resume), command=command)
    best = result["best_selection"]
    print(
        f"trained {cfg.algo} for {result['num_timesteps']} steps in {result['wall_time_s']:.0f} s"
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
    import json

    from peg_in_hole.agents.bundle import bundle_policy
    from peg_in_hole.experiments.evaluate import EvalConfig, evaluate, format_table
    from peg_in_hole.experiments.policies import BUNDLED

    run = Path(args.run)
    config_file = run / "config.json"
    if not config_file.is_file():
        raise ValueError(f"{config_file} is missing: is {run} a training run folder?")
    task = json.loads(config_file.read_text()).get("task", "insertion")
    command = "peg-in-hole " + " ".join(sys.argv[1:])
    if task == "search":
        from peg_in_hole.experiments.search_eval import BUNDLED_SEARCH, bundle_search

        manifest, rows = bundle_search(run, BUNDLED_SEARCH.parent, args.seed, command)
        print(format_table(rows))
        print(f"bundled into {BUNDLED_SEARCH.parent} ({manifest})")
        return 0
    cfg = EvalConfig(policy=str(run / "best" / "model.zip"), seed=args.seed)
    summary = evaluate(cfg, out=run / "bundle_eval")
    print(format_table([(f"{run.name} best", summary)]))
    manifest = bundle_policy(run, BUNDLED.parent, summary, command)
    print(f"bundled into {BUNDLED.parent} ({manifest})")
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    from peg_in_hole.experiments.runner import reproduce
    from peg_in_hole.experiments.specs import SPECS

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
    reproduce(spec, out, quick=args.quick, cells_root=cells)
    print((out / f"{spec.name}.md").read_text())
    print(f"table and JSON in {out}/ (cells cached under {cells}/cells/)")
    return 0


def _vision_dataset(args: argparse.Namespace) -> int:
    from peg_in_hole.vision.dataset import make_dataset

    folder = make_dataset(
        args.n, args.out, seed=args.seed, env_overrides=parse_assignments(args.set or [])
    )
    print(f"{args.n} samples (2 views each, RGB + labels) in {folder}/data.npz, manifest.json")
    return 0


def _vision_train(args: argparse.Namespace) -> int:
    from peg_in_hole.vision.training import VisionTrainConfig, format_scores, train_unet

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
    from peg_in_hole.io import write_json
    from peg_in_hole.vision.training import evaluate_unet, format_scores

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
    ins = esub.add_parser("insertion", help="PegInHole-Insertion-v0")
    ins.add_argument(
        "--policy",
        default="bundled",
        help="bundled (the shipped PPO), zero, scripted, impedance or a model .zip",
    )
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
    se = esub.add_parser("search", help="PegInHole-Search-v0")
    se.add_argument("--policy", default="bundled", help="bundled, spiral, zero or a model .zip")
    se.add_argument("--groups", type=int, default=5)
    se.add_argument("--trials", type=int, default=50)
    se.add_argument("--seed", type=int, default=2024)
    se.add_argument("--observation", choices=OBS_MODES, help="observation mode of the env")
    se.add_argument(
        "--masks",
        choices=MASK_SOURCES,
        help="where the masks come from (default: unet for the bundled policy, else ground-truth)",
    )
    se.add_argument("--offset-x", type=float, dest="offset_x", help="start offset range on x, mm")
    se.add_argument("--offset-y", type=float, dest="offset_y", help="start offset range on y, mm")
    se.add_argument("--max-steps", type=int, dest="max_steps", help="step limit")
    se.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
    se.add_argument("--json", help="also write the summary JSON here")
    se.add_argument("--out", default="runs/evaluate_search", help="folder for figures and summary")
    se.set_defaults(func=_evaluate_search)

    train = sub.add_parser("train", help="train a policy with Stable-Baselines3")
    tsub = train.add_subparsers(dest="task", required=True)
    tr = tsub.add_parser("insertion", help="PegInHole-Insertion-v0")
    tr.add_argument("--algo", choices=ALGORITHMS, help="default ppo")
    tr.add_argument("--seed", type=int, help="default 0")
    tr.add_argument("--timesteps", type=int, help="environment steps, all envs together")
    tr.add_argument("--n-envs", type=int, dest="n_envs", help="parallel subprocess envs")
    tr.add_argument("--config", help="JSON file of config keys")
    tr.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
    tr.add_argument("--out", help="run folder (default runs/train/ALGO_seedN)")
    tr.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    tr.set_defaults(func=_train)
    ts = tsub.add_parser("search", help="PegInHole-Search-v0")
    ts.add_argument("--algo", choices=ALGORITHMS, help="default ppo")
    ts.add_argument("--seed", type=int, help="default 0")
    ts.add_argument("--timesteps", type=int, help="environment steps, all envs together")
    ts.add_argument("--n-envs", type=int, dest="n_envs", help="parallel subprocess envs")
    ts.add_argument("--observation", choices=OBS_MODES, help="default tri-modal")
    ts.add_argument("--masks", choices=MASK_SOURCES, help="default ground-truth")
    ts.add_argument("--config", help="JSON file of config keys")
    ts.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
    ts.add_argument("--out", help="run folder (default runs/train/search_ALGO_seedN)")
    ts.add_argument("--resume", metavar="DIR", help="continue the run in DIR from its checkpoint")
    ts.set_defaults(func=_train)

    rep = sub.add_parser("reproduce", help="reproduce a table or figure of the paper")
    rep.add_argument("result", choices=("table4", "fig15", "table5", "table11"))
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
    except KeyboardInterrupt:
        print("interrupted: finished results and the last checkpoint are kept", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
