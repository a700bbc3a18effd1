"""What failed off-policy policies do, and what the reward says they should do (issue 16).

For each model given (``ALGO:PATH`` to a ``model.zip`` with its ``vecnormalize.pkl``), three
insertion episodes from fixed starts (seeds 7000-7002, none a table's): the mean action, the
share of action components at the box's edge (|a| > 0.95: a saturated deterministic actor), and
each episode's steps, success and final depth. Then the reward's own value, discounted, of
hovering at 8.5 mm from step 4 to the 30-step limit against descending and succeeding at step 8,
at three discounts: whether a hover could be what the reward asks for.

    python benchmarks/offpolicy_diagnosis.py td3:runs/tune/insertion_td3/trial_009/final/model.zip ...
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.config import override
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig


def behaviour(algo: str, path: str) -> str:
    policy = ModelPolicy.load(path, algo)
    env = InsertionEnv()
    actions, ends = [], []
    for seed in (7000, 7001, 7002):
        obs, _ = env.reset(seed=seed)
        done, steps = False, 0
        info: dict[str, Any] = {}
        while not done:
            action = policy.act(obs)
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            done, steps = terminated or truncated, steps + 1
        ends.append(
            f"{steps} steps, {'in' if info.get('is_success') else 'not in'}, "
            f"depth {float(info.get('depth_mm', 0.0)):.1f} mm"
        )
    a = np.array(actions)
    env.close()
    return (
        f"- {algo} {path}: mean action {[round(float(v), 2) for v in a.mean(axis=0)]}, "
        f"{100 * float((np.abs(a) > 0.95).mean()):.0f}% of components at the edge; "
        + "; ".join(ends)
    )


def reward_values() -> list[str]:
    env = InsertionEnv(override(InsertionEnvConfig(), {"reward.success_completion": True}))
    out = []
    for gamma in (0.95, 0.98, 0.99):
        hover = sum(
            gamma ** (k - 4) * env.reward_fn(8.5, 0.0, 0.0, 0.0, k).total for k in range(4, 31)
        )
        path = [(4, 6.0), (5, 7.0), (6, 8.0), (7, 9.0)]
        succeed = (
            sum(
                gamma ** (k - 4) * env.reward_fn(depth, 0.8, 0.0, 0.0, k).total for k, depth in path
            )
            + gamma**4 * env.reward_fn(10.0, 0.8, 0.0, 0.0, 8, True).total
        )
        out.append(
            f"- gamma {gamma}: hovering at 8.5 mm from step 4 to 30 is worth {hover:.1f}; "
            f"descending to succeed at step 8, {succeed:.1f} ({succeed / hover:.2f}x)"
        )
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", help="ALGO:PATH of each model.zip")
    args = parser.parse_args()
    print("## What the policies do (seeds 7000-7002)")
    for item in args.models:
        algo, _, path = item.partition(":")
        print(behaviour(algo, path))
    print("## The reward's values (success_completion on, as the agents train)")
    for line in reward_values():
        print(line)


if __name__ == "__main__":
    main()
