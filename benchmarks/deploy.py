"""The deployment path's timing targets (issue 17), each measured here and printed:

- the ONNX decision step of each stage (normalization folded in; the search's on observations of
  the deployed scene, the U-Net's masks, and on random ones), and the U-Net on two frames;
- the TCP round trip between two processes on 127.0.0.1 with observation- and action-sized
  messages of the protocol (decision → control → decision);
- the control loop's lateness on the wall clock at 200 Hz and 500 Hz: hold ticks of the MuJoCo
  arm (force law, IK map, physics) paced by the tick clock;
- ``--trials N`` whole assemblies through the two processes on the ``sim`` backend, nominal and
  with 20 ms ± 10 ms of injected action latency (``--latency``), as ``peg-in-hole run`` does.

    python benchmarks/deploy.py [--trials 100] [--ticks 4000] [--out runs/deploy/bench] [--onnx DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing as mp
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.deploy.artifacts import ensure_onnx, load_assembly
from peg_in_hole.deploy.backends import scene_observations
from peg_in_hole.deploy.clock import PacedArm, TickClock
from peg_in_hole.deploy.control_config import ControlProcessConfig, LinkConfig
from peg_in_hole.deploy.decision import ObservationBuilder
from peg_in_hole.deploy.messages import Channel
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy, OnnxSegmenter
from peg_in_hole.deploy.run import RunConfig, run
from peg_in_hole.envs.insertion import InsertionEnv


def _percentiles(values_s: list[float]) -> str:
    ms = np.asarray(values_s) * 1e3
    return f"p50 {np.percentile(ms, 50):.3f} ms, p99 {np.percentile(ms, 99):.3f} ms, max {ms.max():.3f} ms"


def decision_steps(folder: Path, calls: int = 2000) -> dict[str, list[float]]:
    rng = np.random.default_rng(0)
    insertion = OnnxPolicy(folder / "insertion.onnx")
    search = OnnxPolicy(folder / "search.onnx")
    unet = OnnxSegmenter(folder / "unet.onnx")
    builder = ObservationBuilder.load(folder)
    staged = load_assembly(folder)
    raw = InsertionEnv().features.inverse(rng.uniform(-1, 1, 12)).tolist()  # mm, deg, N, N·m
    features = rng.uniform(-1, 1, 12).astype(np.float32)
    masks = rng.integers(0, 3, (2, 64, 64)).astype(np.uint8)
    scene = itertools.cycle(scene_observations(folder))
    frames = rng.integers(0, 255, (2, 64, 64, 3)).astype(np.uint8)
    cases: dict[str, Callable[[], object]] = {
        "insertion policy": lambda: insertion.act(features),
        "insertion step as the decision process runs it (features of the raw measurement, "
        "stage flag, staged policy)": lambda: staged.act(
            {"masks": masks[:, :1, :1], "features": builder("insertion", raw)}
        ),
        "search policy (observations of the deployed scene: 20 searches' first, dev seed 78)": (
            lambda: search.act(next(scene))
        ),
        "search policy, random masks (two thirds of the pixels set: its slowest)": lambda: (
            search.act({"masks": masks, "features": features})
        ),
        "U-Net, two 64x64 frames": lambda: unet.predict(frames),
    }
    out: dict[str, list[float]] = {}
    for name, fn in cases.items():
        fn()
        times = []
        for _ in range(calls if name.startswith("insertion") else calls // 4):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        out[name] = times
    return out


def _echo(port: int) -> None:
    channel = Channel(socket.create_connection(("127.0.0.1", port)))
    while True:
        message = channel.receive(timeout_s=10.0)
        if message.kind == "bye":
            return
        channel.send(
            "observation",
            {
                "tick": 0,
                "apply_tick": 0,
                "episode": 0,
                "step": 0,
                "reset": False,
                "stage": "insertion",
                "raw": [0.25] * 12,
            },
        )


def tcp_round_trip(count: int = 3000) -> list[float]:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    process = mp.get_context("spawn").Process(target=_echo, args=(port,))
    process.start()
    sock, _ = server.accept()
    channel = Channel(sock)
    action = {"obs_seq": 0, "apply_tick": 0, "action": [0.1] * 6, "decide_s": 0.0}
    times = []
    for k in range(count + 100):
        start = time.perf_counter()
        channel.send("action", action)
        channel.receive(timeout_s=5.0)
        if k >= 100:  # warmed up
            times.append(time.perf_counter() - start)
    channel.send("bye", {"reason": "done"})
    process.join()
    server.close()
    return times


def loop_lateness(rate_hz: float, ticks: int, spin_s: float) -> dict[str, Any]:
    # the F/T sensor samples at 300 Hz: at a faster control rate it samples at that rate
    env = InsertionEnv(control__tick_s=1.0 / rate_hz, control__sensor__rate_hz=max(300.0, rate_hz))
    env.reset(seed=1)
    controller = env.controller
    paced = PacedArm(controller.arm, TickClock(1.0 / rate_hz, spin_s=spin_s))
    controller.arm = paced
    paced.clock.restart()
    for _ in range(ticks):
        controller.hold()
    env.close()
    return paced.clock.report()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100, help="assemblies per run (0: none)")
    parser.add_argument("--ticks", type=int, default=4000, help="ticks per lateness run")
    parser.add_argument("--out", default="runs/deploy/bench", help="reports go here")
    parser.add_argument(
        "--onnx",
        default="runs/deploy/onnx",
        help="exported policies' folder (default: the shipped ones; `peg-in-hole export onnx "
        "--search M --out DIR` makes another)",
    )
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    folder = ensure_onnx(args.onnx)
    print(f"policies: {folder}")
    print("## ONNX Runtime decision steps (one thread)")
    for name, times in decision_steps(folder).items():
        print(f"- {name}: {_percentiles(times)}")
    print("## TCP round trip, two processes on 127.0.0.1 (action out, observation back)")
    print(f"- {_percentiles(tcp_round_trip())}")
    print("## Control loop lateness, hold ticks of the MuJoCo arm on the tick clock")
    for rate, spin in ((200.0, 0.005), (200.0, 0.0015), (500.0, 0.002), (500.0, 0.0015)):
        report = loop_lateness(rate, args.ticks, spin)
        mode = (
            "busy-waiting the whole period" if spin >= 1.0 / rate else "sleeping, then 1.5 ms spin"
        )
        print(
            f"- {rate:.0f} Hz, {mode}, over {report['ticks']} ticks: p50 {report['p50_ms']:.3f} ms, "
            f"p99 {report['p99_ms']:.3f} ms, max {report['max_ms']:.3f} ms, "
            f"later than a period: {report['over_period']}"
        )
    if args.trials:
        print(f"## {args.trials} whole assemblies through the two processes (sim backend)")
        for name, latency, jitter in (("nominal", 0.0, 0.0), ("20 ms ± 10 ms", 20.0, 10.0)):
            link = LinkConfig(port=0, latency_ms=latency, jitter_ms=jitter, seed=11)
            config = RunConfig(
                control=ControlProcessConfig(link=link, trials=args.trials), onnx=str(folder)
            )
            start = time.perf_counter()
            report = run(config, out / f"run_{int(latency)}ms.json")
            late, trip = report["tick_lateness"], report["round_trip_ms"]
            print(
                f"- {name}: success {100 * report['success_rate']:.1f}% "
                f"({report['trials']} assemblies, median {report['median_time_s']:.2f} s), "
                f"deadline misses {report['deadline_misses']} ({report['late_ticks']} late "
                f"ticks), stale {report['stale_actions']}, resends {report['resends']}; tick "
                f"lateness p99 {late['p99_ms']:.3f} ms, max {late['max_ms']:.3f} ms, "
                f"{late['over_period']} ticks later than a period; round trip p50 "
                f"{trip['p50']:.2f} ms, p99 {trip['p99']:.2f} ms (search p99 "
                f"{report['search_round_trip_ms']['p99']:.2f} ms, insertion p99 "
                f"{report['insertion_round_trip_ms']['p99']:.2f} ms); wall "
                f"{time.perf_counter() - start:.0f} s"
            )
            legs = report["insertion_legs_ms"]
            print(
                "  insertion legs, p50 / p99 ms: "
                + ", ".join(f"{k} {v['p50']:.3f} / {v['p99']:.3f}" for k, v in legs.items() if v)
            )
    (out / "done.json").write_text(json.dumps({"finished": time.time()}))


if __name__ == "__main__":
    main()
