"""Training cost of the robust insertion policy, then its 5×50 evaluations.

    python benchmarks/train_robust.py [--out runs/robust/bench] [--fresh]
    python benchmarks/train_robust.py --policy bundled      # another policy on the same cases
    python benchmarks/train_robust.py --policy zero --feel-search   # the cases felt for first
    python benchmarks/train_robust.py --policy zero --feel-search --set scene.contact.ccd_tolerance=1e-10

Trains the spec ``peg_in_hole.experiments.robustness.ROBUST_TRAINING`` (from the shipped
nominal policy, domain randomization on, a clearance drawn in 0.1-1.0 mm per episode) into
``--out`` (a run there resumes; ``--fresh`` starts over), then evaluates the selected model on
5 groups × 50 trials of seed 2024 (never used in training or model selection): the nominal case
with nothing randomized, and the cylinder at 1.0, 0.5, 0.3 and 0.1 mm with randomization on.
Prints the training's wall time (all its segments, from the run's own clock), its environment
steps and each evaluation. Target (issue 15): <= 60 minutes of wall time on this 2-core machine,
the transfer from the nominal policy counted. ``--feel-search`` runs every evaluation with the
search by feel before the first step (``task.feel_after=0``, peg_in_hole/control/feel.py);
``--set KEY=VALUE`` adds env keys to every evaluation (the contacts solved to 1e-10 m above).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path
from typing import Any

from peg_in_hole.agents.training import default_train_config, train
from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.insertion import InsertionEnvConfig
from peg_in_hole.experiments.protocol import EvalConfig, evaluate, format_table
from peg_in_hole.experiments.robustness import ROBUST_TRAINING
from peg_in_hole.io import read_json
from peg_in_hole.sim.randomize import randomize_keys

CASES: dict[str, dict[str, Any]] = {
    "nominal (nothing randomized)": {},
    **{
        f"cylinder {c} mm, randomized": {**randomize_keys(), "scene.hole.clearance_mm": c}
        for c in (1.0, 0.5, 0.3, 0.1)
    },
}
"""The evaluations of the trained policy."""


def evaluate_cases(
    policy: str, feel_search: bool = False, extra: dict[str, Any] | None = None
) -> list[tuple[str, dict[str, Any]]]:
    """The insertion ``policy`` on every case, 5x50 of seed 2024; with ``feel_search``, each
    episode feels for the mouth first (``task.feel_after=0``); ``extra``: env keys for all."""
    rows = []
    for label, keys in CASES.items():
        walk = 0 if feel_search else None
        env = override(InsertionEnvConfig(), {**keys, "task.feel_after": walk, **(extra or {})})
        rows.append(
            (label, evaluate(EvalConfig(policy=policy, seed=2024, env=env), progress=False))
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs/robust/bench")
    parser.add_argument("--fresh", action="store_true", help="delete --out and train anew")
    parser.add_argument(
        "--policy", help="evaluate this policy (a name or a model .zip) instead; no training"
    )
    parser.add_argument(
        "--feel-search",
        action="store_true",
        help="feel for the mouth before each episode (task.feel_after=0) in the evaluations",
    )
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="an env key, every case"
    )
    args = parser.parse_args()
    try:
        extra: dict[str, Any] = dict(parse_assignments(args.set))
        checked = override(InsertionEnvConfig(), extra)
        checked.scene.validate()
        checked.task.validate()
    except ValueError as err:
        parser.error(str(err))
    if args.policy:
        print(format_table(evaluate_cases(args.policy, args.feel_search, extra)))
        return
    out = Path(args.out)
    if args.fresh and out.exists():
        shutil.rmtree(out)
    cfg = override(default_train_config("insertion"), ROBUST_TRAINING)
    resume = (out / "config.json").is_file()
    if (
        not (out / "result.json").is_file()
        or read_json(out / "result.json")["num_timesteps"] < cfg.timesteps
    ):
        train(cfg, out, resume=resume, command="benchmarks/train_robust.py")
    result = read_json(out / "result.json")
    print(format_table(evaluate_cases(str(out / "best" / "model.zip"), args.feel_search, extra)))
    wall = float(result["wall_time_s"])
    best = result["best_selection"]
    print(
        f"training wall time: {wall:.0f} s ({wall / 60:.1f} min) for {result['num_timesteps']} "
        f"env steps (target <= 60 min); selected at {best['num_timesteps']} steps "
        f"({100 * best['success_rate']:.1f}% on the selection seeds)"
    )


if __name__ == "__main__":
    main()
