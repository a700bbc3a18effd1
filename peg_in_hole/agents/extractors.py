"""The search policy's features extractor in the shape of the paper's Fig. 10.

The two segmented views are stacked one above the other; the 12 pose and F/T features are
encoded by a linear layer into rows of the image's width and appended below them (at the
paper's 256-pixel views: 2·256 + 12 = 524 rows × 256 columns); one convolutional layer and two
fully connected layers follow. Each view's classes enter as two binary planes (peg, hole), so
the convolution sees where each object is, not an arbitrary class number.
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

FEATURE_ROWS = 12
"""Rows the 12 features are encoded into (one per feature in the paper's figure)."""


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


def policy_for(observation_space: Any) -> tuple[str, dict[str, Any]]:
    """The SB3 policy name and extra policy kwargs for an observation space."""
    if isinstance(observation_space, spaces.Dict):
        return "MultiInputPolicy", {"features_extractor_class": SearchExtractor}
    return "MlpPolicy", {}
