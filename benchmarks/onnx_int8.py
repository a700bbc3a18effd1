"""How the int8 search graph's weights are stored, and what each way costs in actions and time.

ONNX Runtime's dynamic quantization multiplies u8 activations by int8 weights. Its U8S8 kernel
on x86 processors with AVX2 or AVX-512 but without VNNI (``vpmaddubsw``) sums each pair of
u8 x s8 products into int16, which saturates when both products are large; with VNNI it does
not. Each variant of :data:`~peg_in_hole.deploy.onnxpolicy.INT8_VARIANTS` is exported from the
shipped search (the default, gathering graph) and measured against the SB3 model: the largest
action difference over the 20 random observations of the int8 test
(``tests/test_deploy_paths.py``) and over the deployed scene's observations
(``scene_observations``), and the call's p50/p99 on the scene's observations (one thread), with
the float graph as the baseline. It prints the machine class the figures depend on.

    python benchmarks/onnx_int8.py [--calls 2000] [--out runs/onnx_int8]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from onnx_search import call_ms, observations  # this folder's, run as a script

from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.deploy.artifacts import ensure_onnx
from peg_in_hole.deploy.backends import scene_observations
from peg_in_hole.deploy.onnxpolicy import (
    INT8_VARIANT,
    INT8_VARIANTS,
    OnnxPolicy,
    export_policy,
    quantize_graph,
)
from peg_in_hole.envs.registry import task
from peg_in_hole.provenance import git_revision, machine


def random_observations(count: int = 20, seed: int = 2) -> list[dict[str, Any]]:
    """The int8 test's observations: random masks (two thirds of the pixels set) and features."""
    rng = np.random.default_rng(seed)
    return [
        {
            "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
            "features": rng.uniform(-1.5, 1.5, 12).astype(np.float32),
        }
        for _ in range(count)
    ]


def worst(policy: OnnxPolicy, reference: ModelPolicy, obs: list[dict[str, Any]]) -> float:
    """The largest action difference from ``reference`` over ``obs``."""
    return max(float(np.abs(policy.act(o) - reference.act(o)).max()) for o in obs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per timing")
    parser.add_argument("--out", default="runs/onnx_int8", help="the graphs go here")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    reference = ModelPolicy.load(task("search").bundled_model)
    scene = scene_observations(ensure_onnx("runs/deploy/onnx"))
    rand = random_observations()
    print(f"machine {machine()}, git {git_revision()}, {args.calls} calls a timing")
    print(
        "| search graph | largest action difference from SB3: test's 20 random / "
        f"{len(scene)} scene observations | call p50 / p99 ms (scene) |"
    )
    print("|---|---|---|")
    variants: list[tuple[str, Path]] = [("float", export_policy(reference, out / "float.onnx"))]
    for name in INT8_VARIANTS:
        path = quantize_graph(export_policy(reference, out / f"{name}.onnx"), name)
        chosen = " (quantize_graph's default)" if name == INT8_VARIANT else ""
        variants.append((f"int8 {name}{chosen}", path))
    for label, path in variants:
        policy = OnnxPolicy(path)
        p50, p99 = call_ms(policy, observations(args.calls, scene))
        print(
            f"| {label} | {worst(policy, reference, rand):.4f} / "
            f"{worst(policy, reference, scene):.4f} | {p50:.3f} / {p99:.3f} |"
        )


if __name__ == "__main__":
    main()
