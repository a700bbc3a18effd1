"""Cost of one search policy step, by part: rendering, U-Net, policy, physics.

    python benchmarks/search_step.py [--weights FILE] [--repeat 7]

One core (torch and the env on one thread). Parts: RGB render of both views; segmentation
render of both views (the ground-truth masks training uses); U-Net inference on the two RGB
frames; the policy's forward pass on a tri-modal observation (Fig. 10 extractor + PPO heads);
the control layer's step (25 ticks of sensor, PI law, IK, physics) of the force-position env, the
peg on the face. The U-Net runs as the env runs it (its ONNX graph on ONNX Runtime) and in torch.
Targets: perception (RGB render + U-Net) <= 5 ms per step (issue 5); the whole step <= 4 ms
(issue 35).
"""

from __future__ import annotations

import argparse
import timeit
from collections.abc import Callable

import numpy as np
import torch

from peg_in_hole.config import override
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.vision.render import SegmentedCameras
from peg_in_hole.vision.unet import Segmenter
from peg_in_hole.vision.unet_onnx import OnnxSegmenter


def best_ms(fn: Callable[[], object], number: int, repeat: int) -> float:
    """Best-of-``repeat`` mean time of one call, ms."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", help="U-Net weights (default: the shipped ones)")
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    env = SearchEnv()
    obs, _ = env.reset(seed=0)
    cams = SegmentedCameras(env.model)
    segmenter = Segmenter.load(args.weights)
    graph = OnnxSegmenter.load(args.weights)  # what the env runs
    rgb = cams.rgb(env.data)

    from stable_baselines3 import PPO

    from peg_in_hole.agents.extractors import SearchExtractor

    model = PPO(
        "MultiInputPolicy",
        env,
        n_steps=64,
        batch_size=64,
        device="cpu",
        policy_kwargs={"features_extractor_class": SearchExtractor, "net_arch": [64, 64]},
    )
    physics_env = SearchEnv(override(SearchEnvConfig(), {"task.observation": "force-position"}))
    physics_env.reset(seed=0)

    def physics() -> object:
        return physics_env.controller.step(np.zeros(6))

    parts = [
        ("RGB render, 2 views", best_ms(lambda: cams.rgb(env.data), 50, args.repeat)),
        ("segmentation render, 2 views", best_ms(lambda: cams.labels(env.data), 50, args.repeat)),
        (
            "U-Net, 2 frames (ONNX Runtime, the env's)",
            best_ms(lambda: graph.predict(rgb), 20, args.repeat),
        ),
        ("U-Net, 2 frames (torch)", best_ms(lambda: segmenter.predict(rgb), 20, args.repeat)),
        (
            "policy forward (extractor + heads)",
            best_ms(lambda: model.predict(obs, deterministic=True), 50, args.repeat),
        ),
        ("control + physics, 25 ticks", best_ms(physics, 20, args.repeat)),
    ]
    h, w = cams.shape
    print(f"search step at {h}x{w} per view, one thread")
    for name, ms in parts:
        print(f"{name:<40}{ms:>9.3f} ms")
    perception = parts[0][1] + parts[2][1]
    print(f"{'perception (RGB render + U-Net)':<40}{perception:>9.3f} ms   target <= 5 ms")
    total = perception + parts[4][1] + parts[5][1]
    print(f"{'whole step (U-Net masks)':<40}{total:>9.3f} ms   ({125 / total:.0f}x real time)")


if __name__ == "__main__":
    main()
