"""The fuzzy reward surfaces as tables and heat maps (the shape of paper Table 2 and Fig. 4)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peg_in_hole.io import save_figure
from peg_in_hole.rewards import (
    FuzzySystem,
    InsertionReward,
    InsertionRewardConfig,
    SearchReward,
    SearchRewardConfig,
)

MAX_POINTS = 1000
"""Most grid points per axis of a surface: a million values, about 0.3 GB at the peak; the
memory grows with points² (100,000 points asked for 75 GiB)."""


@dataclass(frozen=True)
class Surface:
    """A reward sampled on a grid: ``z[i, j]`` is the value at ``(x[j], y[i])``."""

    name: str
    """File stem and short id."""
    title: str
    """What the surface shows."""
    x_label: str
    """Name and unit of the horizontal axis."""
    y_label: str
    """Name and unit of the vertical axis."""
    x: NDArray[np.float64]
    """Grid along the horizontal axis, shape (nx,)."""
    y: NDArray[np.float64]
    """Grid along the vertical axis, shape (ny,)."""
    z: NDArray[np.float64]
    """Values, shape (ny, nx)."""


def _grid(
    name: str,
    title: str,
    xl: str,
    yl: str,
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    f: Callable[[NDArray[np.float64], NDArray[np.float64]], Any],
) -> Surface:
    xx, yy = np.meshgrid(x, y)
    z = np.asarray(f(xx, yy), dtype=np.float64)
    return Surface(name, title, xl, yl, x, y, z)


def reward_surfaces(
    search: SearchRewardConfig | None = None,
    insertion: InsertionRewardConfig | None = None,
    points: int = 9,
) -> list[Surface]:
    """Sample every fuzzy system of both rewards on a ``points × points`` grid of its domain
    (``points`` in [2, :data:`MAX_POINTS`])."""
    if not isinstance(points, int) or isinstance(points, bool) or not 2 <= points <= MAX_POINTS:
        raise ValueError(f"--points must be an integer in [2, {MAX_POINTS}], got {points!r}")
    s_cfg = SearchRewardConfig() if search is None else search
    i_cfg = InsertionRewardConfig() if insertion is None else insertion
    s_reward, i_reward = SearchReward(s_cfg), InsertionReward(i_cfg)
    position = FuzzySystem(i_cfg.position, "insertion.position")
    force = FuzzySystem(i_cfg.force, "insertion.force")
    layer2 = FuzzySystem(i_cfg.layer2, "insertion.layer2")

    def axis(domain: tuple[float, float]) -> NDArray[np.float64]:
        return np.linspace(domain[0], domain[1], points)

    dz_max = i_cfg.position.rows.domain[1]
    return [
        _grid(
            "search_quality",
            "search r² (Table 2)",
            "|d_x| [mm]",
            "|d_y| [mm]",
            axis(s_cfg.fuzzy.cols.domain),
            axis(s_cfg.fuzzy.rows.domain),
            s_reward.quality,
        ),
        _grid(
            "insertion_position",
            "insertion layer 1: position system",
            "depth d_z [mm]",
            "progress Δz [mm]",
            axis(i_cfg.position.cols.domain),
            axis(i_cfg.position.rows.domain),
            lambda d, dz: position(dz, d),
        ),
        _grid(
            "insertion_force",
            "insertion layer 1: force system",
            "peak |M| [N·m]",
            "peak |F| [N]",
            axis(i_cfg.force.cols.domain),
            axis(i_cfg.force.rows.domain),
            lambda m, f: force(f, m),
        ),
        _grid(
            "insertion_layer2",
            "insertion layer 2",
            "force output",
            "position output",
            axis(i_cfg.layer2.cols.domain),
            axis(i_cfg.layer2.rows.domain),
            lambda fo, po: layer2(po, fo),
        ),
        _grid(
            "insertion_quality",
            f"insertion r⁺ at Δz = {dz_max:g} mm, |M| = 0",
            "depth d_z [mm]",
            "peak |F| [N]",
            axis(i_cfg.position.cols.domain),
            axis(i_cfg.force.rows.domain),
            lambda d, f: i_reward.quality(d, np.full_like(d, dz_max), f, np.zeros_like(d)),
        ),
    ]


def format_surface(surface: Surface) -> str:
    """The surface as a fixed-width text table, rows ``y`` and columns ``x``."""
    head = f"{surface.y_label} \\ {surface.x_label}"
    lines = [f"{surface.title}", f"  {head}"]
    lines.append("  " + " " * 10 + "".join(f"{v:>8.3g}" for v in surface.x))
    for yv, row in zip(surface.y, surface.z, strict=True):
        lines.append(f"  {yv:>10.4g}" + "".join(f"{v:>8.3f}" for v in row))
    return "\n".join(lines)


def plot_surface(surface: Surface, path: str | Path) -> Path:
    """Write ``surface`` as a PNG heat map with its values annotated."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.2, 4.2), layout="constrained")
    ax = fig.add_subplot()
    mesh = ax.pcolormesh(
        surface.x, surface.y, surface.z, shading="nearest", cmap="viridis", vmin=0.0, vmax=1.0
    )
    fig.colorbar(mesh, ax=ax, label="reward")
    for i, yv in enumerate(surface.y):
        for j, xv in enumerate(surface.x):
            v = surface.z[i, j]
            ax.text(
                xv,
                yv,
                f"{v:.2f}",
                ha="center",
                va="center",
                fontsize=6,
                color="white" if v < 0.55 else "black",
            )
    ax.set(title=surface.title, xlabel=surface.x_label, ylabel=surface.y_label)
    return save_figure(fig, path)
