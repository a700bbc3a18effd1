"""Zero-order Takagi–Sugeno fuzzy inference over triangular partitions (paper Eq. 8–9).

A system has two inputs. Each input's domain carries ``n_sets`` triangular sets (Eq. 8) with
centres spread evenly from one edge to the other; a rule table gives one crisp consequent per
pair of sets; a rule fires with the min (default) or the product of its two memberships, and the
output is the firing-weighted average of the consequents (Eq. 9, the centroid of singletons).

The sets are at most as wide as twice their spacing, so at most two neighbouring sets of an input
are non-zero anywhere and at most four rules fire. Inference only visits those four. The same
kernel serves Python floats and NumPy arrays: it is written once against a small table of
operations (:class:`_ScalarOps`, :class:`_ArrayOps`), so a batch gives exactly, bit for bit, the
scalar results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

T_NORMS = ("min", "product")
"""Valid firing operators (t-norms) of a rule."""

SET_EDGES = ("low", "high")
"""Valid values of :attr:`FuzzyInputConfig.first_set_at`."""

SET_LABELS = ("VG", "G", "M", "B", "VB")
"""The paper's five linguistic labels, in table order."""

_SNAP = 1e-9
"""Positions within this many set spacings of a centre are taken to be at the centre."""

FloatOrArray = Any
"""A Python float or a NumPy float array; the kernel accepts either."""


@dataclass(frozen=True)
class FuzzyInputConfig:
    """One input of a fuzzy system: its domain and its triangular sets (paper Eq. 8, Table 1)."""

    domain: tuple[float, float]
    """Lower and upper edge of the input; values beyond the domain clamp to its edge."""
    n_sets: int = 5
    """Number of triangular sets; their centres spread evenly over the domain, edges included."""
    width: float | None = None
    """Base width c − a of every triangle; None gives the uniform partition, twice the spacing."""
    first_set_at: str = "low"
    """Edge of the domain holding the centre of the rule table's first label ("low" or "high")."""

    @property
    def spacing(self) -> float:
        """Distance between neighbouring set centres."""
        return (self.domain[1] - self.domain[0]) / (self.n_sets - 1)

    @property
    def centres(self) -> tuple[float, ...]:
        """Set centres b in table-label order (first label first)."""
        lo, hi = self.domain
        if self.first_set_at == "low":
            return tuple(lo + k * self.spacing for k in range(self.n_sets))
        return tuple(hi - k * self.spacing for k in range(self.n_sets))

    def validate(self, name: str) -> None:
        """Raise one clear ``ValueError`` naming ``name`` when a field is out of range."""
        lo, hi = self.domain
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"{name}.domain must be two finite numbers, got {self.domain!r}")
        if lo < 0.0 or hi <= lo:
            raise ValueError(f"{name}.domain must satisfy 0 <= low < high, got {self.domain!r}")
        if not isinstance(self.n_sets, int) or self.n_sets < 2:
            raise ValueError(f"{name}.n_sets must be an integer >= 2, got {self.n_sets!r}")
        if self.width is not None and not (0.0 < self.width <= 2.0 * self.spacing):
            raise ValueError(
                f"{name}.width must be None (uniform) or in (0, {2.0 * self.spacing:g}] "
                f"(twice the centre spacing), got {self.width!r}"
            )
        if self.first_set_at not in SET_EDGES:
            raise ValueError(
                f"{name}.first_set_at must be one of {SET_EDGES}, got {self.first_set_at!r}"
            )


@dataclass(frozen=True)
class FuzzySystemConfig:
    """A two-input zero-order Takagi–Sugeno system: two partitions and a rule table."""

    rows: FuzzyInputConfig
    """The input that indexes the table's rows."""
    cols: FuzzyInputConfig
    """The input that indexes the table's columns."""
    table: tuple[tuple[float, ...], ...]
    """Rule consequents, ``table[row set][column set]``, sets in label order (first label first)."""
    t_norm: str = "min"
    """How a rule's two memberships combine into its firing strength: "min" or "product"."""

    def validate(self, name: str) -> None:
        """Raise one clear ``ValueError`` naming ``name`` when a field is out of range."""
        self.rows.validate(f"{name}.rows")
        self.cols.validate(f"{name}.cols")
        shape = (self.rows.n_sets, self.cols.n_sets)
        if len(self.table) != shape[0] or any(len(row) != shape[1] for row in self.table):
            got = [len(row) for row in self.table]
            raise ValueError(
                f"{name}.table must have {shape[0]} rows of {shape[1]} values "
                f"(rows.n_sets x cols.n_sets), got rows of lengths {got}"
            )
        if not all(math.isfinite(v) for row in self.table for v in row):
            raise ValueError(f"{name}.table must hold finite numbers only")
        if self.t_norm not in T_NORMS:
            raise ValueError(f"{name}.t_norm must be one of {T_NORMS}, got {self.t_norm!r}")


class _ScalarOps:
    """The kernel's operations on Python floats."""

    @staticmethod
    def clip(x: float, lo: float, hi: float) -> float:
        return lo if x < lo else hi if x > hi else x

    @staticmethod
    def snap(u: float) -> float:
        r = float(round(u))
        return r if abs(u - r) < _SNAP else u

    @staticmethod
    def floor_index(u: float, top: int) -> int:
        i = int(u)  # u >= 0, so truncation is floor
        return top if i > top else i

    @staticmethod
    def maximum(a: float, b: float) -> float:
        return a if a > b else b

    @staticmethod
    def minimum(a: float, b: float) -> float:
        return a if a < b else b

    @staticmethod
    def fill_gap(m0: float, m1: float, t: float) -> tuple[float, float]:
        return (1.0 - t, t) if m0 + m1 == 0.0 else (m0, m1)

    @staticmethod
    def take(flat: Any, index: int) -> float:
        return float(flat[index])


class _ArrayOps:
    """The kernel's operations on NumPy float arrays, element by element."""

    @staticmethod
    def clip(x: NDArray[np.float64], lo: float, hi: float) -> NDArray[np.float64]:
        return np.minimum(np.maximum(x, lo), hi)

    @staticmethod
    def snap(u: NDArray[np.float64]) -> NDArray[np.float64]:
        r = np.round(u)
        return np.where(np.abs(u - r) < _SNAP, r, u)

    @staticmethod
    def floor_index(u: NDArray[np.float64], top: int) -> NDArray[np.intp]:
        return np.minimum(u.astype(np.intp), top)

    @staticmethod
    def maximum(a: Any, b: Any) -> NDArray[np.float64]:
        out: NDArray[np.float64] = np.maximum(a, b)
        return out

    @staticmethod
    def minimum(a: Any, b: Any) -> NDArray[np.float64]:
        out: NDArray[np.float64] = np.minimum(a, b)
        return out

    @staticmethod
    def fill_gap(
        m0: NDArray[np.float64], m1: NDArray[np.float64], t: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        gap = (m0 + m1) == 0.0
        if not gap.any():
            return m0, m1
        return np.where(gap, 1.0 - t, m0), np.where(gap, t, m1)

    @staticmethod
    def take(flat: NDArray[np.float64], index: NDArray[np.intp]) -> NDArray[np.float64]:
        return flat[index]


class _Partition:
    """A compiled :class:`FuzzyInputConfig`: finds the two live sets and their memberships."""

    def __init__(self, config: FuzzyInputConfig) -> None:
        self.lo, self.hi = float(config.domain[0]), float(config.domain[1])
        self.spacing = config.spacing
        self.top = config.n_sets - 2  # index of the lower set of the last pair
        self.from_high = config.first_set_at == "high"
        half = self.spacing if config.width is None else 0.5 * config.width
        self.steep = self.spacing / half  # 1 for the uniform partition, 2 for Table 1's d_y

    def locate(self, ops: Any, x: FloatOrArray) -> tuple[Any, Any, Any]:
        """Index i of the lower live set and the memberships of sets i and i + 1 at x."""
        x = ops.clip(x, self.lo, self.hi)
        u = (self.hi - x) / self.spacing if self.from_high else (x - self.lo) / self.spacing
        u = ops.snap(u)
        i = ops.floor_index(u, self.top)
        t = u - i  # position between the centres of sets i and i + 1, in [0, 1]
        if self.steep == 1.0:
            return i, 1.0 - t, t
        m0 = ops.maximum(0.0, 1.0 - t * self.steep)
        m1 = ops.maximum(0.0, 1.0 - (1.0 - t) * self.steep)
        # Sets narrower than the uniform partition leave gaps where no set fires; there the
        # input falls back to the uniform partition's memberships (1 - t, t), so the output
        # is defined (at Table 1's literal d_y width: the mean of the two neighbouring rules).
        m0, m1 = ops.fill_gap(m0, m1, t)
        return i, m0, m1


class FuzzySystem:
    """A compiled :class:`FuzzySystemConfig`; call it on floats or on equal-shaped arrays.

    >>> cfg = FuzzySystemConfig(FuzzyInputConfig((0.0, 1.0), n_sets=2),
    ...                         FuzzyInputConfig((0.0, 1.0), n_sets=2), ((0.0, 1.0), (1.0, 2.0)))
    >>> FuzzySystem(cfg)(1.0, 1.0)
    2.0
    """

    def __init__(self, config: FuzzySystemConfig, name: str = "fuzzy") -> None:
        config.validate(name)
        self.config = config
        self._rows = _Partition(config.rows)
        self._cols = _Partition(config.cols)
        self._n_cols = config.cols.n_sets
        table = np.asarray(config.table, dtype=np.float64)
        self._flat_array = table.ravel()
        self._flat_tuple = tuple(float(v) for v in self._flat_array)
        self._product = config.t_norm == "product"
        self.output_range = (float(table.min()), float(table.max()))

    def __call__(self, row_value: FloatOrArray, col_value: FloatOrArray) -> FloatOrArray:
        """Infer on already validated inputs: two floats, or two arrays of one shape."""
        if isinstance(row_value, float) and isinstance(col_value, float):
            return self._infer(_ScalarOps, self._flat_tuple, row_value, col_value)
        return self._infer(_ArrayOps, self._flat_array, row_value, col_value)

    def _infer(self, ops: Any, flat: Any, x: FloatOrArray, y: FloatOrArray) -> FloatOrArray:
        i, a0, a1 = self._rows.locate(ops, x)
        j, b0, b1 = self._cols.locate(ops, y)
        k = i * self._n_cols + j
        t00 = ops.take(flat, k)
        t01 = ops.take(flat, k + 1)
        t10 = ops.take(flat, k + self._n_cols)
        t11 = ops.take(flat, k + self._n_cols + 1)
        if self._product:
            w00, w01, w10, w11 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
        else:
            w00, w01 = ops.minimum(a0, b0), ops.minimum(a0, b1)
            w10, w11 = ops.minimum(a1, b0), ops.minimum(a1, b1)
        return (w00 * t00 + w01 * t01 + w10 * t10 + w11 * t11) / (w00 + w01 + w10 + w11)
