"""A compact U-Net for the two search views, and the segmenter that runs it in the env.

Written here rather than taken from segmentation-models-pytorch: that library needs torchvision
and timm (torchvision does not import beside the CPU torch build this project installs), and
its encoders are built for 224-pixel photographs, where these are 64-pixel renders of three
classes. The network is the original U-Net's shape (Ronneberger et al., 2015) at a small
width: per level two 3×3 convolutions with batch norm and ReLU, max-pool down, transposed
convolution up, skip connections by concatenation, a 1×1 convolution to the class scores.

Weights are a ``.pt`` file holding the state dict and the architecture (``UNetConfig``), so a
file alone rebuilds its network.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from peg_in_hole.io import atomic_path

SHIPPED = Path(__file__).resolve().parent.parent / "policies" / "unet" / "unet.pt"
"""The trained weights that ship with the package (``peg-in-hole vision train``)."""
SHIPPED_REALISM = SHIPPED.parent.parent / "unet_realism" / "unet.pt"
"""The weights trained on frames a real camera would see (``vision dataset --realism``): what
the search segments with when ``task.camera_realism`` is on (on clean renders the shipped
ones are better: 99.89% IoU against 96.28%)."""


@dataclass(frozen=True)
class UNetConfig:
    """The network's shape."""

    width: int = 16
    """Channels of the first level; each level down doubles them."""
    depth: int = 3
    """Levels (down-samplings + 1); the image side must be divisible by 2**(depth − 1)."""
    classes: int = 3
    """Output classes (background, peg, hole)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("width", "depth", "classes"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < (2 if name == "classes" else 1):
                raise ValueError(f"unet.{name} must be a positive integer, got {value!r}")


def _block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class UNet(nn.Module):
    """(B, 3, H, W) float RGB in [0, 1] → (B, classes, H, W) class scores."""

    def __init__(self, config: UNetConfig | None = None) -> None:
        super().__init__()
        self.config = UNetConfig() if config is None else config
        self.config.validate()
        w = [self.config.width * 2**k for k in range(self.config.depth)]
        self.down = nn.ModuleList(
            [_block(3, w[0])] + [_block(w[k - 1], w[k]) for k in range(1, len(w))]
        )
        self.pool = nn.MaxPool2d(2)
        self.up = nn.ModuleList(
            [nn.ConvTranspose2d(w[k], w[k - 1], 2, stride=2) for k in range(len(w) - 1, 0, -1)]
        )
        self.merge = nn.ModuleList(
            [_block(2 * w[k - 1], w[k - 1]) for k in range(len(w) - 1, 0, -1)]
        )
        self.head = nn.Conv2d(w[0], self.config.classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x - 0.5  # inputs centred on zero
        skips = []
        for k, block in enumerate(self.down):
            x = block(x if k == 0 else self.pool(x))
            skips.append(x)
        for up, merge, skip in zip(self.up, self.merge, reversed(skips[:-1]), strict=True):
            x = merge(torch.cat([up(x), skip], dim=1))
        out: torch.Tensor = self.head(x)
        return out


def to_input(rgb: np.ndarray) -> torch.Tensor:
    """(..., H, W, 3) uint8 frames → (N, 3, H, W) float tensor in [0, 1]."""
    frames = np.ascontiguousarray(rgb.reshape(-1, *rgb.shape[-3:]))
    return torch.from_numpy(frames).permute(0, 3, 1, 2).float().div_(255.0)


def save_weights(net: UNet, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
    """The state dict, the architecture and ``extra`` (metrics, data) in one file, atomically."""
    blob = {"config": asdict(net.config), "state_dict": net.state_dict(), "extra": extra or {}}
    with atomic_path(path) as tmp:
        torch.save(blob, tmp)
    return Path(path)


def load_weights(path: str | Path | None = None) -> tuple[UNet, dict[str, Any]]:
    """The network of a weights file (default: the shipped one), in eval mode, and its extra."""
    path = SHIPPED if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"no U-Net weights at {path} (train them with `peg-in-hole vision train`)")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
        net = UNet(UNetConfig(**blob["config"]))
        net.load_state_dict(blob["state_dict"])
    except Exception as err:  # torch raises many kinds for a bad file
        raise ValueError(
            f"{path} is not a U-Net weights file written by `peg-in-hole vision train` "
            f"({type(err).__name__}: {str(err).splitlines()[0] if str(err) else 'unreadable'})"
        ) from None
    net.eval()
    return net, dict(blob.get("extra", {}))


class Segmenter:
    """Per-pixel classes of RGB frames with a trained U-Net, on the CPU."""

    def __init__(self, net: UNet, threads: int = 1) -> None:
        self.net = net.eval()
        self.threads = threads

    @classmethod
    def load(cls, path: str | Path | None = None) -> Segmenter:
        """The segmenter of a weights file (default: the shipped weights)."""
        net, _ = load_weights(path)
        return cls(net)

    def predict(self, rgb: np.ndarray) -> np.ndarray:
        """(..., H, W, 3) uint8 → (..., H, W) uint8 classes."""
        previous = torch.get_num_threads()
        if self.threads:
            torch.set_num_threads(self.threads)
        try:
            with torch.inference_mode():
                scores = self.net(to_input(rgb))
        finally:
            torch.set_num_threads(previous)
        labels: np.ndarray = scores.argmax(dim=1).to(torch.uint8).numpy()
        return labels.reshape(rgb.shape[:-1])
