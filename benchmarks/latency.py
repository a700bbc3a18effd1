"""Latency of each stage of one control cycle, like the paper's §5.3, beside the paper's figures.

    python benchmarks/latency.py [--policy PATH] [--repeat 7]

Stages: state normalization (Eq. 25); policy inference three ways (SB3 ``predict`` with the
saved observation normalizer, the bare torch forward of the actor, the NumPy export); the
force-control execution of one policy step (25 ticks of 5 ms: sensor, PI law, IK, physics);
the end-to-end cycle (normalize, infer, execute). Target (issue 4): inference <= 50 µs.
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO

from peg_in_hole.agents.checkpoints import load_normalizer
from peg_in_hole.agents.export import NumpyPolicy
from peg_in_hole.control import ControlConfig
from peg_in_hole.envs import InsertionEnv
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.paper import LATENCY_MS


def best_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Best-of-``repeat`` mean time of one call, µs."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--policy",
        default=str(task("insertion").bundled_model),
        help="PPO model.zip (vecnormalize.pkl beside)",
    )
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    path = Path(args.policy)
    model = PPO.load(path, device="cpu")
    normalizer = load_normalizer(path)
    if normalizer is None:
        raise SystemExit(f"{path}: no vecnormalize.pkl beside the model")
    exported = NumpyPolicy(model, normalizer)
    env = InsertionEnv()
    obs, _ = env.reset(seed=0)
    raw = env.denormalize(obs)
    x = normalizer.normalize_obs(obs)
    policy = model.policy
    tensor = torch.as_tensor(x[None], dtype=torch.float32)

    def torch_forward() -> object:
        with torch.no_grad():
            return policy.action_net(policy.mlp_extractor.policy_net(tensor))

    def sb3_predict() -> object:
        return model.predict(normalizer.normalize_obs(obs), deterministic=True)

    def execute() -> object:
        env.reset(seed=1)
        return env.controller.step(np.zeros(6))

    reset_us = best_us(lambda: env.reset(seed=1), 20, args.repeat)
    rows = [
        (
            "state normalization (Eq. 25)",
            best_us(lambda: env.normalize(raw), 20000, args.repeat),
            LATENCY_MS["state normalization"],
        ),
        (
            "policy inference: SB3 predict (with obs normalization)",
            best_us(sb3_predict, 2000, args.repeat),
            LATENCY_MS["policy inference"],
        ),
        (
            "policy inference: torch forward",
            best_us(torch_forward, 5000, args.repeat),
            LATENCY_MS["policy inference"],
        ),
        (
            "policy inference: NumPy export (with obs normalization)",
            best_us(lambda: exported(obs), 20000, args.repeat),
            LATENCY_MS["policy inference"],
        ),
        (
            "force-control execution, 1 step",
            best_us(execute, 20, args.repeat) - reset_us,
            LATENCY_MS["force-control execution"],
        ),
    ]

    def cycle() -> object:
        o, _ = env.reset(seed=1)
        return env.step(exported(o))

    rows.append(
        (
            "end-to-end cycle (NumPy policy)",
            best_us(cycle, 20, args.repeat) - reset_us,
            LATENCY_MS["end-to-end cycle"],
        )
    )
    same = max(
        float(
            np.max(
                np.abs(
                    exported(o) - model.predict(normalizer.normalize_obs(o), deterministic=True)[0]
                )
            )
        )
        for o in np.random.default_rng(0).uniform(-1, 1, (200, 12)).astype(np.float32)
    )
    print(f"{'stage':<54}{'this machine':>14}{'paper':>12}")
    for name, us, paper_ms in rows:
        print(f"{name:<54}{us / 1000:>11.4f} ms{paper_ms:>9.3f} ms")
    print(f"largest |NumPy − SB3| action difference over 200 observations: {same:.2e}")
    print(
        f"execution and cycle are one policy step ({ControlConfig().step_s:g} s simulated) "
        "from a fresh start"
    )


if __name__ == "__main__":
    main()
