"""Figures that set the rows of a spec side by side, from the cells' saved records.

- Fig. 12: training curves (moving success, reward, assembly steps, assembly time) of chosen
  rows against training environment steps, the mean of a row's seeds with the band from the
  lowest to the highest. Environment steps, not episodes, are the x axis because every
  algorithm had the same step budget and their episode counts differ.
- Fig. 15: each run's training reward, min-max normalized.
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


SUCCESS_WINDOW = 100
"""Training episodes in the moving success rate (the window of the steps to 90%)."""


def seed_curves(
    episodes: list[dict[str, float]], step_s: float, window: int
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One run's curves against training environment steps (at each episode's end, from the
    ``window``-th episode on): moving success over ``window`` episodes and moving means of
    reward, steps and time."""
    length = np.array([e["l"] for e in episodes])
    x = np.cumsum(length)[window - 1 :]
    curves = {
        "success": _moving_mean(np.array([e.get("is_success", 0.0) for e in episodes]), window),
        "reward": _moving_mean(np.array([e["r"] for e in episodes]), window),
        "steps": _moving_mean(length.astype(float), window),
        "time": _moving_mean(length * step_s, window),
    }
    return x, curves


PANELS = (
    ("success", f"success ({SUCCESS_WINDOW}-episode moving rate)"),
    ("reward", "episode reward"),
    ("steps", "assembly steps"),
    ("time", "assembly time [s]"),
)


def training_curves(spec: Spec, root: Path, path: Path, labels: tuple[str, ...]) -> Path | None:
    """Fig. 12 for the rows ``labels`` against training environment steps: per row, the mean
    over its seeds (line) and their lowest to highest (band), each seed's curve resampled on a
    common grid of steps where every seed has one."""
    fig = new_figure(14.0, 3.4)
    axes = fig.subplots(1, len(PANELS))
    palette = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    drawn = False
    for n, label in enumerate(labels):
        runs = []
        for cell in spec.cells:
            if cell.label != label or cell.train is None:
                continue
            episodes = load_monitor(root / "cells" / cell.key / "train" / "monitor")
            window = min(SUCCESS_WINDOW, max(1, len(episodes) // 10))
            if len(episodes) >= 2 * window:
                runs.append(seed_curves(episodes, step_seconds(cell.train.env), window))
        if not runs:
            continue
        lo_x, hi_x = max(x[0] for x, _ in runs), min(x[-1] for x, _ in runs)
        if hi_x <= lo_x:
            continue
        grid = np.linspace(lo_x, hi_x, 200)
        color = palette[n % len(palette)]
        for ax, (key, _) in zip(axes, PANELS, strict=True):
            ys = np.array([np.interp(grid, x, c[key]) for x, c in runs])
            ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), color=color, alpha=0.2, lw=0)
            ax.plot(grid, ys.mean(axis=0), color=color, lw=1.2, label=f"{label} ({len(runs)})")
        drawn = True
    if not drawn:
        return None
    for ax, (_, name) in zip(axes, PANELS, strict=True):
        ax.set(xlabel="training environment steps", title=name)
    axes[0].axhline(0.9, color="grey", lw=0.8, ls=":")
    axes[0].legend(fontsize=7, title="row (seeds): mean, band lowest–highest", title_fontsize=7)
    return save_figure(fig, path)


def normalized_curves(spec: Spec, root: Path, out: Path) -> Path:
    """Fig. 15: each row's training reward per episode, min-max normalized to [0, 1], one plot."""
    fig = new_figure(6.0, 3.6)
    ax = fig.add_subplot()
    for cell in spec.cells:
        if cell.train is None:
            continue
        episodes = load_monitor(root / "cells" / cell.key / "train" / "monitor")
        if not episodes:
            continue
        r = np.array([e["r"] for e in episodes])
        window = max(1, len(r) // 50)
        smooth = np.convolve(r, np.ones(window) / window, mode="valid")
        span = smooth.max() - smooth.min()
        norm = (smooth - smooth.min()) / span if span > 0 else np.zeros_like(smooth)
        ax.plot(
            np.arange(len(norm)) + window,
            norm,
            lw=1.2,
            label=f"{cell.label}, seed {cell.train.seed}",
        )
    ax.set(xlabel="episode", ylabel="normalized reward", title=spec.title)
    ax.legend(fontsize=7)
    return save_figure(fig, out / "fig15.png")


def steps_and_peaks(rows: dict[str, list[Trial]], path: Path) -> Path:
    """Fig. 13 by row: box plots of steps to success (successful trials), peak force, peak torque."""
    names = list(rows)
    fig = new_figure(max(11.0, 1.9 * len(names)), 3.6)  # room for each row's label
    axes = fig.subplots(1, 3)
    short = [textwrap.fill(n, 11, break_long_words=False) for n in names]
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
