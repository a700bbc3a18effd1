"""The deployment's control side (deploy/): the wall clock, the link's one-line refusals, and
the control loop against decision processes that behave, crash, reconnect or send bad frames."""

from __future__ import annotations

import json
import multiprocessing as mp
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from peg_in_hole.deploy.artifacts import load_assembly
from peg_in_hole.deploy.clock import TickClock
from peg_in_hole.deploy.control import ControlLoop, DecisionLostError
from peg_in_hole.deploy.control_config import ControlProcessConfig, LinkConfig
from peg_in_hole.deploy.decision import (
    DecisionConfig,
    ObservationBuilder,
    decision_main,
    observed_masks,
)
from peg_in_hole.deploy.link import Link
from peg_in_hole.deploy.messages import HEADER, MAGIC, VERSION, Channel, encode
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter


def test_the_clock_waits_for_each_tick_and_goes_on_after_an_overrun() -> None:
    clock = TickClock(0.002)
    for k in range(20):
        clock.wait()
        assert time.perf_counter() >= clock.start_s + k * 0.002 - 1e-9 or k == 0
    time.sleep(0.01)  # five periods lost
    late = clock.wait()
    assert late > 0.008
    assert time.perf_counter() < clock.due_s(clock.tick)  # no burst: the next is a period on
    report = clock.report()
    assert report["ticks"] == 21 and report["over_period"] >= 1
    with clock.paused():
        time.sleep(0.005)
    assert clock.wait() < 0.002  # time spent paused is not lateness


def test_a_bound_port_and_a_tokenless_remote_bind_are_one_line_errors() -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    port = taken.getsockname()[1]
    with pytest.raises(ValueError, match=f"port {port} on 127.0.0.1 is in use"):
        Link(LinkConfig(port=port))
    taken.close()
    with pytest.raises(ValueError, match="non-local bind needs a shared token"):
        Link(LinkConfig(host="0.0.0.0", port=0))


# ---------------------------------------------------------------------------- decision stand-ins
Behaviour = Callable[[Channel, int], bool]
"""Called before each answer with the observation's count; False: the thread misbehaved and
reconnects."""


def _decision_thread(
    port: int, onnx_dir: Path, behaviour: Behaviour | None = None, token: str = ""
) -> threading.Thread:
    policy = load_assembly(onnx_dir)
    segmenter = OnnxSegmenter(onnx_dir / "unet.onnx")
    builder = ObservationBuilder.load(onnx_dir)

    def main() -> None:
        count = 0
        while True:
            channel = Channel(socket.create_connection(("127.0.0.1", port), timeout=5.0))
            channel.send("hello", {"token": token, "role": "decision"})
            if channel.receive(timeout_s=5.0).kind != "welcome":
                return
            try:
                while True:
                    message = channel.receive(timeout_s=10.0)
                    if message.kind == "bye":
                        return
                    count += 1
                    if behaviour is not None and not behaviour(channel, count):
                        break  # reconnect
                    masks = observed_masks(message, segmenter)
                    features = builder(message["stage"], message["raw"])
                    action = policy.act({"masks": masks, "features": features})
                    channel.send(
                        "action",
                        {
                            "obs_seq": message["seq"],
                            "apply_tick": message["apply_tick"],
                            "action": [float(v) for v in action],
                            "decide_s": 0.0,
                        },
                    )
            except (ConnectionError, OSError, ValueError):
                pass
            channel.close()
            time.sleep(0.05)

    thread = threading.Thread(target=main, daemon=True)
    thread.start()
    return thread


def _loop(deployed: Any, **changes: Any) -> ControlLoop:
    env, arm = deployed
    link = Link(LinkConfig(port=0))
    # a test process is not made real-time, and sleeps between ticks
    config = ControlProcessConfig(
        trials=1, seed=7, connect_s=30.0, spin_ms=1.5, realtime=False, **changes
    )
    return ControlLoop(config, env, arm, arm.clock, link)


def test_a_run_through_the_loop_succeeds_with_every_action_on_time(
    deployed: Any, onnx_dir: Path
) -> None:
    loop = _loop(deployed)
    _decision_thread(loop.link.port, onnx_dir)
    report = loop.run()
    record = report["records"][0]
    assert record["is_success"] and report["stale_actions"] == 0 and report["resends"] == 0
    assert record["steps"] == len(loop.round_trip_s) and report["protocol_errors"] == 0


def _send_garbage(kind: str) -> Behaviour:
    def behaviour(channel: Channel, count: int) -> bool:
        if count != 3:
            return True
        if kind == "malformed":
            channel.sock.sendall(b"GET / HTTP/1.1\r\n\r\n")
        elif kind == "oversized":
            channel.sock.sendall(HEADER.pack(MAGIC, VERSION, 4, 0, 1 << 30))
        else:  # truncated: half a frame, then the connection goes
            frame = encode(
                "action",
                {
                    "seq": 9,
                    "t_sent": 0.0,
                    "obs_seq": 0,
                    "apply_tick": 0,
                    "action": [0.0] * 6,
                    "decide_s": 0.0,
                },
            )
            channel.sock.sendall(frame[: len(frame) // 2])
        time.sleep(0.05)
        return False

    return behaviour


@pytest.mark.parametrize("kind", ["malformed", "oversized", "truncated"])
def test_a_bad_frame_is_counted_the_connection_reset_and_the_run_goes_on(
    deployed: Any, onnx_dir: Path, kind: str
) -> None:
    loop = _loop(deployed)
    _decision_thread(loop.link.port, onnx_dir, _send_garbage(kind))
    report = loop.run()
    assert report["protocol_errors"] == 1, report["protocol_error_reasons"]
    assert report["connections"] == 2 and report["resumed"] == 1
    assert report["records"][0]["is_success"]


def test_a_decision_process_that_reconnects_in_time_resumes_the_assembly(
    deployed: Any, onnx_dir: Path
) -> None:
    def crash_once(channel: Channel, count: int) -> bool:
        return count != 4  # the fourth observation is never answered: the socket closes

    loop = _loop(deployed)
    _decision_thread(loop.link.port, onnx_dir, crash_once)
    report = loop.run()
    assert report["resumed"] == 1 and report["connections"] == 2
    assert report["protocol_errors"] == 0 and report["records"][0]["is_success"]


def test_a_hostile_hello_during_a_reconnect_is_refused_and_the_assembly_resumes(
    deployed: Any, onnx_dir: Path
) -> None:
    loop = _loop(deployed)
    hostile: list[socket.socket] = []

    def crash_with_a_neighbour(channel: Channel, count: int) -> bool:
        if count != 4:
            return True
        channel.close()  # the decision process is gone...
        # ...and while the arm holds for its reconnect, a neighbour's hello of a non-ASCII token
        sock = socket.create_connection(("127.0.0.1", loop.link.port), timeout=5.0)
        fields = {"seq": 0, "t_sent": 0.0, "token": "s3crét", "role": "decision"}
        text = json.dumps(fields).encode()
        payload = len(text).to_bytes(4, "big") + text
        sock.sendall(HEADER.pack(MAGIC, VERSION, 1, 0, len(payload)) + payload)
        hostile.append(sock)
        return False  # the real one reconnects 50 ms later

    _decision_thread(loop.link.port, onnx_dir, crash_with_a_neighbour)
    report = loop.run()
    assert report["resumed"] == 1 and report["connections"] == 2
    assert report["refused_connections"] == 1 and report["bad_tokens"] == 1
    assert report["aborted"] is None and report["records"][0]["steps"] >= 4
    for sock in hostile:
        sock.close()


def test_a_killed_decision_process_stops_the_motion_lifts_the_peg_and_says_so(
    deployed: Any, onnx_dir: Path
) -> None:
    env, arm = deployed
    loop = _loop(deployed, reconnect_s=0.3)
    ticks: list[tuple[int, bool, tuple[float, ...]]] = []
    advance = arm.inner.advance

    def recording() -> tuple[float, ...]:
        ticks.append((arm.clock.tick, arm.frozen, tuple(arm.commanded)))
        return advance()

    arm.inner.advance = recording
    process = mp.get_context("spawn").Process(
        target=decision_main, args=(DecisionConfig(port=loop.link.port, onnx=str(onnx_dir)),)
    )
    process.start()
    killed: dict[str, float] = {}

    def killer() -> None:
        while loop.link.channel is None or loop.link.channel.seq < 5:
            time.sleep(0.001)
        time.sleep(0.03)  # inside the fifth step
        process.kill()
        process.join()  # gone, its socket closed by the kernel (a big process takes a while)
        killed["tick"] = arm.clock.tick

    threading.Thread(target=killer, daemon=True).start()
    try:
        with pytest.raises(DecisionLostError, match=r"lifted 30 mm clear"):
            loop.run()
    finally:
        arm.inner.advance = advance
        process.join(timeout=5)
    frozen = [k for k, (_, is_frozen, _) in enumerate(ticks) if is_frozen]
    first = frozen[0]
    assert ticks[first][0] - killed["tick"] <= 1  # the motion stops within a tick
    held = {q for _, is_frozen, q in ticks[first:] if is_frozen}
    assert len(held) == 1  # no motion after the freeze
    z_held = env.search.controller.kinematics.forward(np.array(ticks[first][2]))[0][2]
    z_end = env.search.controller.kinematics.forward(np.array(arm.commanded))[0][2]
    assert z_end - z_held == pytest.approx(0.030, abs=1e-3)


def test_a_hello_with_the_wrong_token_is_refused_and_counted() -> None:
    link = Link(LinkConfig(port=0, token="s3cret"))
    results: list[str] = []

    def client(token: str) -> None:
        channel = Channel(socket.create_connection(("127.0.0.1", link.port), timeout=5.0))
        channel.send("hello", {"token": token, "role": "decision"})
        results.append(channel.receive(timeout_s=5.0).kind)
        channel.close()

    thread = threading.Thread(target=client, args=("guess",))
    thread.start()
    assert not link.accept(0.5, {"tick_s": 0.005, "ticks_per_step": 25, "features": {}})
    thread.join()
    thread = threading.Thread(target=client, args=("s3cret",))
    thread.start()
    assert link.accept(5.0, {"tick_s": 0.005, "ticks_per_step": 25, "features": {}})
    thread.join()
    assert results == ["bye", "welcome"] and link.counts.bad_tokens == 1
    link.close()
