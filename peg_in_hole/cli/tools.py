"""Commands around the method: reward surfaces and the segmentation network."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.reference import pages
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.experiments import headline, site
from peg_in_hole.experiments.reward_surfaces import format_surface, plot_surface, reward_surfaces
from peg_in_hole.io import check_writable, write_json, write_text
from peg_in_hole.rewards import InsertionRewardConfig, SearchRewardConfig
from peg_in_hole.vision.dataset import make_dataset
from peg_in_hole.vision.realism import REALISTIC
from peg_in_hole.vision.training import (
    VisionTrainConfig,
    evaluate_unet,
    format_scores,
    train_unet,
)


def rewards_surfaces(args: argparse.Namespace) -> int:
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


def vision_dataset(args: argparse.Namespace) -> int:
    overrides = parse_assignments(args.set or [])
    check_writable(args.out)
    changes: dict[str, object] = {"task.observation": "force-position", **overrides}
    env = SearchEnv(override(SearchEnvConfig(), changes))
    realism = REALISTIC if args.realism else None
    folder = make_dataset(
        env, args.n, args.out, seed=args.seed, env_overrides=overrides, realism=realism
    )
    env.close()
    print(f"{args.n} samples (2 views each, RGB + labels) in {folder}/data.npz, manifest.json")
    return 0


def vision_train(args: argparse.Namespace) -> int:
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


def vision_evaluate(args: argparse.Namespace) -> int:
    result = evaluate_unet(args.weights, args.data)
    print(
        f"{result['samples']} samples ({result['frames']} frames) of {args.data}, % (mean of peg and hole):"
    )
    print(format_scores(result))
    if args.json:
        write_json(args.json, {"weights": args.weights or "shipped", "data": args.data, **result})
    return 0


def config_reference(args: argparse.Namespace) -> int:
    """Write the configuration reference pages, or with ``--check`` say which are stale."""
    out = Path(args.out)
    made = pages()
    if args.check:
        stale = [
            n
            for n, text in made.items()
            if not (out / n).is_file() or (out / n).read_text() != text
        ]
        for name in stale:
            print(f"{out / name} is not current: run peg-in-hole config-reference --out {out}")
        return 1 if stale else 0
    check_writable(out)
    for name, text in made.items():
        print(write_text(out / name, text))
    return 0


def report(args: argparse.Namespace) -> int:
    """Build the results site, or write (``--check``: compare) the README's headline table."""
    if args.check and not args.readme:
        raise ValueError("--check needs --readme FILE: the site is always written afresh")
    if args.readme:
        readme = Path(args.readme)
        text = readme.read_text()
        made = headline.with_table(text, headline.table(Path(args.results).parent))
        if args.check:
            if made != text:
                print(
                    f"{readme}'s headline table is not current: run peg-in-hole report --readme {readme}"
                )
                return 1
            return 0
        print(write_text(readme, made))
        return 0
    pages = site.build(args.results, args.out)
    print(f"{len(pages)} pages in {args.out}/: open {Path(args.out) / 'index.html'}")
    return 0
