"""A cell's record (``result.json``: label, key, evaluation summary) checked as it is read: a
record edited by hand, cut short or made by another tool is refused with one line naming the
file and the field, never turned into a table row such as "750.0%".

A record holds ``label`` (text), ``key`` (the cell's key, its folder's name) and ``summary``
(:func:`peg_in_hole.experiments.protocol.evaluate`'s), whose entries the tables read are
checked: ``n_trials`` a whole number >= 1; ``success_rate`` and every other ``*_rate`` in
[0, 1] (or null where a stage never ran); ``groups`` the success of each group, in [0, 1],
a whole number of trials each, averaging to ``success_rate``; the success rate a whole number
of the trials; every count of trials (:data:`COUNTS`) between 0 and ``n_trials``; ``steps``, ``time_s``,
``max_force_n`` with their statistics finite and >= 0 (the medians and means null where no
trial succeeded); every number finite (the ``config`` entry, the evaluated configuration, is
left as it is).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from peg_in_hole.io import read_json

TOLERANCE = 1e-6
"""How far a rate may be from a whole number of trials (it was written as a float)."""


COUNTS = ("force_limit_trials", "sim_unstable_trials", "tick_loop_trials")
"""Summary entries that count trials (a number, or an object of numbers)."""


class RecordError(ValueError):
    """A cell record that cannot be trusted: the message names its file and field."""


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _numbers(value: Any, where: str) -> Iterator[tuple[str, Any]]:
    """Every leaf number under ``value``, with its dotted name."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _numbers(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _numbers(v, f"{where}[{i}]")
    elif _number(value):
        yield where, value


def check_summary(summary: Any, where: str = "summary") -> dict[str, Any]:
    """``summary`` if it is an evaluation summary the tables can read; else :class:`ValueError`
    naming the first bad field (``where.field``) and what it must be."""

    def bad(field: str, must: str, value: Any) -> ValueError:
        return ValueError(f"{where}.{field} must be {must}, got {value!r}")

    if not isinstance(summary, dict):
        raise ValueError(f"{where} must be an evaluation summary (a JSON object), got {summary!r}")
    for name, value in _numbers({k: v for k, v in summary.items() if k != "config"}, where):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    n: Any = summary.get("n_trials")
    if not (_number(n) and n == int(n) and n >= 1):
        raise bad("n_trials", "a whole number >= 1", n)
    n = int(n)
    rate: Any = summary.get("success_rate")
    if not (_number(rate) and 0.0 <= rate <= 1.0):
        raise bad("success_rate", "a number in [0, 1]", rate)
    if abs(rate * n - round(rate * n)) > TOLERANCE * n:
        raise bad("success_rate", f"a whole number of the {n} trials (n_trials)", rate)
    groups: Any = summary.get("groups")
    if not (isinstance(groups, list) and groups and n % len(groups) == 0):
        raise bad(
            "groups", f"a list of 1 or more group success rates dividing the {n} trials", groups
        )
    per = n // len(groups)
    for k, g in enumerate(groups):
        if not (
            _number(g) and 0.0 <= g <= 1.0 and abs(g * per - round(g * per)) <= TOLERANCE * per
        ):
            raise bad(f"groups[{k}]", f"a number in [0, 1], a whole number of {per} trials", g)
    if abs(sum(groups) / len(groups) - rate) > TOLERANCE:
        raise bad("success_rate", f"the mean of groups ({sum(groups) / len(groups)!r})", rate)
    for name, value in summary.items():
        if name.endswith("_rate") and not (value is None or (_number(value) and 0 <= value <= 1)):
            raise bad(name, "a number in [0, 1] or null", value)
        if name in COUNTS and value is not None:
            for field, count in _numbers(value, name):
                if not (count == int(count) and 0 <= count <= n):
                    raise bad(field, f"a whole number of trials in [0, {n}]", count)
    for name, stats in (("steps", ("median",)), ("time_s", ("mean",)), ("max_force_n", ("p95",))):
        entry = summary.get(name)
        if not isinstance(entry, dict):
            raise bad(name, "an object of statistics", entry)
        for stat in stats:
            value = entry.get(stat, "missing")
            nullable = name != "max_force_n"
            if not ((value is None and nullable) or (_number(value) and value >= 0)):
                raise bad(
                    f"{name}.{stat}", "a number >= 0" + (" or null" if nullable else ""), value
                )
    table6 = summary.get("table6")
    if table6 is not None:
        if not isinstance(table6, dict):
            raise bad("table6", "an object of per-group stage results", table6)
        for name, values in table6.items():
            if name.endswith("_success"):
                for field, value in _numbers(values, f"table6.{name}"):
                    if not 0 <= value <= 1:
                        raise bad(field, "a number in [0, 1]", value)
    return summary


def check_record(record: Any, path: Path | str, key: str | None = None) -> dict[str, Any]:
    """``record`` (read from ``path``) if it is a whole cell record of the cell ``key``; else
    :class:`RecordError`: one line naming the file and the field."""
    if not isinstance(record, dict):
        raise RecordError(f"cell record {path}: must be a JSON object, got {type(record).__name__}")
    for name in ("label", "key", "summary"):
        if name not in record:
            raise RecordError(f"cell record {path}: its {name!r} entry is missing")
    if not isinstance(record["label"], str):
        raise RecordError(f"cell record {path}: label must be text, got {record['label']!r}")
    if key is not None and record["key"] != key:
        raise RecordError(
            f"cell record {path}: key must be its cell's {key!r}, got {record['key']!r} "
            "(another cell's record)"
        )
    try:
        check_summary(record["summary"])
    except ValueError as why:
        raise RecordError(f"cell record {path}: {why}") from None
    return record


def read_record(path: Path, key: str | None = None) -> dict[str, Any]:
    """The cell record in ``path`` (:func:`check_record`; ``key``: the cell it must be)."""
    return check_record(read_json(path, "cell record"), path, key)


__all__ = ["RecordError", "check_record", "check_summary", "read_record"]
