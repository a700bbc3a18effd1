"""Figures that set the rows of a spec side by side, from the cells' saved records.

- Fig. 12: training curves (reward, assembly steps, assembly time) of chosen rows against
  training environment steps, one line per seed. Environment steps, not episodes, are the x
  axis because every algorithm had the same step budget and their episode counts differ.
- Fig. 13: per row, the distribution of insertion steps of the successful trials and of the
  per-trial peak force and torque, every seed's 5×50 trials pooled.
- Fig. 14: per row, the tip's tick-level trajectories of those trials.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from peg_in_hole.agents.curves import load_monitor
from peg_in_hole.agents.episodes import Trial
from peg_in_hole.envs.registry import step_seconds
from peg_in_hole.experiments.cells import Spec
from peg_in_hole.experiments.figures import new_figure, plot_paths
from peg_in_hole.experiments.trials import load_trials
from peg_in_hole.io import save_figure


def trials_by_row(spec: Spec, root: Path) -> dict[str, list[Trial]]:
    """Every row's evaluated trials, seeds pooled, from ``root/cells/<key>/eval/trials.npz``."""
    rows: dict[str, list[Trial]] = {}
    for cell in spec.cells:
        path = root / "cells" / cell.key / "eval" / "trials.npz"
        if path.is_file():
            rows.setdefault(cell.label, []).extend(load_trials(path))
    return rows


def _moving_mean(y: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(window) / window
    return np.convolve(y, kernel, mode="valid")


def training_curves(spec: Spec, root: Path, path: Path, labels: tuple[str, ...]) -> Path | None:
    """Fig. 12 for the rows ``labels``: moving means over 2% of each run's episodes."""
    fig = new_figure(11.0, 3.4)
    axes = fig.subplots(1, 3)
    colors = dict(zip(labels, ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=False))
    drawn = False
    for cell in spec.cells:
        if cell.label not in labels or cell.train is None:
            continue
        episodes = load_monitor(root / "cells" / cell.key / "train" / "monitor")
        if len(episodes) < 2:
            continue
        length = np.array([e["l"] for e in episodes])
        reward = np.array([e["r"] for e in episodes])
        x = np.cumsum(length)
        window = max(1, len(episodes) // 50)
        style = "-" if cell.train.seed % 2 else "--"
        for ax, y in zip(
            axes, (reward, length, length * step_seconds(cell.train.env)), strict=True
        ):
            ax.plot(
                x[window - 1 :],
                _moving_mean(y, window),
                style,
                lw=1.1,
                color=colors[cell.label],
                label=f"{cell.label}, seed {cell.train.seed}",
            )
        drawn = True
    if not drawn:
        return None
    for ax, name in zip(
        axes, ("episode reward", "assembly steps", "assembly time [s]"), strict=True
    ):
        ax.set(xlabel="training environment steps", ylabel=name, title=name)
    axes[0].legend(fontsize=7)
    return save_figure(fig, path)


def steps_and_peaks(rows: dict[str, list[Trial]], path: Path) -> Path:
    """Fig. 13 by row: box plots of steps to success (successful trials), peak force, peak torque."""
    fig = new_figure(11.0, 3.6)
    axes = fig.subplots(1, 3)
    names = list(rows)
    short = [textwrap.fill(n, 11) for n in names]
    steps = [[float(t.steps) for t in rows[n] if t.success] or [np.nan] for n in names]
    force = [[t.max_force_n for t in rows[n]] for n in names]
    torque = [[t.max_torque_nm for t in rows[n]] for n in names]
    for ax, data, title, unit in zip(
        axes,
        (steps, force, torque),
        ("steps to success (successful trials)", "peak contact force", "peak contact torque"),
        ("steps", "N", "N·m"),
        strict=True,
    ):
        ax.boxplot(data, tick_labels=short, showfliers=True, flierprops={"markersize": 2})
        ax.set(title=title, ylabel=unit)
        ax.tick_params(axis="x", labelsize=7)
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[2].set_yscale("symlog", linthresh=0.01)
    return save_figure(fig, path)


def trajectories(rows: dict[str, list[Trial]], path: Path) -> Path:
    """Fig. 14 by row: every trial's tip path relative to the mouth (green success, red not)."""
    n = len(rows)
    fig = new_figure(3.2 * n, 3.6)
    for k, (name, trials) in enumerate(rows.items()):
        ax = fig.add_subplot(1, n, k + 1, projection="3d")
        plot_paths(ax, trials, lw=0.3, alpha=0.4)
        ok = sum(t.success for t in trials)
        ax.set_title(f"{name}\n{ok}/{len(trials)} inserted", fontsize=8)
        ax.set_xlabel("x [mm]", fontsize=7)
        ax.set_ylabel("y [mm]", fontsize=7)
        ax.set_zlabel("z [mm]", fontsize=7)
        ax.tick_params(labelsize=6)
    return save_figure(fig, path)


def write_comparison(spec: Spec, root: Path, out: Path, curves: tuple[str, ...] = ()) -> list[Path]:
    """The spec's comparison figures under ``out``: Fig. 13 and 14 by row, Fig. 12 of ``curves``."""
    written = []
    rows = trials_by_row(spec, root)
    if rows:
        written.append(steps_and_peaks(rows, out / f"{spec.name}_fig13_steps_force.png"))
        written.append(trajectories(rows, out / f"{spec.name}_fig14_trajectories.png"))
    if curves:
        fig12 = training_curves(spec, root, out / f"{spec.name}_fig12_curves.png", curves)
        if fig12 is not None:
            written.append(fig12)
    return written
