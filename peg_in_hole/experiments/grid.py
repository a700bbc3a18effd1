"""Beyond the paper: the insertion's success and peak force against one difficulty at a time.

``peg-in-hole reproduce grid``: for each of four policies (the shipped robust PPO policy,
trained from ``ROBUST_TRAINING``; the shipped nominal PPO policy; adaptive impedance; the PI
force law alone after a search by feel, ``task.feel_after=0``), 50
insertions of the evaluation seed at each value of each axis, everything else nominal:

- the clearance, 1.0 down to 0.05 mm;
- the range of a random hole tilt, 0 to ±15° about x and y (every policy after a touch-off);
- the F/T sensor's noise, 0 to 2 N (and a fiftieth of it in N·m).

The figure: success and p95 peak |F| against each axis, one line per policy.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.robustness import as_made
from peg_in_hole.io import save_figure


def _tilt(v: float) -> dict[str, Any]:
    return {"task.touch_off": True, **({"randomize.hole_tilt_deg": (-v, v)} if v else {})}


def _noise(v: float) -> dict[str, Any]:
    if not v:
        return {}
    return {"randomize.ft_force_noise_n": (v, v), "randomize.ft_torque_noise_nm": (v / 50, v / 50)}


AXES: dict[str, tuple[str, tuple[float, ...], Callable[[float], dict[str, Any]]]] = {
    "clearance": (
        "clearance, mm",
        (1.0, 0.5, 0.3, 0.2, 0.1, 0.05),
        lambda v: {"scene.hole.clearance_mm": v},
    ),
    "tilt": ("hole tilt range, ± degrees (touch-off)", (0.0, 5.0, 10.0, 15.0), _tilt),
    "noise": ("F/T noise σ, N", (0.0, 0.5, 1.0, 2.0), _noise),
}
"""Each axis: its label, its values, the env keys of a value."""


def _label(axis: str, value: float, policy: str) -> str:
    return f"{axis} {value:g}: {policy}"


POLICIES: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("PPO robust (shipped)", "robust", {}),
    ("PPO nominal (shipped)", "bundled", {}),
    ("adaptive impedance", "impedance", {}),
    ("PI force law alone, felt for", "zero", {"task.feel_after": 0}),
)
"""The grid's policies: label, policy name, the env keys the policy runs with (the force law
alone after a search by feel is the tight fits' specialist: docs/robustness.md, "The
robustness grid")."""


def grid(quick: bool = False) -> Spec:
    """The robustness grid (see the module's docstring)."""
    trials = 10 if quick else 50
    cells = []
    for axis, (_, values, keys) in AXES.items():
        for value in values:
            for label, policy, own in POLICIES:
                env = tuple(sorted(as_made({**keys(value), **own}).items()))
                name = _label(axis, value, label)
                cells.append(Cell(name, None, policy, 1, trials, task="insertion", env=env))
    return Spec(
        "grid",
        "Robustness grid: success and p95 peak force against clearance, hole tilt and F/T noise",
        tuple(cells),
        figure=grid_figure,
    )


def grid_figure(spec: Spec, rows: list[dict[str, Any]], out: Path) -> Path:
    """Success and p95 peak |F| against each axis, one line per policy."""
    by_label = {r["label"]: r for r in rows}
    fig = Figure(figsize=(10.5, 5.4), layout="constrained")
    axes = fig.subplots(2, len(AXES), squeeze=False)
    for col, (axis, (title, values, _)) in enumerate(AXES.items()):
        for label, _policy, _own in POLICIES:
            found = [(v, by_label.get(_label(axis, v, label))) for v in values]
            points = [(v, r) for v, r in found if r is not None]
            if not points:
                continue
            xs = [v for v, _ in points]
            axes[0, col].plot(xs, [100 * r["success"] for _, r in points], marker="o", label=label)
            axes[1, col].plot(
                xs, [r["p95_peak_force_n"] for _, r in points], marker="o", label=label
            )
        axes[0, col].set(title=title, ylabel="success, %", ylim=(-2, 102))
        axes[1, col].set(xlabel=title, ylabel="p95 peak |F|, N")
        if axis == "clearance":
            for row in (0, 1):
                axes[row, col].invert_xaxis()  # tighter to the right
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, out / "grid.png")


__all__ = ["AXES", "POLICIES", "grid", "grid_figure"]
