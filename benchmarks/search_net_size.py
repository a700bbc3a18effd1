"""What the search policy's network costs per call on ONNX Runtime (one thread), for the shipped
extractor and smaller ones (issue 17's 0.1 ms decision target).

The latency of a graph does not depend on its weights, so the smaller extractors are measured
untrained: this says what a retrained or distilled smaller search network would cost, not how
well it would search. Each variant exports through the project's ONNX export (normalizer and
action clip folded in) and runs the decision process's call on random masks and features.

    python benchmarks/search_net_size.py [--calls 2000] [--variants 16x256,8x64,4x32]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from stable_baselines3 import PPO

from peg_in_hole.agents.extractors import SearchExtractor
from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.config import override
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy, export_policy
from peg_in_hole.envs.registry import task
from peg_in_hole.envs.search import SearchEnv


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=2000, help="timed calls per variant")
    parser.add_argument(
        "--variants",
        default="16x256,8x64,4x64,8x32,4x32",
        help="CHANNELSxHIDDEN of the extractor, comma-separated (the shipped one is 16x256)",
    )
    args = parser.parse_args()
    spec = task("search")
    shipped = ModelPolicy.load(spec.bundled_model)
    env = SearchEnv(override(spec.config_class(), {"task.masks": "ground-truth"}))
    rng = np.random.default_rng(0)
    obs = {
        "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
        "features": rng.uniform(-1, 1, 12).astype(np.float32),
    }
    folder = Path(tempfile.mkdtemp(prefix="search_net_"))
    print(f"## Search network per call, ONNX Runtime, one thread ({args.calls} calls each)")
    for variant in args.variants.split(","):
        channels, hidden = (int(v) for v in variant.split("x"))
        if (channels, hidden) == (16, 256):
            policy, label = shipped, "shipped (trained)"
        else:
            model = PPO(
                "MultiInputPolicy",
                env,
                device="cpu",
                policy_kwargs={
                    "net_arch": shipped.model.policy_kwargs.get("net_arch"),
                    "features_extractor_class": SearchExtractor,
                    "features_extractor_kwargs": {"channels": channels, "hidden": hidden},
                },
            )
            policy, label = ModelPolicy(model, shipped.normalizer), "untrained"
        extractor = policy.model.policy.features_extractor
        weights = sum(p.numel() for p in extractor.parameters())
        onnx = OnnxPolicy(export_policy(policy, folder / f"search_{variant}.onnx"))
        for _ in range(100):
            onnx.act(obs)
        times = []
        for _ in range(args.calls):
            start = time.perf_counter()
            onnx.act(obs)
            times.append(time.perf_counter() - start)
        ms = np.asarray(times) * 1e3
        print(
            f"- {channels} channels, {hidden} hidden ({label}; extractor {weights:,} weights): "
            f"p50 {np.percentile(ms, 50):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms"
        )
    env.close()


if __name__ == "__main__":
    main()
