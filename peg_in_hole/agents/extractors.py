"""The search policy's features extractor in the shape of the paper's Fig. 10.

The two segmented views are stacked one above the other; the 12 pose and F/T features are
encoded by a linear layer into rows of the image's width and appended below them (at the
paper's 256-pixel views: 2·256 + 12 = 524 rows × 256 columns); one convolutional layer and two
fully connected layers follow. Each view's classes enter as two binary planes (peg, hole), so
the convolution sees where each object is, not an arbitrary class number.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

FEATURE_ROWS = 12
"""Rows the 12 features are encoded into (one per feature in the paper's figure)."""


@dataclass(frozen=True)
class ExtractorConfig:
    """Sizes of the search policy's features extractor (:class:`SearchExtractor`); the defaults
    are the shipped search policy's. The insertion's flat observation has no extractor to size."""

    channels: int = 16
    """Output channels of the convolution."""
    hidden: int = 256
    """Units of the first fully connected layer, which reads every convolution output: at the
    defaults 2.1 M of the extractor's 2.1 M weights, and what a decision step spends its time on
    (``benchmarks/search_net_size.py``)."""
    features_dim: int = 128
    """Units of the second fully connected layer: the features the actor and critic read."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name, value in asdict(self).items():
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"extractor.{name} must be an integer >= 1, got {value!r}")


class SearchExtractor(BaseFeaturesExtractor):
    """Dict(masks (n_cam, H, W) classes, features (n,)) → (features_dim,)."""

    def __init__(
        self,
        observation_space: spaces.Dict,
        features_dim: int = 128,
        channels: int = 16,
        hidden: int = 256,
    ) -> None:
        super().__init__(observation_space, features_dim)
        n_cam, h, w = observation_space["masks"].shape or (0, 0, 0)
        n_feat = int((observation_space["features"].shape or (0,))[0])
        self.width = w
        self.encode = nn.Linear(n_feat, 2 * FEATURE_ROWS * w)  # two planes of rows
        self.conv = nn.Sequential(nn.Conv2d(2, channels, kernel_size=8, stride=4), nn.ReLU())
        with torch.no_grad():
            n_flat = self.conv(torch.zeros(1, 2, n_cam * h + FEATURE_ROWS, w)).numel()
        self.fc = nn.Sequential(
            nn.Flatten(),
            nn.Linear(n_flat, hidden),
            nn.ReLU(),
            nn.Linear(hidden, features_dim),
            nn.ReLU(),
        )

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        masks = obs["masks"]  # (B, n_cam, H, W) class numbers as floats
        b = masks.shape[0]
        stacked = masks.reshape(b, -1, self.width)  # views one above the other
        planes = torch.stack((stacked == 1, stacked == 2), dim=1).float()  # (B, 2, n_cam·H, W)
        rows = self.encode(obs["features"]).reshape(b, 2, FEATURE_ROWS, self.width)
        image = torch.cat((planes, rows), dim=2)  # (B, 2, n_cam·H + 12, W)
        out: torch.Tensor = self.fc(self.conv(image))
        return out


def policy_for(
    observation_space: Any, extractor: ExtractorConfig | None = None
) -> tuple[str, dict[str, Any]]:
    """The SB3 policy name and extra policy kwargs for an observation space (``extractor``:
    the search extractor's sizes, default :class:`ExtractorConfig`)."""
    if isinstance(observation_space, spaces.Dict):
        sizes = asdict(ExtractorConfig() if extractor is None else extractor)
        return "MultiInputPolicy", {
            "features_extractor_class": SearchExtractor,
            "features_extractor_kwargs": sizes,
        }
    return "MlpPolicy", {}
