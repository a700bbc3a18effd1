"""Eq. 25 as one object: a stage's raw observation (mm, deg, N, N·m) → the policy's features.

Both sides of a deployment run the same code: the stage envs build their observations with a
:class:`FeatureMap`, and the decision process of ``peg-in-hole run`` builds them from the control
process's measurements with the same map, whose bounds travel in the ONNX manifest
(:meth:`FeatureMap.to_dict`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


class FeatureMap:
    """``raw`` (12,) → ``clip(raw · 2 / (high − low) − 1 − 2 · low / (high − low), −1, 1)`` as
    float32, NaN → 0, entries ``select`` (start, stop) of it."""

    def __init__(
        self, low: Sequence[float], high: Sequence[float], select: tuple[int, int] = (0, 12)
    ) -> None:
        self.low = np.array(low, dtype=np.float64)
        self.high = np.array(high, dtype=np.float64)
        self.span = self.high - self.low
        if self.low.shape != (12,) or self.span.shape != (12,) or not (self.span > 0).all():
            raise ValueError("a feature map needs 12 lower and 12 higher bounds, high > low")
        start, stop = select
        if not 0 <= start < stop <= 12:
            raise ValueError(f"select must be (start, stop) within 0..12, got {select!r}")
        self.select = (int(start), int(stop))
        self._scale = 2.0 / self.span  # Eq. 25 with [a, b] = [-1, 1]
        self._shift = -1.0 - self.low * self._scale
        self._pairs = list(zip(self._scale.tolist(), self._shift.tolist(), strict=True))[start:stop]

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        """The features of ``raw`` (float32, ``stop − start`` entries)."""
        out = np.asarray(raw, dtype=np.float64) * self._scale + self._shift
        np.maximum(out, -1.0, out=out)
        np.minimum(out, 1.0, out=out)
        if not np.isfinite(out).all():
            out = np.nan_to_num(out, nan=0.0)
        start, stop = self.select
        features: np.ndarray = out[start:stop].astype(np.float32)
        return features

    def values(self, raw: Sequence[float]) -> list[float]:
        """The selected features of a finite ``raw`` in plain Python floats: the numbers of
        :meth:`__call__` before its float32 rounding (the same IEEE operations), at a fraction
        of numpy's per-call cost on 12 values (the decision process's hot path)."""
        start, _ = self.select
        out = []
        for x, (scale, shift) in zip(raw[start:], self._pairs, strict=False):
            v = x * scale + shift
            out.append(-1.0 if v < -1.0 else 1.0 if v > 1.0 else v)
        return out

    def inverse(self, features: np.ndarray) -> np.ndarray:
        """The raw values of all 12 ``features`` (inside the bounds)."""
        out: np.ndarray = self.low + (np.asarray(features, np.float64) + 1.0) * 0.5 * self.span
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready bounds and selection (what :meth:`from_dict` reads)."""
        return {
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "select": list(self.select),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FeatureMap:
        """The map :meth:`to_dict` wrote."""
        start, stop = data["select"]
        return cls(data["low"], data["high"], (int(start), int(stop)))


def maps_to_dict(maps: Mapping[str, FeatureMap]) -> dict[str, dict[str, Any]]:
    """Named maps as the ONNX manifest and the control process's welcome write them (the two
    are compared as written)."""
    return {name: fmap.to_dict() for name, fmap in maps.items()}


__all__ = ["FeatureMap", "maps_to_dict"]
