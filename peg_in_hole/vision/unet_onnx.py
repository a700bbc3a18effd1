"""The U-Net as an ONNX graph on ONNX Runtime: what the search's masks run in the env and on the
robot.

:func:`segmenter_graph` exports a weights file (default: the shipped one) as a graph that takes
uint8 RGB frames (N, H, W, 3) and gives the per-pixel classes (N, H, W) uint8: the frames'
scaling, the network and the argmax in one graph, the same operations as
:meth:`~peg_in_hole.vision.unet.Segmenter.predict`, so the two agree up to float rounding in
the class scores (a pixel whose two best scores are within rounding of each other may differ).
:class:`OnnxSegmenter` runs it on one thread: 2.3 ms for the two 64×64 views where torch takes
3.6 ms (``benchmarks/env_speed.py``). The env builds its graph once a process, in memory;
``export onnx`` writes the same graph to ``unet.onnx`` for the deployment
(:mod:`peg_in_hole.deploy.artifacts`).
"""

from __future__ import annotations

import io
import warnings
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort
import torch
from numpy.typing import NDArray
from torch import nn

from peg_in_hole.io import atomic_path
from peg_in_hole.vision.unet import SHIPPED, load_weights


class _Segment(nn.Module):
    """U-Net on uint8 RGB frames (N, H, W, 3) → per-pixel classes (N, H, W) uint8."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net.eval()

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        x = frames.permute(0, 3, 1, 2).float() / 255.0
        out: torch.Tensor = self.net(x).argmax(dim=1).to(torch.uint8)
        return out


def export_graph(
    module: nn.Module,
    inputs: tuple[torch.Tensor, ...],
    target: str | Path | io.BytesIO,
    **names: Any,
) -> None:
    """``torch.onnx.export`` of ``module`` to a file or a buffer; torch's TorchScript exporter
    (``dynamo=False``) needs only ``onnx``, not ``onnxscript``."""
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
        out = str(target) if isinstance(target, (str, Path)) else target
        torch.onnx.export(module, inputs, out, dynamo=False, opset_version=17, **names)  # type: ignore[arg-type]


def _segment_graph(weights: str | Path | None, target: str | Path | io.BytesIO) -> None:
    net, _ = load_weights(weights)
    axes = {0: "n", 1: "h", 2: "w"}
    export_graph(
        _Segment(net),
        (torch.zeros(2, 64, 64, 3, dtype=torch.uint8),),
        target,
        input_names=["frames"],
        output_names=["classes"],
        dynamic_axes={"frames": axes, "classes": axes},
    )


def export_segmenter(path: str | Path, weights: str | Path | None = None) -> Path:
    """Write the U-Net (default: the shipped weights) as ONNX to ``path``, atomically."""
    with atomic_path(path) as tmp:
        _segment_graph(weights, tmp)
    return Path(path)


@cache
def _graph_of(path: Path, stamp: tuple[int, int]) -> bytes:
    buffer = io.BytesIO()
    _segment_graph(path, buffer)
    return buffer.getvalue()


def segmenter_graph(weights: str | Path | None = None) -> bytes:
    """The ONNX graph of a weights file (default: the shipped one), built once a process for
    each file as it is now (its size and modification time)."""
    path = Path(SHIPPED if weights is None else weights).resolve()
    if not path.is_file():
        load_weights(path)  # the weights loader's own one-line refusal
    stat = path.stat()
    return _graph_of(path, (stat.st_size, stat.st_mtime_ns))


def cpu_session(source: str | Path | bytes) -> ort.InferenceSession:
    """One-thread CPU session of a graph (a file, or the bytes of one); a ``ValueError``
    naming the file when ONNX Runtime cannot read it (missing, cut short, not a graph)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    if isinstance(source, bytes):
        return ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])
    if not Path(source).is_file():
        raise ValueError(f"{source} is missing: export it with `peg-in-hole export onnx`")
    try:
        return ort.InferenceSession(str(source), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # ONNX Runtime's own exception kinds (InvalidProtobuf, Fail, ...)
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(
            f"{source} is not a readable ONNX graph ({reason[:200]}): export it again with "
            "`peg-in-hole export onnx`"
        ) from None


class OnnxSegmenter:
    """The U-Net graph on ONNX Runtime (one thread): what
    :meth:`~peg_in_hole.vision.unet.Segmenter.predict` gives. ``source``: a ``unet.onnx``
    file, or a graph's bytes (:func:`segmenter_graph`)."""

    def __init__(self, source: str | Path | bytes) -> None:
        self.source = source
        self.session = cpu_session(source)

    def __getstate__(self) -> dict[str, Any]:
        return {"source": self.source}  # a session does not copy: a copy opens its own

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["source"])  # type: ignore[misc]

    @classmethod
    def load(cls, weights: str | Path | None = None) -> OnnxSegmenter:
        """The segmenter of a weights file (default: the shipped weights), as a graph."""
        return cls(segmenter_graph(weights))

    def predict(self, rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """(..., H, W, 3) uint8 → (..., H, W) uint8 classes."""
        frames = np.ascontiguousarray(rgb.reshape(-1, *rgb.shape[-3:]), dtype=np.uint8)
        out: NDArray[np.uint8] = self.session.run(None, {"frames": frames})[0]
        return out.reshape(rgb.shape[:-1])


__all__ = ["OnnxSegmenter", "cpu_session", "export_graph", "export_segmenter", "segmenter_graph"]
