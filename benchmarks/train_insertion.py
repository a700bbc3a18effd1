"""Training cost: PPO from scratch on PegInHole-Insertion-v0, then the 5×50 evaluation.

    python benchmarks/train_insertion.py [--timesteps 120000] [--seed 5] [--out runs/bench_train]

Prints the wall time of training, the environment steps, and the success of the selected model
on the evaluation protocol (seed 2024, never used in training or model selection). Target
(issue 4): >= 98% success within 10 minutes of wall time on this 2-core machine.
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from peg_in_hole.agents import TrainConfig, train
from peg_in_hole.config import override
from peg_in_hole.experiments.protocol import EvalConfig, evaluate, format_table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=120_000)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--out", default="runs/bench_train")
    args = parser.parse_args()
    out = Path(args.out)
    if out.exists():
        shutil.rmtree(out)
    cfg = override(TrainConfig(), {"timesteps": args.timesteps, "seed": args.seed})
    start = time.perf_counter()
    result = train(cfg, out, progress=True, command="benchmarks/train_insertion.py")
    wall = time.perf_counter() - start
    summary = evaluate(
        EvalConfig(policy=str(out / "best" / "model.zip"), seed=2024), out=out / "eval"
    )
    print(format_table([(f"PPO seed {args.seed}, {result['num_timesteps']} steps", summary)]))
    print(
        f"training wall time: {wall:.0f} s ({wall / 60:.1f} min) for {result['num_timesteps']} env steps"
    )
    print(
        f"selected at {result['best_selection']['num_timesteps']} steps; "
        f"5x50 success {100 * summary['success_rate']:.1f}% (target >= 98% within 10 min)"
    )


if __name__ == "__main__":
    main()
