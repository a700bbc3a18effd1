"""What the search env allows a policy that knows where the hole is: straight moves to it.

    python benchmarks/search_straight.py [--episodes 60] [--speed 1.0] [--set key=value ...]

Each step moves the peg straight at the true hole, by the whole offset or by the largest move
the action allows (times ``--speed``), from the env's random starts (seeds 1000, 1001, ...).
It measures the env, not a policy: how often the halt, the guard and the safety monitor let a
direct approach succeed, and in how many steps. Printed: success, mean steps of the successes,
safety stops, range violations and the median peak force.
"""

from __future__ import annotations

import argparse

import numpy as np

from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--speed", type=float, default=1.0, help="fraction of the largest move")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help="env config key")
    args = parser.parse_args()
    changes = {"task.observation": "force-position", **parse_assignments(args.set or [])}
    env = SearchEnv(override(SearchEnvConfig(), changes))
    reach = env.task.max_translation_mm
    rows = []
    for episode in range(args.episodes):
        _, info = env.reset(seed=1000 + episode)
        offset = np.array(info["offset_mm"][:2])
        while True:
            action = np.clip(-offset / reach, -args.speed, args.speed)
            _, _, terminated, truncated, info = env.step(action)
            offset = np.array(info["offset_mm"][:2])
            if terminated or truncated:
                break
        outcome = ("is_success", "steps", "force_limit", "out_of_range", "max_force_n")
        rows.append(tuple(float(info[k]) for k in outcome))
    table = np.array(rows, dtype=float)
    won = table[:, 0] == 1
    print(f"{args.episodes} episodes, speed {args.speed}")
    print(f"success            {100 * won.mean():.1f}%")
    print(f"mean steps (won)   {table[won, 1].mean():.2f}" if won.any() else "mean steps  -")
    print(f"safety stops       {int(table[:, 2].sum())}")
    print(f"range violations   {int(table[:, 3].sum())}")
    print(f"median peak |F|    {np.median(table[:, 4]):.1f} N (last step)")
    env.close()


if __name__ == "__main__":
    main()
