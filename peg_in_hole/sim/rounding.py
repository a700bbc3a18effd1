"""The scene's numbers as its MJCF text wrote them.

The scene was MJCF text (formatted with ``%.9g``, ``%.6g`` and ``%.6f``) before it was built as
an ``MjSpec``; values go into the spec rounded the same way, so its models stay bit-identical.
"""

from __future__ import annotations

from collections.abc import Iterable


def written(value: float, fmt: str = ".9g") -> float:
    """``value`` as it reads back from text formatted with ``fmt`` (9 significant digits)."""
    return float(format(value, fmt))


def written_all(values: Iterable[float], fmt: str = ".9g") -> list[float]:
    """:func:`written` of each value."""
    return [written(float(v), fmt) for v in values]
