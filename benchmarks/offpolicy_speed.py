"""How fast the off-policy baselines learn per wall-clock second on this machine, and where the
time goes: environment steps per second of SB3's SAC on the insertion task (one environment in
this process, torch on one thread) at its default networks (256, 256) and at PPO's (64, 64), with
one gradient step per environment step (SB3's default) and with one per four, beside the
environment alone (zero actions). Ratios are within this one run.

    python benchmarks/offpolicy_speed.py [--steps 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from peg_in_hole.agents.algorithms import make_model
from peg_in_hole.agents.training import TrainConfig, make_vec_env
from peg_in_hole.config import override

VARIANTS: dict[str, dict[str, object]] = {
    "SAC (256, 256), 1 update a step": {},
    "SAC (64, 64), 1 update a step": {"off_policy.net_arch": (64, 64)},
    "SAC (256, 256), 1 update per 4 steps": {"off_policy.train_freq": 4},
}


def env_only(steps: int) -> float:
    venv = make_vec_env(override(TrainConfig(), {"n_envs": 1}), None)
    venv.reset()
    zero = np.zeros((1, 6), dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        venv.step(zero)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def sac(changes: dict[str, object], steps: int) -> float:
    cfg = override(TrainConfig(), {"algo": "sac", "n_envs": 1, "seed": 3, **changes})
    venv = make_vec_env(cfg, None)
    model = make_model("sac", venv, cfg.ppo, cfg.off_policy, cfg.seed)
    model.learn(cfg.off_policy.learning_starts + 200)  # past the random steps, updates running
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - start)
    venv.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="timed steps per variant")
    args = parser.parse_args()
    torch.set_num_threads(1)
    base = env_only(args.steps)
    print("| variant | env steps/s | against the environment alone |")
    print("|---|---|---|")
    print(f"| environment alone (zero actions) | {base:.0f} | 1.00 |")
    for name, changes in VARIANTS.items():
        rate = sac(changes, args.steps)
        print(f"| {name} | {rate:.1f} | {rate / base:.3f} |")


if __name__ == "__main__":
    main()
