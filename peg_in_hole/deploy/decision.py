"""The decision process: both stages' policies on ONNX Runtime, answering the control process.

It connects to the control process, says hello (with the shared token), and then answers each
observation with an action for the tick the observation names: the search policy while the
stage feature says search, the insertion policy after the hand-off (phased learning's two
skills), each behind its folded-in normalizer. A ``reset`` observation starts both policies
over. It stops at the control process's bye, or when the connection goes.
"""

from __future__ import annotations

import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.agents.policies import BasePolicy
from peg_in_hole.deploy.messages import MAX_BYTES, Channel, ConnectionClosedError, ProtocolError
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter, load_assembly


@dataclass(frozen=True)
class DecisionConfig:
    """Where the control process is, and which policies answer it."""

    host: str = "127.0.0.1"
    """The control process's address."""
    port: int = 47650
    """Its port."""
    token: str = ""
    """The shared token (a non-local control process requires one)."""
    onnx: str = "runs/deploy/onnx"
    """Folder of the exported policies (``peg-in-hole export onnx``)."""
    connect_s: float = 30.0
    """How long to keep trying to connect."""


def connect(config: DecisionConfig) -> Channel:
    """A channel to the control process, retried until ``connect_s`` passes."""
    end = time.perf_counter() + config.connect_s
    while True:
        try:
            sock = socket.create_connection((config.host, config.port), timeout=1.0)
            return Channel(sock, MAX_BYTES)
        except OSError as err:
            if time.perf_counter() > end:
                raise ConnectionClosedError(
                    f"no control process at {config.host}:{config.port} ({err.strerror})"
                ) from None
            time.sleep(0.05)


def serve(
    channel: Channel, policy: BasePolicy, segmenter: Any = None, token: str = ""
) -> dict[str, Any]:
    """Say hello and answer observations until bye; returns what it did. Camera frames in an
    observation are segmented into the search policy's masks by ``segmenter``."""
    channel.send("hello", {"token": token, "role": "decision"})
    welcome = channel.receive(timeout_s=10.0)
    if welcome.kind != "welcome":
        reason = welcome.fields.get("reason", welcome.kind)
        raise ConnectionClosedError(f"the control process refused the connection: {reason}")
    answered, decide = 0, []
    while True:
        message = channel.receive(timeout_s=None)
        if message.kind == "bye":
            break
        if message.kind != "observation":
            raise ProtocolError(f"expected an observation, got {message.kind}")
        start = time.perf_counter()
        if message["reset"]:
            policy.reset()
        frames, masks = message.array("frames"), message.array("masks")
        if frames is not None:
            if segmenter is None:
                raise ProtocolError("camera frames arrived, but no segmenter is loaded")
            masks = segmenter.predict(frames)
        obs = {
            "masks": masks if masks is not None else np.zeros((2, 1, 1), np.uint8),
            "features": np.asarray(message["features"], dtype=np.float32),
        }
        action = policy.act(obs)
        spent = time.perf_counter() - start
        channel.send(
            "action",
            {
                "obs_seq": message["seq"],
                "apply_tick": message["apply_tick"],
                "action": [float(v) for v in action],
                "decide_s": spent,
            },
        )
        answered += 1
        decide.append(spent)
    return {"answered": answered, "decide_s": decide}


def warm_up(policy: BasePolicy, segmenter: Any) -> None:
    """One call of each network before serving (a first call allocates)."""
    masks = segmenter.predict(np.zeros((2, 64, 64, 3), np.uint8))
    features = np.zeros(13, np.float32)
    for stage in (-1.0, 1.0):
        features[-1] = stage
        policy.act({"masks": masks, "features": features})
    policy.reset()


def decision_process(config: DecisionConfig) -> None:
    """A process target: :func:`decision_main`, its status the process's exit status."""
    sys.exit(decision_main(config))


def decision_main(config: DecisionConfig) -> int:
    """The decision process's entry point: load the policies, connect, serve; exit status."""
    folder = Path(config.onnx)
    try:
        policy = load_assembly(folder)
    except ValueError as err:
        print(f"decision: {err}", flush=True)
        return 2
    segmenter = OnnxSegmenter(folder / "unet.onnx")
    warm_up(policy, segmenter)
    try:
        channel = connect(config)
    except ConnectionClosedError as err:
        print(f"decision: {err}", flush=True)
        return 1
    try:
        serve(channel, policy, segmenter, config.token)
    except (ConnectionClosedError, ProtocolError) as err:
        print(f"decision: {err}", flush=True)
        return 1
    finally:
        channel.close()
    return 0


__all__ = ["DecisionConfig", "connect", "decision_main", "decision_process", "serve", "warm_up"]
