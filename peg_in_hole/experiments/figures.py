"""The paper's per-run figures as PNG: Fig. 13 (steps and peak force/torque), Fig. 14
(insertion trajectories), Fig. 18 (force/torque over time of one trial); for the whole
assembly Fig. 16 (the tip's path coloured by stage), Fig. 17 (total steps, search + insertion)
and Fig. 18 with the hand-off marked."""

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


def force_over_time(trial: Trial, path: Path, label: str, handoff_tick: int | None = None) -> Path:
    """Fig. 18: force and torque on the peg over one trial, every control tick; with
    ``handoff_tick`` (an assembly) the hand-off marked and each stage's steps in the title."""
    fig = new_figure(7.0, 4.2)
    ax_f, ax_m = fig.subplots(2, 1, sharex=True)
    for k, axis in enumerate("xyz"):
        ax_f.plot(trial.time, trial.wrench[:, k], lw=0.9, label=f"F_{axis}")
        ax_m.plot(trial.time, trial.wrench[:, 3 + k], lw=0.9, label=f"M_{axis}")
    outcome = "success" if trial.success else "failure"
    steps = f"{trial.steps} steps"
    xlabel = "simulated time [s]"
    if handoff_tick is not None:
        f = trial.fields
        steps = f"{f['search_steps']} search + {f['insertion_steps']} insertion steps"
        xlabel = "simulated time from the first search step [s]"
        if f.get("handoff") and handoff_tick < len(trial.time):
            at = float(trial.time[handoff_tick])
            for ax in (ax_f, ax_m):
                ax.axvline(at, color="k", lw=0.8, ls="--")
            ax_f.text(at, ax_f.get_ylim()[1], " hand-off", va="top", fontsize=7)
    ax_f.set(
        ylabel="force [N]",
        title=f"{label}: trial {trial.group + 1}.{trial.index + 1} ({outcome} in {steps})",
    )
    ax_m.set(ylabel="torque [N·m]", xlabel=xlabel)
    ax_f.legend(fontsize=7, ncol=3)
    ax_m.legend(fontsize=7, ncol=3)
    return save_figure(fig, path)


STAGE_COLOURS = ("tab:blue", "tab:orange")
"""Search, insertion."""


def _split(trial: Trial) -> int:
    """The tick index of the hand-off in a trial's record (all search if it never fired)."""
    return int(trial.fields.get("search_ticks", len(trial.time)))


def assembly_paths(trials: list[Trial], path: Path, label: str, shown: int = 50) -> Path:
    """Fig. 16: the tip's 3-D path through the whole assembly, the search in blue and the
    insertion in orange, the hand-offs as black dots (the first ``shown`` trials)."""
    fig = new_figure(6.0, 5.0)
    ax = fig.add_subplot(projection="3d")
    for t in trials[:shown]:
        p, k = t.position_mm, _split(t)
        for part, colour in ((p[: k + 1], STAGE_COLOURS[0]), (p[k:], STAGE_COLOURS[1])):
            if len(part):
                ax.plot(part[:, 0], part[:, 1], part[:, 2], lw=0.6, alpha=0.7, color=colour)
        if t.fields.get("handoff") and k < len(p):
            ax.scatter(*p[k], s=5, color="k")
    ax.plot([], [], color=STAGE_COLOURS[0], label="search")
    ax.plot([], [], color=STAGE_COLOURS[1], label="insertion")
    ax.scatter([], [], s=5, color="k", label="hand-off")
    ax.set(title=f"assembly paths: {label}", xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]")
    ax.legend(loc="upper left", fontsize=7)
    return save_figure(fig, path)


def assembly_steps(trials: list[Trial], path: Path, label: str) -> Path:
    """Fig. 17: histogram of the successful assemblies' total steps, split into the search's
    and the insertion's (stacked)."""
    fig = new_figure(6.0, 3.6)
    ax = fig.add_subplot()
    ok = [t for t in trials if t.success]
    if ok:
        search = np.array([t.fields["search_steps"] for t in ok])
        insertion = np.array([t.fields["insertion_steps"] for t in ok])
        total = search + insertion
        bins = np.arange(0.5, total.max() + 1.5)
        ax.hist(
            [total, search],
            bins=bins,
            color=["tab:purple", STAGE_COLOURS[0]],
            label=["total (search + insertion)", "search alone"],
            rwidth=0.9,
        )
        ax.axvline(float(np.median(total)), color="k", lw=0.8, ls="--", label="median total")
        ax.legend(fontsize=7)
    ax.set(
        title=f"assembly steps: {label} ({len(ok)}/{len(trials)} successful)",
        xlabel="policy steps (0.125 s each)",
        ylabel="trials",
    )
    return save_figure(fig, path)


def write_figures(trials: list[Trial], out: Path, label: str) -> list[Path]:
    """All three figures of a run under ``out``; Fig. 18 shows the trial with the largest force."""
    if label.endswith(".zip"):  # a model file: name it by its run folder, e.g. "ppo_s1/best"
        path = Path(label)
        label = (
            f"{path.parent.parent.name}/{path.parent.name}" if path.stem == "model" else path.stem
        )
    shown = max(trials, key=lambda t: t.max_force_n)
    if trials and "search_ticks" in trials[0].fields:  # the whole assembly
        # Fig. 18 shows a typical assembly: the successful one of median total steps.
        ok = sorted((t for t in trials if t.success), key=lambda t: (t.steps, t.seed))
        typical = ok[len(ok) // 2] if ok else shown
        return [
            assembly_paths(trials, out / "fig16_assembly_paths.png", label),
            assembly_steps(trials, out / "fig17_assembly_steps.png", label),
            force_over_time(typical, out / "fig18_assembly_force_time.png", label, _split(typical)),
            steps_and_peaks(trials, out / "fig13_steps_force.png", label),
        ]
    return [
        steps_and_peaks(trials, out / "fig13_steps_force.png", label),
        trajectories(trials, out / "fig14_trajectories.png", label),
        force_over_time(shown, out / "fig18_force_time.png", label),
    ]
