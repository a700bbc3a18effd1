"""What each part of the robust system is worth: leave one out.

``peg-in-hole reproduce ablation`` runs the ``robust`` system (:mod:`peg_in_hole.systems`) on the
whole assembly, under domain randomization at ``--randomize``'s default ranges and the hole
tilted uniformly within ±10° about both horizontal axes. It then runs the same system less one
part at a time:

- each of its skills, set back to the paper's values (:attr:`~peg_in_hole.systems.Skill.off`);
- the learned search, replaced by the spiral (200 steps, as Table 6 gives it);
- the learned insertion, replaced by the PI force law alone (``zero``) and by adaptive
  impedance;
- the U-Net's masks, replaced by the simulator's ground truth (an upper bound).

Every row runs robust's shipped policies (``conditions``, one per stage) unless it replaces one,
5 groups × 50 trials of the cells' evaluation seed. Every row runs again in each of six
conditions (:data:`CONDITIONS`: the conditions table's shapes at 0.5 and 0.1 mm, under
``--randomize``), 1×50 a cell. The figure sets each row's success, mean time and p95 peak force
beside the whole system's, and each row's success in each condition. The assembly rows of the table give the search's and the
insertion's success, and the runner's JSON every seed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.conditions import SHAPES, scenario, system_keys
from peg_in_hole.experiments.learned import learning_notes
from peg_in_hole.io import save_figure
from peg_in_hole.sim.randomize import randomize_keys
from peg_in_hole.systems import DEFAULT_SYSTEM
from peg_in_hole.systems import system as get_system

TILT_DEG = 10.0
"""The tilt range of the scenario, ± degrees about world x and y."""
SCENARIO: dict[str, Any] = {**randomize_keys(), "randomize.hole_tilt_deg": (-TILT_DEG, TILT_DEG)}
"""The world every row meets: ``--randomize --tilt-range 10``."""
POLICY = "conditions+conditions"
"""Robust's shipped policies, the search's and the handed-over insertion's, named outright so a
row less a skill still runs them (``bundled`` under a system that is not robust's would run each
task's own)."""
NEEDS = {"touch_off": ("rectify",), "fast_bore": ("entry_walk",)}
"""Skills that cannot run without another: left out with it (the views are rectified onto the
face the touch-off measures; the walk at the entry waits for a depth short of the bore's)."""
WHOLE = f"{DEFAULT_SYSTEM}, whole"
"""The row every other is measured against."""
CONDITIONS = tuple((shape, clearance) for shape in SHAPES for clearance in (0.5, 0.1))
"""The conditions table reduced to one row per shape × {0.5, 0.1 mm}, in aluminium, under
``--randomize`` (no tilt beyond its default ±0.5°), 1×50 a cell as that table runs them."""


SPIRAL = "spiral for the learned search"
FORCE_LAW = "the PI force law alone for the learned insertion"
IMPEDANCE = "adaptive impedance for the learned insertion"
COMPARISONS = (
    ("the learned search", WHOLE, SPIRAL, None),
    ("the learned insertion", WHOLE, FORCE_LAW, "insertion"),
    ("the learned insertion", WHOLE, IMPEDANCE, "insertion"),
)
"""Each learned skill against its stand-ins under the tilted scenario (issue 37's second table):
(the skill, its row, the stand-in's row, the stage whose time counts)."""


def rows() -> list[tuple[str, dict[str, Any], str]]:
    """Each row: its label, its env keys on top of the scenario, its policy."""
    keys = system_keys("assembly")  # robust's skills, the U-Net's masks
    out = [(WHOLE, keys, POLICY)]
    system = get_system(DEFAULT_SYSTEM)
    for skill in system.skills:
        if not skill.keys_in("assembly"):
            continue  # a skill of another task's stage (the insertion task's own scene)
        off = skill.keys_in("assembly", on=False)
        label = f"less {skill.name}"
        for other in NEEDS.get(skill.name, ()):
            off.update(system.skill(other).keys_in("assembly", on=False))
            label += f" (and {other}, which needs it)"
        out.append((label, {**keys, **off}, POLICY))
    out += [
        (
            SPIRAL,
            {**keys, "search.task.max_steps": 200},
            "spiral+conditions",
        ),
        (FORCE_LAW, keys, "conditions+zero"),
        (IMPEDANCE, keys, "conditions+impedance"),
        (
            "ground-truth masks for the U-Net's (an upper bound)",
            {**keys, "search.task.masks": "ground-truth"},
            POLICY,
        ),
    ]
    return out


def ablation(quick: bool = False) -> Spec:
    """The leave-one-out table (see the module's docstring): every row under the tilted
    scenario, 5×50; then every row in each condition of :data:`CONDITIONS`, 1×50."""
    groups, trials = (2, 10) if quick else (5, 50)
    made = rows()
    cells = [
        Cell(label, None, policy, groups, trials, task="assembly", env=_env(keys, SCENARIO))
        for label, keys, policy in made
    ]
    for shape, clearance in CONDITIONS:
        world = scenario(shape, clearance, "aluminium")
        cells += [
            Cell(
                condition_label(label, shape, clearance),
                None,
                policy,
                1,
                10 if quick else 50,
                task="assembly",
                env=_env(keys, world),
            )
            for label, keys, policy in made
        ]
    return Spec(
        "ablation",
        f"What each part of the {DEFAULT_SYSTEM} system is worth: the whole assembly under "
        f"randomization and ±{TILT_DEG:g}° tilts, one part left out at a time; then in each of "
        f"{len(CONDITIONS)} conditions",
        tuple(cells),
        figure=ablation_figure,
        reference=WHOLE,
        notes=lambda spec, root: learning_notes(spec, root, COMPARISONS),
    )


def _env(keys: dict[str, Any], world: dict[str, Any]) -> tuple[tuple[str, Any], ...]:
    return tuple(sorted({**keys, **world}.items()))


def condition_label(label: str, shape: str, clearance_mm: float) -> str:
    """A row's label in one condition of :data:`CONDITIONS`."""
    return f"{label} · {shape} {clearance_mm:g} mm"


def ablation_figure(spec: Spec, rows: list[dict[str, Any]], out: Path) -> Path:
    """Under the tilted scenario, each row's success, mean simulated time and p95 peak force
    beside the whole system's (a row with no success has no time: it is marked so); then each
    row's success in each condition, as a heat map."""
    by_label = {r["label"]: r for r in rows}
    tilted = [r for r in rows if " · " not in r["label"]]
    whole = by_label[WHOLE]
    others = tilted  # the whole system's row first, at zero: every panel's rows line up
    fig = Figure(figsize=(16.0, 0.32 * len(tilted) + 1.8), layout="constrained")
    panels = fig.subplots(1, 4, width_ratios=(1.0, 1.0, 1.0, 1.3))
    ys = list(range(len(others)))
    measures = (
        ("success", 100.0, "success, points", "{:.1f}%", True),
        ("mean_time_s", 1.0, "mean time, s", "{:.2f} s", False),
        ("p95_peak_force_n", 1.0, "p95 peak |F|, N", "{:.1f} N", False),
    )
    for ax, (key, scale, name, fmt, higher_better) in zip(panels, measures, strict=False):
        ref = whole[key]
        for y, r in zip(ys, others, strict=True):
            if r[key] is None or ref is None:
                ax.text(0.0, y, " no success", va="center", fontsize=7)
                continue
            delta = scale * (r[key] - ref)
            worse = delta < 0 if higher_better else delta > 0
            ax.barh(y, delta, color="tab:red" if worse else "tab:green")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_yticks(ys, [r["label"] for r in others] if ax is panels[0] else [], fontsize=8)
        ax.set_ylim(len(others) - 0.5, -0.5)
        ax.set(xlabel=f"{name}\nagainst the whole system's " + fmt.format(scale * (ref or 0.0)))
    panels[0].set_title(f"randomized, ±{TILT_DEG:g}° tilt, 5×50", fontsize=9)
    heat = panels[3]
    names = [r["label"] for r in tilted]
    grid = [
        [
            100 * by_label[key]["success"] if (key := condition_label(n, s, c)) in by_label else 0
            for s, c in CONDITIONS
        ]
        for n in names
    ]
    image = heat.imshow(grid, vmin=0, vmax=100, cmap="RdYlGn", aspect="auto")
    for i, line in enumerate(grid):
        for j, value in enumerate(line):
            heat.text(j, i, f"{value:.0f}", ha="center", va="center", fontsize=7)
    heat.set_xticks(range(len(CONDITIONS)), [f"{s}\n{c:g} mm" for s, c in CONDITIONS], fontsize=7)
    heat.set_yticks(range(len(names)), [])
    heat.set_title("success, %, randomized, 1×50 a condition (aluminium)", fontsize=9)
    fig.colorbar(image, ax=heat, shrink=0.6)
    fig.suptitle(spec.title, fontsize=9)
    return save_figure(fig, out / "ablation.png")


__all__ = [
    "CONDITIONS",
    "POLICY",
    "SCENARIO",
    "ablation",
    "ablation_figure",
    "condition_label",
    "rows",
]
