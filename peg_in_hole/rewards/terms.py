"""Named reward terms and input checks shared by the search and insertion rewards."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

FloatOrArray = Any
"""A Python float or a NumPy float array."""


@dataclass(frozen=True)
class RewardTerms:
    """A reward broken into its named terms; ``total == sum(weights[k] * terms[k])``."""

    terms: Mapping[str, FloatOrArray]
    """Each unweighted term, by name."""
    weights: Mapping[str, float]
    """The weight of each term, by the same names."""
    total: FloatOrArray
    """The weighted sum of the terms."""

    def as_info(self, prefix: str = "reward_") -> dict[str, FloatOrArray]:
        """The terms and the total as flat ``info`` entries, e.g. ``reward_quality``."""
        info = {f"{prefix}{name}": value for name, value in self.terms.items()}
        info[f"{prefix}total"] = self.total
        return info


def weighted_total(terms: Mapping[str, FloatOrArray], weights: Mapping[str, float]) -> RewardTerms:
    """Combine ``terms`` with ``weights`` (same keys) into a :class:`RewardTerms`."""
    total: FloatOrArray = 0.0
    for name, value in terms.items():
        total = total + weights[name] * value
    return RewardTerms(terms=terms, weights=weights, total=total)


def as_inputs(**named: Any) -> tuple[FloatOrArray, ...]:
    """Check that every named input is finite and return them as floats or one-shaped arrays.

    Python and NumPy scalars (and 0-d arrays) come back as floats; anything else comes back as
    float64 arrays broadcast to one shape. Raises ``ValueError`` naming the first bad input.
    """
    values = tuple(named.values())
    if all(type(v) is float or type(v) is int for v in values):
        for name, v in named.items():
            if not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        return tuple(float(v) for v in values)
    arrays = []
    for name, v in named.items():
        try:
            a = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number or an array of numbers, got {v!r}") from None
        if not np.isfinite(a).all():
            raise ValueError(f"{name} must be finite; it holds NaN or infinite values")
        arrays.append(a)
    if all(a.ndim == 0 for a in arrays):
        return tuple(float(a) for a in arrays)
    try:
        return tuple(np.broadcast_arrays(*arrays))
    except ValueError:
        shapes = ", ".join(f"{n} {a.shape}" for n, a in zip(named, arrays, strict=True))
        raise ValueError(
            f"inputs must have one shape (or broadcast to one); got {shapes}"
        ) from None


def check_positive(name: str, value: float) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a finite number > 0."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def check_finite(name: str, value: float) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` is a finite number."""
    if not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def clip01(x: FloatOrArray) -> FloatOrArray:
    """``x`` clamped to [0, 1]; a float stays a float."""
    if isinstance(x, float):
        return 0.0 if x < 0.0 else 1.0 if x > 1.0 else x
    return np.clip(x, 0.0, 1.0)


def completion(
    k: FloatOrArray, success: FloatOrArray, max_steps: int, w_quality: float, w_time: float
) -> FloatOrArray:
    """Σ_{k'=k+1}^{K} (w_q − w_t·k'/K) where ``success``, else 0: the steps left, paid as the best.

    Both stage rewards pay a positive quality every step, so an episode that ends in success
    forfeits what waiting near the goal would have earned; adding this on the success step
    (the most any continuation could earn with quality ≤ 1) makes succeeding early never worse.
    """
    left = np.maximum(max_steps - np.asarray(k, dtype=np.float64), 0.0)
    # Σ k' over k+1 … K = (K(K+1) − k(k+1)) / 2
    sum_k = (max_steps * (max_steps + 1) - np.asarray(k) * (np.asarray(k) + 1)) / 2.0
    value = np.where(
        np.asarray(success, dtype=bool), w_quality * left - w_time * sum_k / max_steps, 0.0
    )
    return float(value) if value.ndim == 0 else value


def check_step_limit(reward_steps: object, task_steps: int, default: int) -> None:
    """A reward's ``max_steps`` is its task's step limit, filled in by the env from
    ``task.max_steps``: a value other than the field's ``default`` or the task's would never
    take effect, so it is refused with the key that does."""
    if reward_steps not in (default, task_steps):
        raise ValueError(
            f"reward.max_steps is the task's step limit and cannot be set (got {reward_steps!r}): "
            f"set task.max_steps instead (now {task_steps})"
        )
