"""The commands of the method: evaluate, train, bundle, reproduce, demo."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from peg_in_hole.agents.amend import amend
from peg_in_hole.agents.environments import make_env
from peg_in_hole.agents.policies import make_policy
from peg_in_hole.agents.training import load_train_config, train
from peg_in_hole.agents.tuning import TuneConfig, format_study, save_best, tune
from peg_in_hole.cli.flags import (
    RESUME_FIXED,
    TASK_FLAGS,
    TRAIN_FLAGS,
    env_changes,
    randomize_changes,
)
from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.registry import system_config, task
from peg_in_hole.experiments.archive import resolve_archive
from peg_in_hole.experiments.backends import check_backend
from peg_in_hole.experiments.bundling import bundle_run
from peg_in_hole.experiments.conditions import NAME as CONDITIONS
from peg_in_hole.experiments.conditions import reproduce_conditions
from peg_in_hole.experiments.protocol import EvalConfig, evaluate, format_table, record_trial
from peg_in_hole.experiments.runner import reproduce
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.experiments.table6 import assembly_lines, format_table6
from peg_in_hole.io import check_writable, read_json, write_text
from peg_in_hole.systems import DEFAULT_SYSTEM
from peg_in_hole.systems import system as get_system


def evaluate_command(args: argparse.Namespace) -> int:
    spec = task(args.task)
    changes = {**env_changes(spec, args, TASK_FLAGS[spec.name]), **randomize_changes(args)}
    changes.update(parse_assignments(args.set or []))
    # the system's skills, then what the shipped (search) policies run with, then the user's
    bundled = args.policy in ("bundled", *spec.shipped) or args.policy.startswith("bundled+")
    cfg = EvalConfig(
        task=spec.name,
        policy=args.policy,
        algo=args.algo,
        groups=args.groups,
        trials=args.trials,
        seed=args.seed,
        env=system_config(spec.name, args.system, changes, bundled),
        unnormalized=args.unnormalized,
    )
    cfg.validate()
    check_writable(args.out, args.json)
    check_writable(None, args.video)
    summary = evaluate(
        cfg,
        out=Path(args.out),
        json_path=args.json,
        video=args.video,
        video_trials=_trial_list(args.video_trials),
    )
    label = f"{spec.label_prefix}{Path(args.policy).stem}"
    print(format_table([(label, summary)]))
    if "table6" in summary:
        print(format_table6([(args.policy, summary)]))
        print("\n".join(assembly_lines(args.policy, summary)))
    if args.video:
        print(f"video: {args.video}")
    if "detector" in summary:
        det = summary["detector"]
        print(
            f"range violations {summary['range_violations']}; detector: {det['fired']} fired, "
            f"precision {det['precision']}, recall {det['recall']} over {det['episodes']} episodes"
        )
    print(f"figures and summary.json in {args.out}")
    return 0


def _trial_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise ValueError(
            f"--video-trials must be trial numbers separated by commas (0-based), got {text!r}"
        ) from None


TILT10 = argparse.Namespace(randomize=True, tilt_range=10.0)
"""The demo's second scenario, as ``--randomize --tilt-range 10`` set it: the default
randomization and the hole's axis tilted within ±10°, unknown to the robot."""
SYSTEM_VIDEOS = {"robust_nominal.mp4": None, "robust_tilt10.mp4": TILT10}
"""The committed videos of the robust system (results/systems/): file → scenario flags."""


def _scenario_config(system: str, seed: int, flags: argparse.Namespace | None) -> EvalConfig:
    changes = {} if flags is None else randomize_changes(flags)
    return EvalConfig(task="assembly", seed=seed, env=system_config("assembly", system, changes))


def system_videos(folder: str | Path = "results/systems", seed: int = 2026) -> list[Path]:
    """Trial 0 of the robust system's assembly (seed ``seed``) recorded nominal and under a
    ±10° tilt (:data:`SYSTEM_VIDEOS`) into ``folder``; returns the files. ``peg-in-hole demo
    --videos-only --seed 2026 --out results/systems`` writes the committed ones."""
    out = []
    for name, flags in SYSTEM_VIDEOS.items():
        cfg = _scenario_config(DEFAULT_SYSTEM, seed, flags)
        record_trial(cfg, Path(folder) / name)
        out.append(Path(folder) / name)
    return out


def demo_command(args: argparse.Namespace) -> int:
    systems = tuple(dict.fromkeys(args.system or (DEFAULT_SYSTEM, "paper")))
    out = Path(args.out)
    check_writable(out)
    if args.videos_only:
        made = system_videos(out, seed=args.seed)
        print("\n".join(str(path) for path in made))
        return 0
    rows, videos = [], []
    for name in systems:
        cfg = _scenario_config(name, args.seed, None)
        folder = out / name
        videos.append(folder / "assembly.mp4")
        rows.append((name, evaluate(cfg, out=folder, video=videos[-1])))
        if name == DEFAULT_SYSTEM:  # its first trial again, the hole tilted
            videos.append(folder / "assembly_tilt10.mp4")
            record_trial(_scenario_config(name, args.seed, TILT10), videos[-1])
    print(
        "PegInHole-Assembly (v1: robust, v0: paper): the shipped search policy (U-Net masks) "
        "hands over to the shipped insertion policy in one episode; 5 groups x 50 trials, seed "
        f"{args.seed} (paper Table 6), "
        f"per system ({', '.join(systems)}; docs/systems.md)"
    )
    print(format_table6(rows))
    for name, summary in rows:
        print("\n".join(assembly_lines(name, summary)))
    print(f"figures and summary.json per system in {out}/")
    print("videos of trial 1.1 at the physics ticks (the robust one also with the hole tilted):")
    print("\n".join(f"  {path}" for path in videos))
    return 0


def train_command(args: argparse.Namespace) -> int:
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
        record = read_json(run / "config.json", "run record")
        trained = record.get("task", "insertion") if isinstance(record, dict) else None
        if trained != spec.name:
            raise ValueError(
                f"--resume {run}: the run trains the {trained} task, not the {spec.name} task; "
                f"resume it with: peg-in-hole train {trained} --resume {run}"
            )
        cfg = load_train_config(
            run / "config.json", parse_assignments(args.set or []), task_name=spec.name
        )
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
        if args.config is not None and args.system is not None:
            raise ValueError("--config holds the whole method: give it or --system, not both")
        # the system's skills (robust unless a --config file says it all), then the user's
        system = () if args.config else get_system(args.system or DEFAULT_SYSTEM).keys(spec.name)
        env = {**dict(system), **env_changes(spec, args, flags), **randomize_changes(args)}
        changes.update({f"env.{k}": v for k, v in env.items()})
        if args.init_from:
            changes["init_from"] = args.init_from
        changes.update(parse_assignments(args.set or []))
        cfg = load_train_config(args.config, changes, task_name=spec.name)
        name = f"{spec.run_prefix}{cfg.algo}_seed{cfg.seed}"
        out = Path(args.out) if args.out else Path("runs") / "train" / name
    command = "peg-in-hole " + " ".join(sys.argv[1:]) if sys.argv else None
    cfg.validate()  # before the run folder is made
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


def bundle_command(args: argparse.Namespace) -> int:
    command = "peg-in-hole " + " ".join(sys.argv[1:])
    manifest, rows = bundle_run(
        Path(args.run), args.seed, command, force=args.force, shipped_as=args.name
    )
    print(format_table(rows))
    print(f"bundled into {manifest.parent} ({manifest})")
    return 0


def tune_command(args: argparse.Namespace) -> int:
    cfg = TuneConfig(
        task=args.task,
        system=args.system,
        algo=args.algo,
        trials=args.trials,
        timesteps=args.timesteps,
        seed=args.seed,
        base=parse_assignments(args.set or []),
    )
    cfg.validate()
    out = Path(args.out) if args.out else Path("runs") / "tune" / f"{args.task}_{args.algo}"
    check_writable(out)
    for path in (args.save_best, args.report):  # refused now, not after the study's hours
        if path:
            check_writable(Path(path).parent)
    report = tune(cfg, out, progress=True)
    amendments = parse_assignments(args.amend or [])
    if amendments:
        report = amend(cfg, out, report, amendments, progress=True)
        kept = "kept" if report["amendment"]["kept"] else "not kept (it did not score higher)"
        print(f"amended trial {report['amendment']['of_trial']} with {amendments}: {kept}")
    best = report["best"]
    print(
        f"{args.algo} on {args.task}: {len(report['all'])} trials of {cfg.timesteps} steps, "
        f"{report['wall_s']:.0f} s of training"
    )
    if best is not None:
        changes = " ".join(f"--set {k}={v}" for k, v in (best["changes"] or {}).items())
        print(f"best: trial {best['number']}, success {100 * best['success']:.1f}%: {changes}")
    print(f"every trial in {out / 'tuning.json'} (study {out / 'study.db'})")
    sets = "".join(f" --set {k}={v}" for k, v in cfg.base.items())
    command = (
        f"peg-in-hole tune {cfg.task} --algo {cfg.algo} --trials {cfg.trials} "
        f"--timesteps {cfg.timesteps} --seed {cfg.seed}{sets} --out {out}"
        + "".join(f" --amend {a}" for a in args.amend or [])
    )
    if args.save_best:
        print(f"best configuration in {save_best(report, args.save_best, command)}")
    if args.report:
        print(f"the study as Markdown in {write_text(args.report, format_study(report, command))}")
    return 0


def reproduce_command(args: argparse.Namespace) -> int:
    check_backend(args.backend, args.address)  # before anything is built or written
    spec = SPECS[args.result](args.quick)
    out = (
        Path(args.out)
        if args.out
        else Path("runs") / "reproduce" / (spec.name + ("_quick" if args.quick else ""))
    )
    if args.quick:
        budgets = sorted({f"{c.groups}x{c.trials}" for c in spec.cells})
        trained = any(c.train is not None for c in spec.cells)
        print(
            f"--quick: budgets shrunk ({'12,000 steps per training, ' if trained else ''}"
            f"{', '.join(budgets)} trials a cell); not the paper's protocol"
        )
    cells = Path(args.cells) if args.cells else Path("runs") / "reproduce"
    # A quick run's cells are not results: they are cached, never archived.
    archive = None if args.quick else resolve_archive(args.archive)
    check_writable(out)
    check_writable(cells)
    check_writable(archive)
    # the conditions table reports the cells its env refuses and runs the rest
    run = reproduce_conditions if spec.name == CONDITIONS else reproduce
    report = run(
        spec,
        out,
        quick=args.quick,
        cells_root=cells,
        backend=args.backend,
        address=args.address,
        archive=archive,
    )
    print((out / f"{spec.name}.md").read_text())
    kept = "" if archive is None else f"; finished cells recorded in {archive}/"
    print(f"table and JSON in {out}/ (cells cached under {cells}/cells/{kept})")
    if again := sum(c["restored"] for c in report["cells"]):
        print(
            f"{again} of {len(report['cells'])} cells were read from the record of finished "
            "cells, not computed here: --archive none with a fresh --cells folder computes them"
        )
    return 0


VIEW_STEP_S = 0.125
"""Wall time per policy step in the viewer: simulated time."""


def view_command(args: argparse.Namespace) -> int:
    """MuJoCo's interactive viewer on live assemblies, paced at simulated time."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print(
            "no display here ($DISPLAY and $WAYLAND_DISPLAY are unset): the viewer needs a screen; "
            "record one instead with: peg-in-hole evaluate assembly --video FILE.mp4",
            file=sys.stderr,
        )
        return 1
    import mujoco.viewer  # needs a display: only here

    spec = task("assembly")
    env = make_env(system_config(spec.name, args.system))
    policy = make_policy(spec, args.policy, env)
    seed = args.seed
    with mujoco.viewer.launch_passive(env.model, env.data) as viewer:
        while viewer.is_running():
            obs, _ = env.reset(seed=seed)
            policy.reset()
            done = False
            while not done and viewer.is_running():
                began = time.monotonic()
                obs, _, terminated, truncated, info = env.step(policy.act(obs))
                done = terminated or truncated
                viewer.sync()
                time.sleep(max(0.0, VIEW_STEP_S - (time.monotonic() - began)))
            print(
                f"seed {seed}: {'success' if info['is_success'] else 'failure'} in "
                f"{info['steps']} steps"
            )
            seed += 1
    env.close()
    return 0
