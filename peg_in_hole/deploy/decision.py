"""The decision process: both stages' policies on ONNX Runtime, answering the control process.

It connects to the control process, says hello (with the shared token), and then answers each
observation with an action for the tick the observation names. The control process measures;
this process builds the policy's observation from the measurements
(:class:`ObservationBuilder`): the stage's Eq. 25 features of the raw pose and wrench (mm, deg,
N, N·m, in the hole frame), the stage flag, and the masks the U-Net makes of the camera
frames. The search policy answers while the stage is the search, the insertion policy after
the hand-off (phased learning's two skills), each behind its folded-in normalizer. A ``reset``
observation starts both policies over. It stops at the control process's bye, or when the
connection goes.
"""

from __future__ import annotations

import gc
import json
import select
import signal
import socket
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peg_in_hole.agents.policies import BasePolicy
from peg_in_hole.deploy.artifacts import load_assembly
from peg_in_hole.deploy.cameras import unpack_view
from peg_in_hole.deploy.messages import (
    MAX_BYTES,
    Channel,
    ConnectionClosedError,
    Message,
    ProtocolError,
)
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter
from peg_in_hole.envs.assembly import STAGE_FLAGS, STAGES
from peg_in_hole.envs.features import FeatureMap, maps_to_dict
from peg_in_hole.vision.rectify import level_masks
from peg_in_hole.vision.render import PEG


@dataclass(frozen=True)
class DecisionConfig:
    """Where the control process is, and which policies answer it."""

    host: str = "127.0.0.1"
    """The control process's address."""
    port: int = 47650
    """Its port."""
    token: str = ""
    """The secret its hello carries: the run's own (handed to this process in its spawn
    arguments), or the shared token of a control process elsewhere."""
    onnx: str = "runs/deploy/onnx"
    """Folder of the exported policies (``peg-in-hole export onnx``)."""
    connect_s: float = 30.0
    """How long to keep trying to connect."""
    spin_ms: float = 0.0
    """Poll the socket without sleeping from this long before the next observation is due
    until as long after it (0: block in the kernel until it comes). The next one is due a step
    after the tick the last action applied from; a process woken from sleep starts later."""


class ObservationBuilder:
    """Raw measurements → the assembly observation's 13 features: the stage's
    :class:`~peg_in_hole.envs.features.FeatureMap` (from the ONNX manifest) and the stage flag
    (−1 search, +1 insertion), as the assembly env builds them."""

    def __init__(self, maps: Mapping[str, Mapping[str, Any]]) -> None:
        if set(maps) != set(STAGES):
            raise ValueError(f"feature maps must name the stages {STAGES}, got {sorted(maps)}")
        self.maps = {stage: FeatureMap.from_dict(maps[stage]) for stage in STAGES}
        self._flags = {stage: float(flag) for stage, flag in STAGE_FLAGS.items()}

    @classmethod
    def load(cls, folder: str | Path) -> ObservationBuilder:
        """The maps of an export's ``manifest.json``."""
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
        if "features" not in manifest:
            raise ValueError(
                f"{folder}/manifest.json has no feature maps (an older export): run "
                f"`peg-in-hole export onnx --out {folder}`"
            )
        return cls(manifest["features"])

    def as_dict(self) -> dict[str, dict[str, Any]]:
        """The maps as the manifest and the control process's welcome write them."""
        return maps_to_dict(self.maps)

    def __call__(self, stage: str, raw: Sequence[float]) -> np.ndarray:
        """The features of ``raw`` in ``stage`` and the stage flag, float32 (the numbers the
        assembly env's observation holds; ``raw`` is finite, as the protocol checks)."""
        if stage not in self.maps:
            raise ProtocolError(f"an observation's stage must be one of {STAGES}, got {stage!r}")
        if len(raw) != 12:
            raise ProtocolError(f"an observation's raw measurement has 12 values, got {len(raw)}")
        values = self.maps[stage].values(raw)
        values.append(self._flags[stage])
        return np.array(values, dtype=np.float32)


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
    channel: Channel,
    policy: BasePolicy,
    builder: ObservationBuilder,
    segmenter: Any = None,
    token: str = "",
    spin_s: float = 0.0,
) -> dict[str, Any]:
    """Say hello and answer observations until bye; returns what it did. Each observation's
    features are built by ``builder``; its camera frames are segmented into the search
    policy's masks by ``segmenter``. A control process whose feature maps (in its welcome)
    differ from ``builder``'s is refused: its measurements would be read wrongly."""
    channel.send("hello", {"token": token, "role": "decision"})
    welcome = channel.receive(timeout_s=10.0)
    if welcome.kind != "welcome":
        reason = welcome.fields.get("reason", welcome.kind)
        raise ConnectionClosedError(f"the control process refused the connection: {reason}")
    if welcome.fields.get("features") != builder.as_dict():
        raise ConnectionClosedError(
            "the control process's observation bounds (its feature maps) differ from the "
            "exported policies' manifest: export again with the same env settings"
        )
    tick_s = float(welcome.fields["tick_s"])
    step_ticks = int(welcome.fields["ticks_per_step"])
    answered, decide, due = 0, [], 0.0
    while True:
        if spin_s > 0:
            _await(channel.sock, due - spin_s, due + spin_s)
        message = channel.receive(timeout_s=None)
        received = time.perf_counter()
        if message.kind == "bye":
            break
        if message.kind != "observation":
            raise ProtocolError(f"expected an observation, got {message.kind}")
        if message["reset"]:
            policy.reset()
        masks = observed_masks(message, segmenter)
        obs = {
            "masks": masks if masks is not None else np.zeros((2, 1, 1), np.uint8),
            "features": builder(message["stage"], message["raw"]),
        }
        action = policy.act(obs)
        spent = time.perf_counter() - received
        channel.send(
            "action",
            {
                "obs_seq": message["seq"],
                "apply_tick": message["apply_tick"],
                "action": [float(v) for v in action],
                "decide_s": spent,
                # the host's monotonic clock, which both processes read: the legs of the trip
                "t_received": received,
                "t_replied": time.perf_counter(),
            },
        )
        answered += 1
        decide.append(spent)
        due = received + (message["apply_tick"] - message["tick"] + step_ticks) * tick_s
    return {"answered": answered, "decide_s": decide}


def _await(sock: socket.socket, spin_from: float, spin_until: float) -> None:
    """Sleep in the kernel until ``spin_from`` (``perf_counter`` time), then poll without
    sleeping until ``spin_until``; back as soon as ``sock`` is readable."""
    now = time.perf_counter()
    if now >= spin_until:
        return
    if spin_from > now:
        ready, _, _ = select.select([sock], [], [], spin_from - now)
        if ready:
            return
    while time.perf_counter() < spin_until:
        ready, _, _ = select.select([sock], [], [], 0.0)
        if ready:
            return


def observed_masks(message: Message, segmenter: Any) -> NDArray[np.uint8] | None:
    """The search policy's masks of an observation: its ``masks``, or its camera ``frames``
    segmented, or its ``view`` (frames with their rectification onto the measured face)
    segmented and rectified as the env rectifies them; None when it carries none (the
    insertion's)."""
    frames, masks, view = (message.array(n) for n in ("frames", "masks", "view"))
    level: tuple[Any, Any] | None = None
    if view is not None:
        try:
            frames, maps, peg = unpack_view(view)
        except ValueError as err:
            raise ProtocolError(str(err)) from None
        level = maps, peg
    if frames is not None:
        if segmenter is None:
            raise ProtocolError("camera frames arrived, but no segmenter is loaded")
        masks = segmenter.predict(frames)
        if level is not None:
            masks = level_masks(masks, *level, PEG)
    return masks


def warm_up(policy: BasePolicy, segmenter: Any) -> None:
    """One call of each network before serving (a first call allocates)."""
    masks = segmenter.predict(np.zeros((2, 64, 64, 3), np.uint8))
    features = np.zeros(13, np.float32)
    for stage in (-1.0, 1.0):
        features[-1] = stage
        policy.act({"masks": masks, "features": features})
    policy.reset()


def decision_process(config: DecisionConfig) -> None:
    """A process target: :func:`decision_main`, its status the process's exit status. Ctrl-C
    is ignored: the run's parent handles it, and the control process's bye ends this one."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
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
    builder = ObservationBuilder.load(folder)
    warm_up(policy, segmenter)
    gc.collect()
    gc.freeze()  # the loaded graphs are never scanned again: collections stay short
    try:
        channel = connect(config)
    except ConnectionClosedError as err:
        print(f"decision: {err}", flush=True)
        return 1
    try:
        serve(channel, policy, builder, segmenter, config.token, config.spin_ms * 1e-3)
    except (ConnectionClosedError, ProtocolError) as err:
        print(f"decision: {err}", flush=True)
        return 1
    finally:
        channel.close()
    return 0


__all__ = [
    "DecisionConfig",
    "ObservationBuilder",
    "connect",
    "decision_main",
    "decision_process",
    "observed_masks",
    "serve",
    "warm_up",
]
