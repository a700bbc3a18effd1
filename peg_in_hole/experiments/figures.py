"""The paper's per-run figures as PNG: Fig. 13 (steps and peak force/torque), Fig. 14
(insertion trajectories), Fig. 18 (force/torque over time of one trial)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from peg_in_hole.agents.episodes import Trial
from peg_in_hole.io import save_figure


def new_figure(width: float, height: float) -> Any:
    """A matplotlib figure with a constrained layout (no pyplot state)."""
    return Figure(figsize=(width, height), layout="constrained")


def steps_and_peaks(trials: list[Trial], path: Path, label: str) -> Path:
    """Fig. 13: histogram of insertion steps, box plots of per-trial peak force and torque."""
    fig = new_figure(9.0, 3.2)
    ax_steps, ax_force, ax_torque = fig.subplots(1, 3)
    steps = [t.steps for t in trials if t.success]
    if steps:
        ax_steps.hist(steps, bins=np.arange(0.5, max(steps) + 1.5), color="tab:blue", rwidth=0.85)
    ax_steps.set(
        title=f"insertion steps ({len(steps)}/{len(trials)} successful)",
        xlabel="steps",
        ylabel="trials",
    )
    ax_force.boxplot([[t.max_force_n for t in trials]], tick_labels=[label])
    ax_force.set(title="peak contact force", ylabel="N")
    ax_torque.boxplot([[t.max_torque_nm for t in trials]], tick_labels=[label])
    ax_torque.set(title="peak contact torque", ylabel="N·m")
    return save_figure(fig, path)


def plot_paths(ax: Any, trials: list[Trial], lw: float, alpha: float) -> None:
    """Every trial's tick-level tip path on a 3-D axis: green if it succeeded, red if not."""
    for t in trials:
        p = t.position_mm
        ax.plot(
            p[:, 0],
            p[:, 1],
            p[:, 2],
            lw=lw,
            alpha=alpha,
            color="tab:green" if t.success else "tab:red",
        )


def trajectories(trials: list[Trial], path: Path, label: str) -> Path:
    """Fig. 14: the tip's tick-level positions of every trial, relative to the mouth."""
    fig = new_figure(5.5, 4.8)
    ax = fig.add_subplot(projection="3d")
    plot_paths(ax, trials, lw=0.4, alpha=0.5)
    starts = np.array([t.position_mm[0] for t in trials])
    ax.scatter(starts[:, 0], starts[:, 1], starts[:, 2], s=4, color="k", label="first tick")
    ax.set(
        title=f"insertion trajectories: {label}", xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]"
    )
    ax.legend(loc="upper left", fontsize=7)
    return save_figure(fig, path)


def force_over_time(trial: Trial, path: Path, label: str) -> Path:
    """Fig. 18: force and torque on the peg over one trial, every control tick."""
    fig = new_figure(7.0, 4.2)
    ax_f, ax_m = fig.subplots(2, 1, sharex=True)
    for k, axis in enumerate("xyz"):
        ax_f.plot(trial.time, trial.wrench[:, k], lw=0.9, label=f"F_{axis}")
        ax_m.plot(trial.time, trial.wrench[:, 3 + k], lw=0.9, label=f"M_{axis}")
    ax_f.set(
        ylabel="force [N]",
        title=f"{label}: trial {trial.group + 1}.{trial.index + 1} "
        f"({'success' if trial.success else 'failure'} in {trial.steps} steps)",
    )
    ax_m.set(ylabel="torque [N·m]", xlabel="simulated time [s]")
    ax_f.legend(fontsize=7, ncol=3)
    ax_m.legend(fontsize=7, ncol=3)
    return save_figure(fig, path)


def write_figures(trials: list[Trial], out: Path, label: str) -> list[Path]:
    """All three figures of a run under ``out``; Fig. 18 shows the trial with the largest force."""
    if label.endswith(".zip"):  # a model file: name it by its run folder, e.g. "ppo_s1/best"
        path = Path(label)
        label = (
            f"{path.parent.parent.name}/{path.parent.name}" if path.stem == "model" else path.stem
        )
    shown = max(trials, key=lambda t: t.max_force_n)
    return [
        steps_and_peaks(trials, out / "fig13_steps_force.png", label),
        trajectories(trials, out / "fig14_trajectories.png", label),
        force_over_time(shown, out / "fig18_force_time.png", label),
    ]
