"""Overrides of frozen config dataclasses by dotted keys (``scene.hole.clearance_mm=0.5``)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

T = TypeVar("T")


def config_keys(cfg: Any, prefix: str = "") -> list[str]:
    """Every leaf key of a nested dataclass, dotted."""
    keys = []
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            keys += config_keys(value, f"{prefix}{f.name}.")
        else:
            keys.append(f"{prefix}{f.name}")
    return keys


def _coerce(value: Any, current: Any, key: str) -> Any:
    if isinstance(value, str) and not isinstance(current, str):
        try:
            value = json.loads(value)
        except json.JSONDecodeError:
            raise ValueError(
                f"{key} needs a value like {json.dumps(current)!s}, got {value!r}"
            ) from None
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{key} must be true or false, got {value!r}")
        return value
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            raise ValueError(f"{key} must be a list of {len(current)} values, got {value!r}")
        return tuple(_coerce(v, c, key) for v, c in zip(value, current, strict=True))
    if current is not None and not isinstance(value, type(current)):
        raise ValueError(f"{key} must be a {type(current).__name__}, got {value!r}")
    return value


def override(cfg: T, changes: Mapping[str, Any]) -> T:
    """A copy of ``cfg`` with dotted keys replaced; unknown keys are refused with the valid ones.

    String values are parsed as JSON when the field is not a string (``"0.5"`` → 0.5,
    ``"[1, 2]"`` → (1, 2)), so CLI ``--set key=value`` pairs can be passed straight in.
    """
    valid = config_keys(cfg)
    for key, value in changes.items():
        if key not in valid:
            raise ValueError(f"unknown config key {key!r}; valid keys: {', '.join(valid)}")
        cfg = _replace_path(cfg, key.split("."), value, key)
    return cfg


def _replace_path(cfg: Any, path: list[str], value: Any, key: str) -> Any:
    head, *rest = path
    current = getattr(cfg, head)
    new = _replace_path(current, rest, value, key) if rest else _coerce(value, current, key)
    return dataclasses.replace(cfg, **{head: new})


def parse_assignments(pairs: Iterable[str]) -> dict[str, str]:
    """``["a.b=1", ...]`` → ``{"a.b": "1"}``; a pair without ``=`` is refused."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"--set needs key=value, got {pair!r}")
        out[key.strip()] = value.strip()
    return out


def as_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready nested dict of a config dataclass."""
    out: dict[str, Any] = dataclasses.asdict(cfg)
    return out


__all__ = ["as_dict", "config_keys", "override", "parse_assignments"]
