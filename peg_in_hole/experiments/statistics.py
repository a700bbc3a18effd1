"""Interval estimates for learned rows, with rliable (Agarwal et al., NeurIPS 2021).

A learned row of a table is a handful of training seeds, each evaluated on the 5×50 protocol;
its mean over seeds says little about how far the next seed may land. Each function here takes
``scores``: a row label → the success rate of each of its seeds (one task), or a
``(seeds, tasks)`` array where a row is run on several cases, and gives:

- :func:`iqm_intervals`: the interquartile mean (the mean of the middle half of the seeds) with
  a 95% stratified bootstrap confidence interval over the seeds;
- :func:`improvement_probabilities`: the probability that a seed of one row scores above a
  seed of another (ties count a half), with its bootstrap interval;
- :func:`performance_profiles`: the fraction of seeds above each success level, with its
  interval; :func:`plot_performance_profiles` draws them.

Every interval comes from a fixed bootstrap seed (``seed``), so a table regenerates to the
digit. rliable and what it imports (arch, SciPy, pandas) load on the first call.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from peg_in_hole.io import save_figure

REPS = 10_000
"""Bootstrap replications. rliable's default is 50,000, but arch runs them one by one in
Python: about 0.5 s per thousand for a row here. At 10,000 the bounds of a five-seed row were
the same over five bootstrap seeds, where at 1,000 they moved by up to 6.7 points
(``python benchmarks/statistics.py``)."""
CONFIDENCE = 0.95
"""Coverage of every interval."""
SEED = 0
"""The bootstrap's random seed."""

Scores = Mapping[str, Sequence[float] | NDArray[np.float64]]


@dataclass(frozen=True)
class Interval:
    """A point estimate and its confidence interval."""

    point: float
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        return {"point": self.point, "low": self.low, "high": self.high}

    def percent(self) -> str:
        """``93.3% [86.0, 100.0]``."""
        return f"{100 * self.point:.1f}% [{100 * self.low:.1f}, {100 * self.high:.1f}]"

    def fraction(self) -> str:
        """``0.78 [0.33, 1.00]``."""
        return f"{self.point:.2f} [{self.low:.2f}, {self.high:.2f}]"


def as_matrix(
    values: Sequence[float] | NDArray[np.float64], label: str = "scores"
) -> NDArray[np.float64]:
    """One row's scores as rliable's ``(runs, tasks)`` matrix (a flat list: one task)."""
    matrix = np.asarray(values, dtype=np.float64)
    if matrix.ndim == 1:
        matrix = matrix[:, None]
    if matrix.ndim != 2 or matrix.shape[0] < 1 or matrix.shape[1] < 1:
        raise ValueError(
            f"{label} must be one score per seed, or a (seeds, tasks) array, got shape "
            f"{np.shape(values)}"
        )
    if not np.isfinite(matrix).all():
        raise ValueError(f"{label} must be finite numbers, got {values!r}")
    return matrix


def iqm(values: Sequence[float] | NDArray[np.float64]) -> float:
    """The interquartile mean over all of a row's scores (rliable's ``aggregate_iqm``: 25%
    trimmed from each end, the cut counted in whole scores)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(as_matrix(values)))


def _estimates(
    matrices: Mapping[str, Any], func: Any, reps: int, seed: int, confidence: float
) -> Any:
    """rliable's stratified bootstrap, seeded. rliable's ``StratifiedBootstrap`` draws its
    resamples from NumPy's global generator whatever ``random_state`` says (its
    ``update_indices`` calls ``np.random.choice``), so the global generator is seeded for the
    call and put back after it; ``random_state`` seeds the independent-samples bootstrap of
    the pairs. arch warns that it will take a Generator instead of the RandomState rliable
    passes; the draws are the same."""
    from rliable import library

    if not (isinstance(reps, int) and reps >= 1):
        raise ValueError(f"reps must be an integer >= 1, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings(
                "ignore", message="random_state is deprecated", category=FutureWarning
            )
            return library.get_interval_estimates(
                matrices,
                func,
                reps=reps,
                confidence_interval_size=confidence,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(saved)


def _interval(point: Any, bounds: Any) -> Interval:
    low, high = np.ravel(bounds)[:2]
    return Interval(float(np.ravel(point)[0]), float(low), float(high))


def _check(scores: Scores) -> dict[str, NDArray[np.float64]]:
    if not scores:
        raise ValueError("scores must hold at least one row")
    return {label: as_matrix(v, f"scores[{label!r}]") for label, v in scores.items()}


def iqm_intervals(
    scores: Scores, reps: int = REPS, seed: int = SEED, confidence: float = CONFIDENCE
) -> dict[str, Interval]:
    """Each row's IQM with its stratified bootstrap interval over the seeds."""
    from rliable import metrics

    matrices = _check(scores)
    point, bounds = _estimates(
        matrices, lambda m: np.array([metrics.aggregate_iqm(m)]), reps, seed, confidence
    )
    return {label: _interval(point[label], bounds[label]) for label in matrices}


def improvement_probabilities(
    scores: Scores,
    reference: str,
    reps: int = REPS,
    seed: int = SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, Interval]:
    """P(a seed of ``reference`` scores above a seed of each other row), ties a half, with
    its bootstrap interval (rliable's ``probability_of_improvement``, averaged over tasks)."""
    from rliable import metrics

    matrices = _check(scores)
    if reference not in matrices:
        raise ValueError(f"reference must be one of the rows {sorted(matrices)}, got {reference!r}")
    pairs = {label: (matrices[reference], m) for label, m in matrices.items() if label != reference}
    if not pairs:
        return {}
    point, bounds = _estimates(pairs, metrics.probability_of_improvement, reps, seed, confidence)
    return {label: _interval(point[label], bounds[label]) for label in pairs}


def performance_profiles(
    scores: Scores,
    levels: Sequence[float] | NDArray[np.float64],
    reps: int = 2_000,
    seed: int = SEED,
    confidence: float = CONFIDENCE,
) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """For each row, the fraction of its seeds' scores above each of ``levels``, and the
    ``(2, len(levels))`` bootstrap interval of that fraction."""
    matrices = _check(scores)
    taus = np.asarray(levels, dtype=np.float64)

    def above(m: NDArray[np.float64]) -> NDArray[np.float64]:
        # rliable's score_distributions (np.mean(scores > tau) per level), in one array operation
        out: NDArray[np.float64] = (m.reshape(-1, 1) > taus[None, :]).mean(axis=0)
        return out

    # rliable's create_performance_profile, with the bootstrap seeded
    point, bounds = _estimates(matrices, above, reps, seed, confidence)
    return {label: (np.asarray(point[label]), np.asarray(bounds[label])) for label in matrices}


def plot_performance_profiles(
    scores: Scores, path: str | Path, title: str, seed: int = SEED
) -> Path:
    """The rows' performance profiles (fraction of seeds above each success level, with the
    95% band), as a PNG at ``path``."""
    lowest = min(float(as_matrix(v).min()) for v in scores.values())
    start = max(0.0, np.floor(100 * lowest - 5.0) / 100)  # from just below the lowest score
    levels = np.linspace(start, 1.0, 201)
    profiles = performance_profiles(scores, levels, seed=seed)
    fig = Figure(figsize=(5.2, 3.4), layout="constrained")
    ax = fig.add_subplot()
    for label, (fraction, band) in profiles.items():
        seeds = len(as_matrix(scores[label]))
        (line,) = ax.step(100 * levels, fraction, where="post", label=f"{label} ({seeds} seeds)")
        ax.fill_between(
            100 * levels, band[0], band[1], step="post", color=line.get_color(), alpha=0.15
        )
    ax.set_xlabel("success rate τ, %")
    ax.set_ylabel("fraction of seeds with success > τ")
    ax.set_xlim(100 * start, 100.0)
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    return save_figure(fig, Path(path))


__all__ = [
    "CONFIDENCE",
    "REPS",
    "SEED",
    "Interval",
    "as_matrix",
    "improvement_probabilities",
    "iqm",
    "iqm_intervals",
    "performance_profiles",
    "plot_performance_profiles",
]
