"""What the learning adds to the robust system: each learned skill against its classical
stand-in, in the same cells of the ablation (:mod:`peg_in_hole.experiments.ablation`).

The two rows of a comparison ran the same episodes: the same evaluation seed gives trial ``i``
the same start, part and randomized draws in both. So the intervals come from a paired bootstrap
over trials: :data:`~peg_in_hole.experiments.statistics.REPS` resamples of the trial indices,
each applied to both rows. Each comparison gives:

- the difference in success;
- the ratio of the stand-in's mean time over its successes to the learned skill's (the time of
  the stage the skill runs, where a comparison names one);
- the difference in p95 peak force (the stage's peak, where a comparison names one).

A learned skill **earns its place** (issue 37's rule) when its success is higher (the interval
above zero), or equal (the interval holds zero) with either ≥ 2× less time or a lower p95 peak
force (the ratio's interval at 2 or above, or the force difference's below zero).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.envs.registry import step_seconds
from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.statistics import REPS, SEED

TIME_RATIO = 2.0
"""How much less time a learned skill must take, at equal success, to earn its place."""


def _trials(root: Path, cell: Cell, stage: str | None) -> dict[str, np.ndarray]:
    """A cell's per-trial success, time and peak force; with ``stage``, the time and the peak
    are that stage's (its policy steps × the step, and its peak |F|, from each trial's fields)."""
    path = root / "cells" / cell.key / "eval" / "trials.npz"
    with np.load(path, allow_pickle=False) as data:
        out = {k: data[k] for k in ("success", "time_s", "max_force_n")}
        fields = [json.loads(f) for f in data["fields"]] if stage else []
    if stage:
        step_s = float(step_seconds(cell.evaluated_env()))
        out["time_s"] = np.array([f[f"{stage}_steps"] * step_s for f in fields])
        peaks = [f[f"{stage}_peak_force_n"] for f in fields]  # None: the stage never ran
        out["max_force_n"] = np.array([np.nan if v is None else v for v in peaks], dtype=float)
    return out


def _interval(values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    low, high = np.percentile(finite, [2.5, 97.5]) if len(finite) else (np.nan, np.nan)
    return float(low), float(high)


def compare(learned: dict[str, np.ndarray], other: dict[str, np.ndarray]) -> dict[str, Any]:
    """The paired bootstrap of one comparison (see the module's docstring)."""
    n = len(learned["success"])
    if len(other["success"]) != n:
        raise ValueError(
            f"a paired comparison needs the same trials, got {n} and {len(other['success'])}"
        )
    idx = np.random.default_rng(SEED).integers(0, n, (REPS, n))

    def mean_time(t: dict[str, np.ndarray], rows: np.ndarray) -> np.ndarray:
        won = t["success"][rows].astype(bool)
        total = np.where(won, t["time_s"][rows], 0.0).sum(axis=-1)
        count = won.sum(axis=-1)
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)

    whole = np.arange(n)
    success = learned["success"].mean() - other["success"].mean()
    success_b = learned["success"][idx].mean(axis=1) - other["success"][idx].mean(axis=1)
    ratio = mean_time(other, whole) / mean_time(learned, whole)
    ratio_b = mean_time(other, idx) / mean_time(learned, idx)
    a, b = learned["max_force_n"], other["max_force_n"]
    force = np.nanpercentile(a, 95) - np.nanpercentile(b, 95)
    force_b = np.nanpercentile(a[idx], 95, axis=1) - np.nanpercentile(b[idx], 95, axis=1)
    s_lo, s_hi = (100 * v for v in _interval(success_b))
    time_ci, force_ci = _interval(ratio_b), _interval(force_b)
    equal = s_lo <= 0.0 <= s_hi
    faster = time_ci[0] >= TIME_RATIO
    gentler = force_ci[1] < 0.0
    out: dict[str, Any] = {
        "trials": n,
        "success_points": 100 * float(success),
        "success_ci": (s_lo, s_hi),
        "time_ratio": float(ratio),
        "time_ratio_ci": time_ci,
        "p95_force_n": float(force),
        "p95_force_ci": force_ci,
        "earns_its_place": bool(s_lo > 0.0 or (equal and (faster or gentler))),
    }
    return out


def learning_notes(
    spec: Spec, root: Path, comparisons: tuple[tuple[str, str, str, str | None], ...]
) -> str:
    """Markdown: each (learned skill, its row, the stand-in's row, the stage whose time counts:
    None for the whole assembly's) of ``comparisons``, from the cells' trials under ``root``,
    and a sentence each on whether the skill earns its place."""
    cells = {c.label: c for c in spec.cells}
    lines = [
        "### What the learning adds\n",
        "Paired bootstrap over the same trials "
        f"({REPS:,} resamples, seed {SEED}); the learned skill against each stand-in.\n",
        "| learned | against | time and force of | success, points [95% CI] | the stand-in's mean time / "
        "the learned's [95% CI] | p95 peak force, N, learned − stand-in [95% CI] | earns its place |",
        "|---|---|---|---|---|---|---|",
    ]
    verdicts = []
    for what, ours, other, stage in comparisons:
        c = compare(_trials(root, cells[ours], stage), _trials(root, cells[other], stage))
        (s_lo, s_hi), (t_lo, t_hi), (f_lo, f_hi) = (
            c["success_ci"],
            c["time_ratio_ci"],
            c["p95_force_ci"],
        )
        earns = "yes" if c["earns_its_place"] else "no"
        lines.append(
            f"| {what} | {other} | {stage or 'the whole assembly'} "
            f"| {c['success_points']:+.1f} [{s_lo:+.1f}, {s_hi:+.1f}] "
            f"| {c['time_ratio']:.2f}× [{t_lo:.2f}, {t_hi:.2f}] "
            f"| {c['p95_force_n']:+.1f} [{f_lo:+.1f}, {f_hi:+.1f}] | {earns} |"
        )
        verdicts.append(
            f"Against the row “{other}”, {what} "
            f"{'earns' if c['earns_its_place'] else 'does not earn'} its "
            f"place: success {c['success_points']:+.1f} points [{s_lo:+.1f}, {s_hi:+.1f}], the "
            f"stand-in {c['time_ratio']:.2f}× [{t_lo:.2f}, {t_hi:.2f}] as long, p95 peak force "
            f"{c['p95_force_n']:+.1f} N [{f_lo:+.1f}, {f_hi:+.1f}]."
        )
    return "\n".join(lines) + "\n\n" + " ".join(verdicts) + "\n"


__all__ = ["TIME_RATIO", "compare", "learning_notes"]
