"""The ``peg-in-hole`` command: parses arguments into configs and calls library functions
(:mod:`~peg_in_hole.cli.commands`, :mod:`~peg_in_hole.cli.tools`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from peg_in_hole.agents.algorithms import ALGORITHMS
from peg_in_hole.cli import commands, deploy, tools
from peg_in_hole.cli.flags import TASK_FLAGS, TRAIN_FLAGS, add_randomize_flags, dest
from peg_in_hole.envs.registry import TASKS
from peg_in_hole.experiments.archive import ARCHIVE
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.locks import LockBusyError
from peg_in_hole.rewards import T_NORMS, TABLE_1_DY_WIDTH_MM
from peg_in_hole.systems import DEFAULT_SYSTEM, SYSTEMS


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
        p.set_defaults(func=tools.rewards_surfaces)

    demo = sub.add_parser(
        "demo", help="the whole assembly with the shipped policies, 5x50, figures and videos"
    )
    demo.add_argument("--out", default="runs/demo", help="folder for figures and summaries")
    demo.add_argument("--seed", type=int, default=2024, help="seed of the trials' starts")
    demo.add_argument(
        "--system",
        action="append",
        choices=tuple(SYSTEMS),
        help="a system to run (repeatable; default: robust and paper side by side)",
    )
    demo.add_argument(
        "--videos-only",
        action="store_true",
        help="write only the robust system's two videos (nominal, ±10° tilt) into --out",
    )
    demo.set_defaults(func=commands.demo_command)

    reference = sub.add_parser(
        "config-reference", help="write the configuration reference (every key of every task)"
    )
    reference.add_argument("--out", default="docs/configuration", help="folder of the pages")
    reference.add_argument(
        "--check", action="store_true", help="write nothing; exit 1 if a page is not current"
    )
    reference.set_defaults(func=tools.config_reference)

    report = sub.add_parser(
        "report", help="the results site from results/, or the README's headline table"
    )
    report.add_argument("--out", default="runs/report", help="folder of the site's pages")
    report.add_argument("--results", default="results", help="the committed results folder")
    report.add_argument(
        "--readme", help="write the headline table into this README instead of the site"
    )
    report.add_argument(
        "--check", action="store_true", help="with --readme: write nothing; exit 1 if stale"
    )
    report.set_defaults(func=tools.report)

    view = sub.add_parser("view", help="MuJoCo's viewer on live assemblies (needs a display)")
    view.add_argument("--policy", default="bundled", help="an assembly policy (A+B: per stage)")
    view.add_argument("--seed", type=int, default=0, help="seed of the first assembly's start")
    view.add_argument("--system", default=DEFAULT_SYSTEM, choices=tuple(SYSTEMS))
    view.set_defaults(func=commands.view_command)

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
        ev.add_argument(
            "--system",
            default=DEFAULT_SYSTEM,
            choices=tuple(SYSTEMS),
            help="the method: robust (touch-off, sensor zero, walk by feel, hand-off origin; "
            "the default) or paper (the paper's nominal method); docs/systems.md",
        )
        ev.add_argument("--groups", type=int, default=5)
        ev.add_argument("--trials", type=int, default=50)
        ev.add_argument("--seed", type=int, default=2024)
        tr = tsub.add_parser(spec.name, help=spec.env_id)
        tr.add_argument(
            "--system",
            choices=tuple(SYSTEMS),
            help="the method the policy learns inside (default robust; a --config file's own)",
        )
        tr.add_argument("--algo", choices=ALGORITHMS, help="default ppo")
        tr.add_argument("--seed", type=int, help="default 0")
        tr.add_argument("--timesteps", type=int, help="environment steps, all envs together")
        tr.add_argument("--n-envs", type=int, dest="n_envs", help="parallel subprocess envs")
        for flag, _key, kind, choices, text in TASK_FLAGS[spec.name]:
            ev.add_argument(flag, type=kind, choices=choices, dest=dest(flag), help=text)
            if flag in TRAIN_FLAGS[spec.name]:
                tr.add_argument(flag, type=kind, choices=choices, dest=dest(flag), help=text)
        for p in (ev, tr):
            add_randomize_flags(p)
            p.add_argument("--set", action="append", metavar="KEY=VALUE", help="any config key")
        tr.add_argument(
            "--init-from",
            dest="init_from",
            metavar="bundled|RUN",
            help="start from a trained policy's weights and normalizer (transfer learning)",
        )
        ev.add_argument("--json", help="also write the summary JSON here")
        ev.add_argument("--video", metavar="FILE.mp4", help="record chosen trials into this video")
        ev.add_argument(
            "--video-trials",
            default="0",
            help="the trials --video records, 0-based, comma-separated (default 0)",
        )
        ev.add_argument(
            "--out",
            default=f"runs/evaluate{'_' + spec.name if spec.name != 'insertion' else ''}",
            help="folder for figures and summary",
        )
        ev.set_defaults(func=commands.evaluate_command)
        tr.add_argument("--config", help="JSON file of config keys")
        tr.add_argument(
            "--out", help=f"run folder (default runs/train/{spec.run_prefix}ALGO_seedN)"
        )
        tr.add_argument(
            "--resume", metavar="DIR", help="continue the run in DIR from its checkpoint"
        )
        tr.set_defaults(func=commands.train_command)

    tune = sub.add_parser(
        "tune", help="tune an algorithm's hyperparameters with Optuna on an equal budget"
    )
    tune.add_argument("task", choices=tuple(TASKS), help="the task trained")
    tune.add_argument(
        "--system",
        default=DEFAULT_SYSTEM,
        choices=tuple(SYSTEMS),
        help="the method every trial learns inside (default robust; Table 4's studies: paper)",
    )
    tune.add_argument("--algo", default="ppo", choices=ALGORITHMS)
    tune.add_argument("--trials", type=int, default=20, help="configurations tried (default 20)")
    tune.add_argument(
        "--timesteps", type=int, default=20_000, help="steps each configuration trains for"
    )
    tune.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    tune.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="a TrainConfig key every trial starts from (n_envs=1, env.scene...)",
    )
    tune.add_argument("--out", help="study folder (default runs/tune/TASK_ALGO); resumes there")
    tune.add_argument(
        "--amend",
        action="append",
        metavar="KEY=VALUE",
        help="after the study, train its chosen trial again with KEY=VALUE added (same seed and "
        "budget); it becomes the chosen one only if it scores higher",
    )
    tune.add_argument(
        "--save-best",
        metavar="FILE",
        help="also write the best configuration, its scores and this command to FILE "
        "(the tables read peg_in_hole/experiments/tuned/TASK_ALGO.json)",
    )
    tune.add_argument("--report", metavar="FILE", help="also write the study as Markdown to FILE")
    tune.set_defaults(func=commands.tune_command)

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
    rep.add_argument(
        "--backend",
        default="local",
        help="where the cells are computed: local (this process, the default) or ray (one Ray "
        "task of one CPU per cell, the same cache)",
    )
    rep.add_argument(
        "--address",
        help="with --backend ray: a running Ray cluster (ray start --head prints it; auto: the "
        "local one); default: start a local one on 127.0.0.1",
    )
    rep.add_argument(
        "--archive",
        help=f"folder of the committed record of finished cells, restored from before training and "
        f"added to after (default: the repository's {ARCHIVE}, from any working folder; none: "
        "neither; a --quick run never adds)",
    )
    rep.set_defaults(func=commands.reproduce_command)

    vision = sub.add_parser("vision", help="the segmentation network of the search stage")
    vsub = vision.add_subparsers(dest="vision_command", required=True)
    vd = vsub.add_parser("dataset", help="render auto-labelled search states")
    vd.add_argument("--n", type=int, required=True, help="samples (each: both camera views)")
    vd.add_argument("--out", required=True, help="dataset folder")
    vd.add_argument("--seed", type=int, default=0)
    vd.add_argument("--set", action="append", metavar="KEY=VALUE", help="any search env config key")
    vd.add_argument(
        "--realism",
        action="store_true",
        help="frames as a real camera sees them: noise, blur, exposure, colour (vision/realism.py)",
    )
    vd.set_defaults(func=tools.vision_dataset)
    vt = vsub.add_parser("train", help="train the U-Net on a dataset folder")
    vt.add_argument("--data", required=True, help="dataset folder")
    vt.add_argument("--out", default="runs/vision/unet.pt", help="weights file")
    vt.add_argument("--epochs", type=int)
    vt.add_argument("--set", action="append", metavar="KEY=VALUE", help="any training config key")
    vt.set_defaults(func=tools.vision_train)
    ve = vsub.add_parser("evaluate", help="score U-Net weights on a (held-out) dataset folder")
    ve.add_argument("--data", required=True, help="dataset folder")
    ve.add_argument("--weights", help="weights file (default: the shipped weights)")
    ve.add_argument("--json", help="also write the scores here")
    ve.set_defaults(func=tools.vision_evaluate)

    bundle = sub.add_parser("bundle", help="evaluate a run's selected model and ship it")
    bundle.add_argument("run", help="a finished training run folder")
    bundle.add_argument("--seed", type=int, default=2024, help="evaluation seed (never trained on)")
    bundle.add_argument(
        "--as",
        dest="name",
        help="ship it as the task's named policy NAME (e.g. robust) instead of as bundled",
    )
    bundle.add_argument(
        "--force",
        action="store_true",
        help="ship the model even if it evaluates worse than the policy shipped now",
    )
    bundle.set_defaults(func=commands.bundle_command)

    deploy.add_parsers(sub)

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
