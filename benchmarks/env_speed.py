"""Speed of each environment, by part, beside Meta-World's peg-insert-side-v3, on one core.

    python benchmarks/env_speed.py [--seconds 20] [--rounds 3] [--peer PYTHON] [--core N]

Every env runs pinned to one core (torch and ONNX Runtime on one thread), in ``--rounds``
interleaved rounds of ``--seconds`` each, resets counted: the insertion with zero actions from
its start (the peg lands in contact), the search and the assembly with uniform random actions
and the U-Net's masks, each id of both systems (``-v0`` paper, ``-v1`` robust). Prints each
env's steps/s and real-time factor (simulated s / wall s; the simulated time is every control
tick the env ran, a touch-off's and a walk by feel's too), and where its wall time went: the
control layer's steps (the compiled tick loop: PI law, IK, MuJoCo's physics), the cameras'
renders, the U-Net, and the rest (observation, reward, Python). ``--peer`` names the Python of
another virtual environment with ``metaworld`` installed: its ``peg-insert-side-v3`` then runs
in the same rounds, pinned to the same core, with random actions. Targets (issue 35): search and
assembly real-time factor >= 30, >= 1.5x Meta-World's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, cast

os.environ.setdefault("OMP_NUM_THREADS", "1")

import gymnasium as gym
import numpy as np
import torch

import peg_in_hole.envs.registry  # noqa: F401  (registers the ids)
from peg_in_hole.control.controller import ComplianceController
from peg_in_hole.vision.render import SegmentedCameras
from peg_in_hole.vision.unet import Segmenter
from peg_in_hole.vision.unet_onnx import OnnxSegmenter

ENVS: dict[str, tuple[str, dict[str, Any], str]] = {
    "insertion v0": ("PegInHole-Insertion-v0", {}, "zeros"),
    "insertion v1": ("PegInHole-Insertion-v1", {}, "zeros"),
    "search v0": ("PegInHole-Search-v0", {"task.masks": "unet"}, "random"),
    "search v1": ("PegInHole-Search-v1", {"task.masks": "unet"}, "random"),
    "assembly v0": ("PegInHole-Assembly-v0", {"search.task.masks": "unet"}, "random"),
    "assembly v1": ("PegInHole-Assembly-v1", {"search.task.masks": "unet"}, "random"),
}
"""Label → (id, keys, actions)."""

PARTS = ("control + physics", "render", "U-Net")

PEER = """
import json, os, sys, time
os.sched_setaffinity(0, {int(sys.argv[2])})
from importlib.metadata import version
import gymnasium as gym, metaworld, mujoco
env = gym.make("Meta-World/MT1", env_name="peg-insert-side-v3", seed=0)
env.action_space.seed(0)
env.reset(seed=0)
u = env.unwrapped
dt = u.frame_skip * u.model.opt.timestep
steps, start = 0, time.perf_counter()
while time.perf_counter() - start < float(sys.argv[1]):
    *_, term, trunc, _ = env.step(env.action_space.sample())
    steps += 1
    if term or trunc:
        env.reset()
wall = time.perf_counter() - start
versions = {name: version(name) for name in ("metaworld", "mujoco", "gymnasium")}
print(json.dumps({"steps": steps, "wall_s": wall, "sim_s": steps * dt, "versions": versions}))
"""


class Tally:
    """Wall time spent in each part, and the simulated time the controllers ran."""

    def __init__(self) -> None:
        self.parts = dict.fromkeys(PARTS, 0.0)
        self.sim_s = 0.0
        self._depth = 0

    def wrap(self, part: str, fn: Callable[..., Any], sim: bool = False) -> Callable[..., Any]:
        tally = self

        def timed(*args: Any, **kwargs: Any) -> Any:
            outer = tally._depth == 0  # a step inside a step (none today) counts once
            tally._depth += 1
            start = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
            finally:
                tally._depth -= 1
            if outer:
                tally.parts[part] += time.perf_counter() - start
            if sim:
                tally.sim_s += out.ticks * args[0].config.tick_s
            return out

        return timed


@contextmanager
def timed_parts(tally: Tally) -> Iterator[None]:
    """Time the parts of every env made inside (class attributes patched, then restored)."""
    patched = [
        (ComplianceController, "step", "control + physics", True),
        (SegmentedCameras, "rgb", "render", False),
        (SegmentedCameras, "labels", "render", False),
        (OnnxSegmenter, "predict", "U-Net", False),
        (Segmenter, "predict", "U-Net", False),  # torch's, which the env ran before ONNX's
    ]
    saved = [(cls, name, getattr(cls, name)) for cls, name, _, _ in patched]
    try:
        for cls, name, part, sim in patched:
            setattr(cls, name, tally.wrap(part, getattr(cls, name), sim))
        yield
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)


class Runner:
    """One env, stepped for a while at a time; its tallies summed over the rounds."""

    def __init__(self, env_id: str, keys: dict[str, Any], actions: str) -> None:
        self.env = gym.make(env_id, **keys)
        self.actions = actions
        self.rng = np.random.default_rng(0)
        self.tally = Tally()
        self.steps = 0
        self.wall_s = 0.0
        self.episodes = 0
        self._seed = 0
        self._needs_reset = True

    def run(self, seconds: float) -> None:
        env, space = self.env, cast(Any, self.env.action_space)
        zero = np.zeros(space.shape, dtype=space.dtype)
        with timed_parts(self.tally):
            start = time.perf_counter()
            while time.perf_counter() - start < seconds:
                if self._needs_reset:
                    env.reset(seed=self._seed)
                    self._seed += 1
                    self.episodes += 1
                    self._needs_reset = False
                if self.actions == "zeros":
                    action = zero
                else:
                    action = self.rng.uniform(space.low, space.high).astype(space.dtype)
                *_, terminated, truncated, _ = env.step(action)
                self.steps += 1
                self._needs_reset = bool(terminated or truncated)
            self.wall_s += time.perf_counter() - start


def peer_round(python: str, seconds: float, core: int) -> dict[str, Any]:
    out = subprocess.run(
        [python, "-c", PEER, str(seconds), str(core)], capture_output=True, text=True
    )
    if out.returncode:
        tail = out.stderr.strip().splitlines()[-1:] or ["no output"]
        raise SystemExit(f"--peer {python}: Meta-World's env did not run ({tail[0]})")
    result: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="each env, each round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--peer", help="Python of a venv with metaworld (Meta-World's env)")
    parser.add_argument("--core", type=int, default=0, help="the core everything runs on")
    parser.add_argument("--only", nargs="*", choices=list(ENVS), help="a subset of the envs")
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.core})
    torch.set_num_threads(1)
    runners = {label: Runner(*ENVS[label]) for label in (args.only or ENVS)}
    peer: list[dict[str, Any]] = []
    for _ in range(args.rounds):
        for runner in runners.values():
            runner.run(args.seconds)
        if args.peer:
            peer.append(peer_round(args.peer, args.seconds, args.core))
    print(
        f"one core (core {args.core}), {args.rounds} interleaved rounds of {args.seconds:g} s, "
        f"torch {torch.__version__}, machine {sys.platform}"
    )
    head = f"{'env':<14}{'steps/s':>9}{'real-time':>11}{'episodes':>10}"
    print(head + "".join(f"{p:>19}" for p in PARTS) + f"{'rest':>9}")
    meta_rtf = None
    if peer:
        steps = sum(r["steps"] for r in peer)
        wall = sum(r["wall_s"] for r in peer)
        meta_rtf = sum(r["sim_s"] for r in peer) / wall
        versions = ", ".join(f"{k} {v}" for k, v in peer[0]["versions"].items())
        print(
            f"{'Meta-World':<14}{steps / wall:>9.0f}{meta_rtf:>11.1f}   peg-insert-side-v3 ({versions})"
        )
    for label, r in runners.items():
        shares = [r.tally.parts[p] / r.wall_s for p in PARTS]
        rtf = r.tally.sim_s / r.wall_s
        row = f"{label:<14}{r.steps / r.wall_s:>9.0f}{rtf:>11.1f}{r.episodes:>10}"
        row += "".join(
            f"{1e3 * r.tally.parts[p] / r.steps:>10.2f} ms {s:>4.0%}"
            for p, s in zip(PARTS, shares, strict=True)
        )
        row += f"{1 - sum(shares):>9.0%}"
        if meta_rtf:
            row += f"   {rtf / meta_rtf:.2f}x Meta-World"
        print(row)


if __name__ == "__main__":
    main()
