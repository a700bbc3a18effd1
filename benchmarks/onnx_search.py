"""Where the shipped search graph's call goes: its first fully connected layer dense (format 1)
or gathering the weights of its nonzero inputs (the default export, ``GRAPH_FORMAT`` 2), each
as float and with its matrix products' weights int8 (``export onnx --int8 search``). For each
it prints the call's p50/p99 over observations with the masks of the deployed scene (the
U-Net's, 20 searches' first of dev seed 78: ``scene_observations``), the largest action difference
from the dense float graph, and the costliest nodes by ONNX Runtime's profiler (one thread).

    python benchmarks/onnx_search.py [--calls 2000] [--out runs/onnx_search]
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.deploy.artifacts import ensure_onnx
from peg_in_hole.deploy.backends import scene_observations
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy, export_policy, quantize_graph
from peg_in_hole.envs.registry import task


def observations(n: int, scene: list[dict[str, np.ndarray]]) -> list[dict[str, np.ndarray]]:
    """``n`` observations: the deployed scene's in turn."""
    return [scene[k % len(scene)] for k in range(n)]


def call_ms(policy: OnnxPolicy, obs: list[dict[str, np.ndarray]]) -> tuple[float, float]:
    for o in obs[:50]:
        policy.act(o)
    times = []
    for o in obs:
        start = time.perf_counter()
        policy.act(o)
        times.append(time.perf_counter() - start)
    p50, p99 = np.percentile(times, [50, 99]) * 1e3
    return float(p50), float(p99)


def profile(
    path: Path, calls: int, obs: dict[str, np.ndarray], top: int = 4
) -> list[tuple[float, str]]:
    """The ``top`` costliest nodes, µs a call (ONNX Runtime's profiler, one thread)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    options.enable_profiling = True
    options.profile_file_prefix = str(path.with_suffix(""))
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    feeds = {
        "features": obs["features"][None],
        "masks": obs["masks"][None].astype(np.float32),
    }
    feeds = {i.name: feeds[i.name] for i in session.get_inputs()}
    for _ in range(calls):
        session.run(None, feeds)
    events = json.loads(Path(session.end_profiling()).read_text())
    total: collections.Counter[str] = collections.Counter()
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            total[f"{e['args'].get('op_name', '?')} {e['name'][: -len('_kernel_time')]}"] += e[
                "dur"
            ]
    out = [(v / calls, k) for k, v in total.most_common(top)]
    out.append((sum(total.values()) / calls, "all nodes"))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per timing and profile")
    parser.add_argument("--out", default="runs/onnx_search", help="the graphs and profiles go here")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    source = ModelPolicy.load(task("search").bundled_model)
    scene = scene_observations(ensure_onnx("runs/deploy/onnx"))
    dense = export_policy(source, out / "dense.onnx", gather=False)
    gathered = export_policy(source, out / "gathered.onnx")
    variants = (
        ("dense float (format 1)", dense),
        (
            "dense, int8 matrix products",
            quantize_graph(export_policy(source, out / "d8.onnx", False)),
        ),
        ("gathered float (the default export)", gathered),
        ("gathered, int8 matrix products", quantize_graph(export_policy(source, out / "g8.onnx"))),
    )
    obs = observations(args.calls, scene)
    reference = OnnxPolicy(dense)
    wanted = [reference.act(o) for o in obs[:200]]
    for name, path in variants:
        policy = OnnxPolicy(path)
        diff = max(
            float(np.abs(policy.act(o) - w).max()) for o, w in zip(obs[:200], wanted, strict=True)
        )
        p50, p99 = call_ms(policy, obs)
        print(
            f"## {name}: call p50 {p50:.3f} ms, p99 {p99:.3f} ms; largest action difference "
            f"from dense float over 200 observations {diff:.2e}; {path.stat().st_size / 1e6:.1f} MB"
        )
        for us, node in profile(path, args.calls, scene[0]):
            print(f"- {us:7.1f} µs  {node}")


if __name__ == "__main__":
    main()
