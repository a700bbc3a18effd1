"""Training curves like the paper's Fig. 12: reward, assembly steps and assembly time per episode."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from peg_in_hole.io import save_figure


def _number(value: str) -> float:
    return float(value == "True") if value in ("True", "False") else float(value)


def load_monitor(folder: Path) -> list[dict[str, float]]:
    """Episodes of the run's ``*.monitor.csv`` files (one per start or resume), in order.

    SB3 writes a JSON header line starting with ``#``, then a CSV header, then one row per
    finished episode (``r`` return, ``l`` length, ``t`` seconds since that file began).
    """
    rows: list[dict[str, float]] = []
    for path in sorted(Path(folder).glob("*.monitor.csv")):
        with open(path, encoding="utf-8") as handle:
            lines = [line for line in handle if not line.startswith("#")]
        for row in csv.DictReader(lines):
            try:
                rows.append({k: _number(v) for k, v in row.items() if v})
            except (TypeError, ValueError):
                continue  # a line cut short by an interrupted run
    return rows


def _smooth(x: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Moving mean and the moving 10th/90th percentiles over ``window`` episodes."""
    n = len(x)
    mean, lo, hi = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        w = x[max(0, i - window + 1) : i + 1]
        mean[i], lo[i], hi[i] = w.mean(), np.percentile(w, 10), np.percentile(w, 90)
    return mean, lo, hi


def plot_training_curves(
    episodes: list[dict[str, float]], path: Path, step_s: float, label: str = ""
) -> Path:
    """Reward, steps and simulated assembly time (steps × ``step_s``, the policy step in s) per
    episode: smoothed line, raw band."""
    reward = np.array([e["r"] for e in episodes])
    steps = np.array([e["l"] for e in episodes])
    x = np.arange(1, len(episodes) + 1)
    window = max(1, len(episodes) // 50)
    fig = Figure(figsize=(10.0, 3.2), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, y, name in zip(
        axes,
        (reward, steps, steps * step_s),
        ("reward", "assembly steps", "assembly time [s]"),
        strict=True,
    ):
        mean, lo, hi = _smooth(y, window)
        ax.fill_between(x, lo, hi, alpha=0.25, lw=0, label=f"10–90% of {window} episodes")
        ax.plot(x, mean, lw=1.2, label="moving mean")
        ax.set(xlabel="episode", ylabel=name, title=f"{label} {name}".strip())
    axes[0].legend(fontsize=7)
    return save_figure(fig, path)


def write_curves(out: Path, step_s: float) -> Path | None:
    """The run's Fig. 12 from its monitor files, if any episode has ended (``step_s``: the
    policy step, s)."""
    episodes = load_monitor(out / "monitor")
    if not episodes:
        return None
    return plot_training_curves(episodes, out / "curves.png", step_s)
