"""Training throughput of each stage: environment steps per wall second during PPO training.

    python benchmarks/train_speed.py [--stages search insertion] [--timesteps 2048]
                                     [--n-envs 2] [--system robust] [--out runs/bench/train_speed]

Trains each stage's default training config under ``--system`` (``peg-in-hole train STAGE``'s
defaults: its env, PPO's settings, ``--n-envs`` subprocess envs) for ``--timesteps`` steps from
scratch, with no model selection and no checkpoint on the way, and prints the run's wall time
(its own clock: rollouts and PPO updates, the workers' start-up not counted) and env steps per
wall second. Each stage's run folder is made anew under ``--out``. Targets (issue 35): the
search stage >= 3x the throughput before the search's ticks ran in the compiled loop; both
stages' policies trained from scratch within 60 minutes in all.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from peg_in_hole.agents.training import default_train_config, train
from peg_in_hole.config import override
from peg_in_hole.provenance import machine

STAGES = ("search", "insertion")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stages", nargs="+", choices=STAGES, default=list(STAGES))
    parser.add_argument("--timesteps", type=int, default=2048)
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--system", choices=("robust", "paper"), default="robust")
    parser.add_argument("--out", default="runs/bench/train_speed")
    args = parser.parse_args()
    rows = []
    for stage in args.stages:
        cfg = default_train_config(stage, args.system)
        changes = {
            "timesteps": args.timesteps,
            "n_envs": args.n_envs,
            "eval_every": 10**9,  # no model selection on the way
            "checkpoint_every": 10**9,
        }
        cfg = override(cfg, changes)
        out = Path(args.out) / f"{stage}_{args.system}"
        shutil.rmtree(out, ignore_errors=True)
        result = train(cfg, out, progress=False)
        wall = float(result["wall_time_s"])
        rows.append((stage, int(result["num_timesteps"]), wall))
    print(
        f"PPO training, {args.system} system, {args.n_envs} subprocess envs, "
        f"machine {machine()} ({os.cpu_count()} cores, Python {platform.python_version()})"
    )
    print(f"{'stage':<12}{'env steps':>10}{'wall s':>9}{'steps/s':>9}")
    for stage, steps, wall in rows:
        print(f"{stage:<12}{steps:>10}{wall:>9.1f}{steps / wall:>9.1f}")


if __name__ == "__main__":
    main()
