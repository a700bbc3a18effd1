"""Where the shipped search graph's call goes, and what int8 weights do to it: the graph exported
as float, with its matrix products' weights int8 (``export onnx --int8 search``), and with
every operator ONNX Runtime can quantize (the convolution too). For each it prints the call's
p50/p99 over random observations, the largest action difference from the float graph, and
the costliest nodes by ONNX Runtime's profiler (one thread).

    python benchmarks/onnx_int8.py [--calls 2000] [--out runs/onnx_int8]
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort
from onnxruntime.quantization import QuantType, quantize_dynamic

from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy, export_policy, quantize_graph
from peg_in_hole.envs.registry import task


def observations(n: int) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(0)
    return [
        {
            "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
            "features": rng.uniform(-1.0, 1.0, 12).astype(np.float32),
        }
        for _ in range(n)
    ]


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


def profile(path: Path, calls: int, top: int = 4) -> list[tuple[float, str]]:
    """The ``top`` costliest nodes, µs a call (ONNX Runtime's profiler, one thread)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = options.inter_op_num_threads = 1
    options.enable_profiling = True
    options.profile_file_prefix = str(path.with_suffix(""))
    session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    feeds = {
        "features": np.zeros((1, 12), np.float32),
        "masks": np.ones((1, 2, 64, 64), np.float32),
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
    parser.add_argument("--out", default="runs/onnx_int8", help="the graphs and profiles go here")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    source = ModelPolicy.load(task("search").bundled_model)
    plain = export_policy(source, out / "float.onnx")
    matmuls = quantize_graph(export_policy(source, out / "int8_matmul.onnx"))
    everything = out / "int8_all.onnx"
    logging.getLogger().setLevel(logging.ERROR)
    quantize_dynamic(plain, everything, weight_type=QuantType.QInt8, per_channel=True)
    obs = observations(args.calls)
    reference = OnnxPolicy(plain)
    wanted = [reference.act(o) for o in obs[:200]]
    for name, path in (
        ("float", plain),
        ("int8 matrix products", matmuls),
        ("int8 all", everything),
    ):
        policy = OnnxPolicy(path)
        diff = max(
            float(np.abs(policy.act(o) - w).max()) for o, w in zip(obs[:200], wanted, strict=True)
        )
        p50, p99 = call_ms(policy, obs)
        print(
            f"## {name}: call p50 {p50:.3f} ms, p99 {p99:.3f} ms; largest action difference "
            f"from float over 200 observations {diff:.4f}; {path.stat().st_size / 1e6:.1f} MB"
        )
        for us, node in profile(path, args.calls):
            print(f"- {us:7.1f} µs  {node}")


if __name__ == "__main__":
    main()
