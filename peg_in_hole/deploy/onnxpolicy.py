"""The two stages' policies as ONNX graphs, normalization folded in, run with ONNX Runtime.

:func:`export_policy` writes one SB3 PPO model (an MLP on 12 features, or the search's
``SearchExtractor`` on masks and features) as a graph that takes the raw observation, applies
the frozen ``VecNormalize`` statistics to the features (``clip((x - mean) / sqrt(var + eps))``),
runs the deterministic actor and clips the action to the action space: what
:meth:`~peg_in_hole.agents.policies.ModelPolicy.act` returns. :class:`OnnxPolicy` runs it on one
thread; the U-Net's graph (:func:`export_segmenter`, :class:`OnnxSegmenter`) is
:mod:`peg_in_hole.vision.unet_onnx`'s, which the env runs too. The
folder of all three graphs and its manifest: :mod:`peg_in_hole.deploy.artifacts`.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from numpy.typing import NDArray
from torch import nn

from peg_in_hole.agents.policies import BasePolicy, ModelPolicy
from peg_in_hole.io import atomic_path
from peg_in_hole.vision.unet_onnx import OnnxSegmenter, cpu_session, export_graph, export_segmenter

GRAPH_FORMAT = 2
"""How :func:`export_policy` builds a graph, as the manifest records it; a folder written in
another is exported again (:func:`~peg_in_hole.deploy.artifacts.ensure_onnx`). 2: the search's first
fully connected layer gathers the weights of its nonzero inputs (:class:`_GatherLinear`)."""


class _GatherLinear(nn.Module):
    """A linear layer on one row that reads only the weights its input's nonzeros multiply (for
    ONNX: ``NonZero``, ``Gather``, ``MatMul``). The search's first fully connected layer reads
    the ReLU'd convolution of two mask planes: about 180 of its 8,160 inputs are nonzero on the
    deployed scene, so it reads 0.2 of its 8.4 MB of weights. Exact: the skipped products are
    zeros (the action moves by float rounding, 4e-7 measured; docs/deploy-measurements.md)."""

    def __init__(self, linear: nn.Linear) -> None:
        super().__init__()
        self.weight_t = nn.Buffer(linear.weight.detach().t().contiguous())  # a row per input
        bias = linear.bias if linear.bias is not None else torch.zeros(linear.out_features)
        self.bias = nn.Buffer(bias.detach().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        row = x[0]
        used = torch.nonzero(row).squeeze(1)
        out = row.index_select(0, used) @ self.weight_t.index_select(0, used) + self.bias
        return out.unsqueeze(0)


class _Folded(nn.Module):
    """Normalizer + actor + clip of one SB3 actor-critic policy, as one torch module (one
    observation a call). With ``gather``, the search's first fully connected layer becomes a
    :class:`_GatherLinear` (on a copy: the loaded policy is left as it is)."""

    def __init__(self, policy: ModelPolicy, gather: bool = True) -> None:
        super().__init__()
        self.policy = policy.model.policy
        self.dict_obs = isinstance(policy.model.observation_space, spaces.Dict)
        if self.dict_obs and gather:
            self.policy = copy.deepcopy(self.policy)
            fc = self.policy.pi_features_extractor.fc
            fc[1] = _GatherLinear(fc[1])
        norm = policy.normalizer
        n = 12
        mean, scale, clip = np.zeros(n), np.ones(n), np.inf
        if norm is not None and norm.norm_obs:
            rms = norm.obs_rms["features"] if self.dict_obs else norm.obs_rms
            mean, scale = rms.mean, 1.0 / np.sqrt(rms.var + norm.epsilon)
            clip = float(norm.clip_obs)
        self.mean = nn.Buffer(torch.tensor(mean, dtype=torch.float32))
        self.scale = nn.Buffer(torch.tensor(scale, dtype=torch.float32))
        self.clip = float(min(clip, 1e9))
        space = policy.model.action_space
        self.low = nn.Buffer(torch.tensor(space.low, dtype=torch.float32))
        self.high = nn.Buffer(torch.tensor(space.high, dtype=torch.float32))

    def _act(self, obs: Any) -> torch.Tensor:
        p = self.policy
        latent = p.mlp_extractor.forward_actor(p.extract_features(obs, p.pi_features_extractor))
        out: torch.Tensor = torch.maximum(torch.minimum(p.action_net(latent), self.high), self.low)
        return out

    def forward(self, features: torch.Tensor, masks: torch.Tensor | None = None) -> torch.Tensor:
        x = torch.clamp((features - self.mean) * self.scale, -self.clip, self.clip)
        return self._act({"masks": masks, "features": x} if masks is not None else x)


def export_policy(policy: ModelPolicy, path: str | Path, gather: bool = True) -> Path:
    """Write ``policy`` (a loaded PPO model and its normalizer) as ONNX to ``path``;
    ``gather=False`` keeps the search's first layer dense (format 1, for comparison)."""
    folded = _Folded(policy, gather).eval()
    features = torch.zeros(1, 12)
    inputs: tuple[torch.Tensor, ...] = (features,)
    names = ["features"]
    if folded.dict_obs:
        shape = policy.model.observation_space["masks"].shape
        inputs = (features, torch.zeros(1, *shape))
        names.append("masks")
    return _export(folded, inputs, path, input_names=names, output_names=["action"])


INT8_OPS = ("MatMul", "Gemm")
"""The operators whose weights :func:`quantize_graph` stores as int8: the matrix products. The
search's convolution stays float, as ONNX Runtime's integer convolution is slower than its float
one on this machine (docs/deploy-measurements.md)."""


INT8_VARIANTS: dict[str, dict[str, Any]] = {
    "s8": {"weight_type": "QInt8", "reduce_range": False},
    "s8-7bit": {"weight_type": "QInt8", "reduce_range": True},
    "u8": {"weight_type": "QUInt8", "reduce_range": False},
}
"""How :func:`quantize_graph` can store the weights (ONNX Runtime's ``quantize_dynamic``
arguments; the activations are u8 in all): ``s8`` as signed 8-bit, ``s8-7bit`` as signed 7-bit
(``reduce_range``), ``u8`` as unsigned 8-bit (its U8U8 kernels). ONNX Runtime's U8S8 kernel on
x86 without VNNI sums each pair of u8 x s8 products into int16, which ``s8`` weights can
saturate (an action off by 0.17 on an AVX2 processor) and 7-bit ones cannot; its U8U8 kernels
widen to 16 bits first and never saturate. ``benchmarks/onnx_int8.py`` measures each."""

INT8_VARIANT = "u8"
"""The weights :func:`quantize_graph` stores by default: of :data:`INT8_VARIANTS`, the ones
whose products no processor's kernel saturates, at 8 bits (``benchmarks/onnx_int8.py``,
results/deploy/int8/)."""


def quantize_graph(path: str | Path, variant: str = INT8_VARIANT) -> Path:
    """Store the weights of ``path``'s matrix products as 8-bit integers, in place: ONNX
    Runtime's dynamic quantization (per output channel; each call quantizes the activations it
    multiplies), the weights as :data:`INT8_VARIANTS` ``[variant]``. In the default search
    graph the first fully connected layer gathers its weights at run time
    (:class:`_GatherLinear`), so its product stays float; the dense graph's is int8. The actions
    move by up to a few hundredths (tested); the assembly measured with them is in
    docs/deploy-measurements.md."""
    import logging

    from onnxruntime.quantization import QuantType, quantize_dynamic

    if variant not in INT8_VARIANTS:
        raise ValueError(f"int8 variant must be one of {list(INT8_VARIANTS)}, got {variant!r}")
    settings = INT8_VARIANTS[variant]
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)  # its advice to pre-process the graph first, on every call
    try:
        with atomic_path(path) as tmp:
            quantize_dynamic(
                Path(path),
                Path(tmp),
                weight_type=QuantType[settings["weight_type"]],
                reduce_range=settings["reduce_range"],
                per_channel=True,
                op_types_to_quantize=list(INT8_OPS),
            )
    finally:
        root.setLevel(level)
    return Path(path)


def _export(
    module: nn.Module, inputs: tuple[torch.Tensor, ...], path: str | Path, **names: Any
) -> Path:
    """``torch.onnx.export`` of ``module`` to ``path``, written atomically."""
    with atomic_path(path) as tmp:
        export_graph(module, inputs, tmp, **names)
    return Path(path)


class OnnxPolicy(BasePolicy):
    """One exported stage policy on ONNX Runtime (one thread): raw observation → action.

    Each call writes the observation into input buffers bound to the session once, and the
    session writes the action into a bound output buffer (ONNX Runtime's I/O binding): no
    arrays are made per call but the returned copy (about 5 µs saved a call)."""

    def __init__(self, path: str | Path) -> None:
        self.session = cpu_session(path)
        self.inputs = [i.name for i in self.session.get_inputs()]
        self._buffers = {
            i.name: np.zeros(_fixed(i.shape), np.float32) for i in self.session.get_inputs()
        }
        output = self.session.get_outputs()[0]
        self._action = np.zeros(_fixed(output.shape), np.float32)
        self._binding = self.session.io_binding()
        for name, buffer in self._buffers.items():
            self._binding.bind_cpu_input(name, buffer)
        self._binding.bind_output(
            output.name, "cpu", 0, np.float32, self._action.shape, self._action.ctypes.data
        )

    def act(self, obs: Any) -> NDArray[np.float32]:
        dict_obs = isinstance(obs, dict)
        self._buffers["features"][0] = obs["features"] if dict_obs else obs
        if "masks" in self._buffers:
            masks = obs["masks"] if dict_obs else None
            if masks is None:
                raise ValueError("this policy's observation needs masks")
            np.copyto(self._buffers["masks"][0], masks, casting="unsafe")
        self.session.run_with_iobinding(self._binding)
        action: NDArray[np.float32] = self._action[0].copy()
        return action


def _fixed(shape: list[Any]) -> list[int]:
    """A graph input's shape with any named (dynamic) axis as 1: one observation a call."""
    return [d if isinstance(d, int) else 1 for d in shape]


__all__ = [
    "GRAPH_FORMAT",
    "INT8_VARIANT",
    "INT8_VARIANTS",
    "OnnxPolicy",
    "OnnxSegmenter",
    "export_policy",
    "export_segmenter",
    "quantize_graph",
]
