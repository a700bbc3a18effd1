"""Overrides of frozen config dataclasses by dotted keys (``scene.hole.clearance_mm=0.5``)."""

from __future__ import annotations

import dataclasses
import json
import typing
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
    if current == () and isinstance(value, (list, tuple)):  # a list of any length
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            raise ValueError(f"{key} must be a list of {len(current)} values, got {value!r}")
        return tuple(_coerce(v, c, key) for v, c in zip(value, current, strict=True))
    if current is not None and not isinstance(value, type(current)):
        raise ValueError(f"{key} must be a {type(current).__name__}, got {value!r}")
    return value


DERIVED_KEYS = {"reward.max_steps": "task.max_steps"}
"""Keys whose value another key decides (a reward's step limit is its task's): setting one to
anything but that key's value would never take effect, so it is refused."""


def derived(key: str) -> str | None:
    """The key that decides ``key``'s value (same prefix), or None for a key of its own."""
    for leaf, source in DERIVED_KEYS.items():
        if key == leaf or key.endswith("." + leaf):
            return key[: len(key) - len(leaf)] + source
    return None


def override(cfg: T, changes: Mapping[str, Any]) -> T:
    """A copy of ``cfg`` with dotted keys replaced; unknown keys are refused with the valid ones,
    and a :data:`DERIVED_KEYS` key set to another value than the key that decides it.

    String values are parsed as JSON when the field is not a string (``"0.5"`` → 0.5,
    ``"[1, 2]"`` → (1, 2)), so CLI ``--set key=value`` pairs can be passed straight in.
    """
    valid = config_keys(cfg)
    for key, value in changes.items():
        if key not in valid:
            raise ValueError(f"unknown config key {key!r}; valid keys: {', '.join(valid)}")
        cfg = _replace_path(cfg, key.split("."), value, key)
    for key in changes:
        source = derived(key)
        if source is not None and source in valid:
            given, decided = _get_path(cfg, key), _get_path(cfg, source)
            if given != decided:
                raise ValueError(
                    f"{key} follows {source} and cannot be set apart from it (got {given!r}, "
                    f"{source} is {decided!r}): set {source} instead"
                )
    return cfg


def _get_path(cfg: Any, key: str) -> Any:
    for part in key.split("."):
        cfg = getattr(cfg, part)
    return cfg


def _replace_path(cfg: Any, path: list[str], value: Any, key: str) -> Any:
    head, *rest = path
    current = getattr(cfg, head)
    if not rest and value in (None, "null") and _optional(cfg, head):
        return dataclasses.replace(cfg, **{head: None})  # a field that may be None: off
    new = _replace_path(current, rest, value, key) if rest else _coerce(value, current, key)
    return dataclasses.replace(cfg, **{head: new})


def _optional(cfg: Any, name: str) -> bool:
    """Whether the dataclass field ``name`` of ``cfg`` is annotated to allow None."""
    hint = typing.get_type_hints(type(cfg)).get(name)
    return hint is not None and type(None) in typing.get_args(hint)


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


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested dict (``as_dict``'s) as dotted keys → leaf values."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


__all__ = [
    "DERIVED_KEYS",
    "as_dict",
    "config_keys",
    "derived",
    "flatten",
    "override",
    "parse_assignments",
]
