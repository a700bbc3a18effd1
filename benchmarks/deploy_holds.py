"""What the deployment's hold ticks do to the assembly, apart from any wall clock: the shipped
policies (the ONNX graphs the decision process runs) on the deployed scene, with ``S`` hold ticks
before each search step and ``I`` before each insertion step (the ticks the control process
holds the compliant pose while it waits for an action's tick: ``search_allowance_ticks`` and
``allowance_ticks``), over the trials ``peg-in-hole run --seed 2024`` draws. The physics is the
same as in the paced run; only the waiting is left out.

    python benchmarks/deploy_holds.py [--trials 100] [--seed 2024] [--holds 0/0,5/1,6/2] [--onnx DIR]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from peg_in_hole.deploy.artifacts import ensure_onnx, load_assembly
from peg_in_hole.deploy.backends import deployed_env
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2024)
    parser.add_argument("--holds", default="0/0,5/1,6/2", help="S/I pairs, comma-separated")
    parser.add_argument(
        "--onnx",
        default="runs/deploy/onnx",
        help="exported policies' folder (default: the shipped ones; `peg-in-hole export onnx "
        "--int8 search --out DIR` makes the int8 search)",
    )
    args = parser.parse_args()
    folder = ensure_onnx(args.onnx)
    policy = load_assembly(folder)
    segmenter = OnnxSegmenter(folder / "unet.onnx")
    env = deployed_env()
    seeds = np.random.default_rng(args.seed).integers(2**31, size=args.trials)
    print(
        "| hold ticks (search / insertion) | success | failed trials | p95 peak force N | wall s |"
    )
    print("|---|---|---|---|---|")
    for pair in args.holds.split(","):
        search_holds, insertion_holds = (int(v) for v in pair.split("/"))
        start = time.perf_counter()
        failed, peaks = [], []
        for number, seed in enumerate(seeds):
            obs, _ = env.reset(seed=int(seed))
            policy.reset()
            peak = 0.0
            while True:
                search = env.stage == "search"
                if search:
                    frames = env.search.cameras.rgb(env.data)
                    obs = {**obs, "masks": segmenter.predict(frames)}
                controller = env.search.controller if search else env.insertion.controller
                for _ in range(search_holds if search else insertion_holds):
                    controller.hold()
                obs, _, terminated, truncated, info = env.step(policy.act(obs))
                peak = max(peak, float(info["max_force_n"]))
                if terminated or truncated:
                    break
            peaks.append(peak)
            if not info["is_success"]:
                failed.append(number)
        rate = 100.0 * (1 - len(failed) / len(seeds))
        print(
            f"| {search_holds} / {insertion_holds} | {rate:.1f}% | {failed} | "
            f"{np.percentile(peaks, 95):.1f} | {time.perf_counter() - start:.0f} |"
        )
    env.close()


if __name__ == "__main__":
    main()
