"""Beyond the paper: the default system in every condition it may meet.

``peg-in-hole reproduce conditions``: the ``robust`` system (:mod:`peg_in_hole.systems`) with its
shipped policies, domain randomization on at ``--randomize``'s default ranges, in every cell of
{cylinder, square, triangle} × {1.0, 0.5, 0.3, 0.1 mm clearance} × {aluminium, steel, nylon},
1 group × 50 trials of the evaluation seed a cell, for two tasks: the whole assembly (what
``peg-in-hole evaluate assembly --randomize`` runs) and the insertion alone (``evaluate
insertion --randomize``). ``--quick``: 10 trials a cell.

The table sets each cell beside the targets (:data:`TARGETS`) and beside the paper's Table 8
and Table 10 where a cell is one of their configurations. A cell whose env refuses its config
(a touch-off whose peg does not fit on the hole's wall) is reported as refused with the one-line
reason, and the other cells run.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from peg_in_hole.agents.environments import make_env
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.archive import restored
from peg_in_hole.experiments.cells import Cell, Spec, format_made_by
from peg_in_hole.experiments.paper import TABLE_8, TABLE_10
from peg_in_hole.experiments.records import read_record
from peg_in_hole.experiments.robustness import TABLE_8_CASES, TABLE_10_CASES, _case
from peg_in_hole.experiments.runner import reproduce
from peg_in_hole.io import save_figure, write_json, write_text
from peg_in_hole.sim.randomize import randomize_keys
from peg_in_hole.sim.scene_config import ContactConfig
from peg_in_hole.systems import DEFAULT_SYSTEM
from peg_in_hole.systems import system as get_system

NAME = "conditions"
"""The spec's name: ``peg-in-hole reproduce conditions``."""
TASKS = {
    "assembly": "the whole assembly (`peg-in-hole evaluate assembly --randomize`)",
    "insertion": "the insertion alone (`peg-in-hole evaluate insertion --randomize`)",
}
"""The two tasks, in table order, with what each runs."""
SHAPES = ("cylinder", "square", "triangle")
CLEARANCES_MM = (1.0, 0.5, 0.3, 0.1)
MATERIALS = {"aluminium": "aluminium_6061", "steel": "steel", "nylon": "nylon"}
"""The materials by their name in the table, each a ``scene.contact.material`` preset."""
TARGETS = {"success": 0.99, "p95_force_n": 30.0, "p95_force_n_tightest": 50.0}
"""What every cell should meet: 99% success (the whole assembly and the insertion alone), a
p95 peak |F| of at most 30 N, or 50 N at the tightest fit (:data:`TIGHTEST_MM`)."""
TIGHTEST_MM = 0.1
"""The fit at which the force target is :data:`TARGETS`' ``p95_force_n_tightest``."""


def label(task_name: str, shape: str, clearance_mm: float, material: str) -> str:
    """A cell's row name, e.g. ``assembly: triangle, 0.5 mm, aluminium`` (Table 8's case
    names after the task)."""
    return f"{task_name}: {shape}, {clearance_mm:g} mm, {material}"


def scenario(shape: str, clearance_mm: float, material: str) -> dict[str, Any]:
    """The env keys of a condition: the part, the fit, the material, and domain randomization
    at its default ranges (``--randomize``)."""
    return {**randomize_keys(), **_case(shape, clearance_mm, MATERIALS[material])}


def system_keys(task_name: str) -> dict[str, Any]:
    """The keys the default system runs ``task_name`` with: its skills' settings, then what
    its shipped policies run with (as :func:`~peg_in_hole.envs.registry.system_config`)."""
    return {**get_system(DEFAULT_SYSTEM).keys(task_name), **task(task_name).bundled_env}


def target_force_n(clearance_mm: float) -> float:
    """The p95 peak |F| a cell of this fit should stay under, N."""
    tight = clearance_mm <= TIGHTEST_MM + 1e-9
    return TARGETS["p95_force_n_tightest" if tight else "p95_force_n"]


def _paper_cases() -> list[tuple[str, str, float, tuple[str, float, str]]]:
    """Tables 8 and 10: (table, case, paper success, (shape, clearance, material))."""
    named = {preset: name for name, preset in MATERIALS.items()}
    out = []
    for table, cases, numbers in (
        ("Table 8", TABLE_8_CASES, TABLE_8),
        ("Table 10", TABLE_10_CASES, TABLE_10),
    ):
        for case, keys in cases.items():
            preset = keys.get("scene.contact.material", ContactConfig().material)
            where = (keys["scene.peg.shape"], keys["scene.hole.clearance_mm"], named[preset])
            out.append((table, case, numbers[case], where))
    return out


def paper_beside() -> dict[str, dict[str, Any]]:
    """Each cell that is one of Table 8's or Table 10's configurations (either task): the
    table, its case and the paper's success."""
    out = {}
    for table, case, success, where in _paper_cases():
        if where[1] not in CLEARANCES_MM:
            continue
        for name in TASKS:
            out[label(name, *where)] = {"table": table, "case": case, "success": success}
    return out


def unmatched_paper_cases() -> list[str]:
    """The cases of Tables 8 and 10 at a fit this grid does not hold."""
    return [
        f"{table}, {case} (paper {100 * success:.1f}%)"
        for table, case, success, (_, clearance, _) in _paper_cases()
        if clearance not in CLEARANCES_MM
    ]


def conditions(quick: bool = False) -> Spec:
    """Every condition for both tasks (see the module's docstring)."""
    trials = 10 if quick else 50
    cells = tuple(
        Cell(
            label(name, shape, clearance, material),
            None,
            "bundled",
            1,
            trials,
            task=name,
            env=tuple(
                sorted({**system_keys(name), **scenario(shape, clearance, material)}.items())
            ),
        )
        for name in TASKS
        for shape in SHAPES
        for clearance in CLEARANCES_MM
        for material in MATERIALS
    )
    beside = paper_beside()
    return Spec(
        NAME,
        f"The {DEFAULT_SYSTEM} system under domain randomization, by shape, fit and material",
        cells,
        {name: paper["success"] for name, paper in beside.items()},
    )


def refusal(cell: Cell) -> str | None:
    """The one-line reason the cell's env refuses the config its evaluation runs
    (:meth:`~peg_in_hole.experiments.cells.Cell.evaluated_env`), or None when it does not."""
    config = cell.evaluated_env()
    try:
        env = make_env(config)
    except ValueError as why:
        return str(why).splitlines()[0]
    env.close()
    return None


def reproduce_conditions(
    spec: Spec,
    out: Path,
    quick: bool = False,
    cells_root: Path | None = None,
    **options: Any,
) -> dict[str, Any]:
    """:func:`~peg_in_hole.experiments.runner.reproduce` on the cells their env does not
    refuse (:func:`refusal`), then the conditions table (``conditions.md``, ``conditions.json``:
    every cell, the refused ones with their reason) and its heat map; ``options`` go to
    ``reproduce``. Returns the table's JSON."""
    root = out if cells_root is None else cells_root
    refused = {c.key: why for c in spec.cells if (why := refusal(c)) is not None}
    runs = tuple(c for c in spec.cells if c.key not in refused)
    kept = {k: v for k, v in spec.paper.items() if k in {c.label for c in runs}}
    report = reproduce(
        replace(spec, cells=runs, paper=kept), out, quick=quick, cells_root=cells_root, **options
    )
    summaries = {
        c.key: read_record(root / "cells" / c.key / "result.json", c.key)["summary"] for c in runs
    }
    report["cells"] = [
        {
            "label": c.label,
            "key": c.key,
            "restored": restored(root / "cells" / c.key),
            "refused": refused.get(c.key),
        }
        for c in spec.cells
    ]
    return write_conditions(spec, condition_rows(spec, summaries, refused), out, quick, report)


def condition_rows(
    spec: Spec, summaries: dict[str, dict[str, Any]], refused: dict[str, str]
) -> list[dict[str, Any]]:
    """One row per cell of ``spec`` that has a summary (by cell key) or is refused: its
    condition, its results, the targets and whether it meets them, the paper's number beside."""
    beside = paper_beside()
    rows = []
    for cell in spec.cells:
        s, why = summaries.get(cell.key), refused.get(cell.key)
        if s is None and why is None:
            continue
        env = dict(cell.env)
        named = {preset: name for name, preset in MATERIALS.items()}
        clearance = float(env["scene.hole.clearance_mm"])
        row: dict[str, Any] = {
            "label": cell.label,
            "key": cell.key,
            "task": cell.task_name,
            "shape": env["scene.peg.shape"],
            "clearance_mm": clearance,
            "material": named.get(env["scene.contact.material"], env["scene.contact.material"]),
            "refused": why,
            "paper": beside.get(cell.label),
            "targets": {"success": TARGETS["success"], "p95_force_n": target_force_n(clearance)},
        }
        if s is not None:
            row |= {
                "trials": s["n_trials"],
                "system": s["system"],
                "success": s["success_rate"],
                "search_success": s.get("search_success_rate"),
                "insertion_success": s.get("insertion_success_rate"),
                "mean_time_s": s["time_s"]["mean"],
                "p95_peak_force_n": s["max_force_n"]["p95"],
                "p95_peak_torque_nm": s["max_torque_nm"]["p95"],
            }
            force = row["p95_peak_force_n"]
            row["meets"] = {
                "success": row["success"] >= TARGETS["success"],
                "force": force is not None and force <= row["targets"]["p95_force_n"],
            }
        rows.append(row)
    return rows


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f}%"


def _num(value: float | None, digits: int) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _verdict(row: dict[str, Any]) -> str:
    if row["refused"] is not None:
        return f"refused: {row['refused']}"
    missed = [k for k, ok in row["meets"].items() if not ok]
    return "yes" if not missed else "no: " + ", ".join(missed)


def format_conditions(spec: Spec, rows: list[dict[str, Any]], quick: bool) -> str:
    """The conditions table as Markdown: one section per task, then the paper's cases this
    grid does not hold."""
    t = TARGETS
    head = f"## {spec.title}\n\n"
    if quick:
        head += "**Quick run: 10 trials a cell; not the protocol.**\n\n"
    head += (
        f"Targets: success ≥ {100 * t['success']:g}% (the whole assembly and the insertion "
        f"alone), p95 peak |F| ≤ {t['p95_force_n']:g} N (≤ {t['p95_force_n_tightest']:g} N at "
        f"{TIGHTEST_MM:g} mm). Domain randomization at `--randomize`'s default ranges, "
        f"{spec.cells[0].groups} × {spec.cells[0].trials} trials a cell on the evaluation seed "
        f"{spec.cells[0].seed}; the paper's column: its Table 8 (a real robot) "
        "or Table 10 (simulation, nominal physics) for the same configuration.\n"
    )
    for name, what in TASKS.items():
        mine = [r for r in rows if r["task"] == name]
        ran = [r for r in mine if r["refused"] is None]
        met = sum(all(r["meets"].values()) for r in ran)
        refused = len(mine) - len(ran)
        head += f"\n### {what[0].upper()}{what[1:]}\n\n"
        head += f"{met} of {len(ran)} cells run meet the targets; {refused} refused.\n\n"
        head += (
            "| shape | clearance | material | trials | success | search | insertion | mean time s "
            "| p95 F N | p95 M N·m | system | paper | meets the targets |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
        )
        for r in mine:
            paper = (
                "–"
                if r["paper"] is None
                else f"{_pct(r['paper']['success'])} ({r['paper']['table']})"
            )
            if r["refused"] is not None:
                values = ["–"] * 8
            else:
                values = [
                    str(r["trials"]),
                    _pct(r["success"]),
                    _pct(r["search_success"]),
                    _pct(r["insertion_success"]),
                    _num(r["mean_time_s"], 2),
                    _num(r["p95_peak_force_n"], 1),
                    _num(r["p95_peak_torque_nm"], 2),
                    f"`{r['system']}`",
                ]
            cells = [r["shape"], f"{r['clearance_mm']:g} mm", r["material"], *values, paper]
            head += "| " + " | ".join([*cells, _verdict(r)]) + " |\n"
    if missing := unmatched_paper_cases():
        head += (
            "\nThe paper's cases at a fit this grid does not hold: " + "; ".join(missing) + ".\n"
        )
    return head


def conditions_figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """The heat map: shape × fit rows against material columns, one panel per task; the
    colour is the success, each cell annotated with its success and p95 peak |F| (a tick where
    it meets the targets), grey where refused."""
    fits = [(s, c) for s in SHAPES for c in CLEARANCES_MM]
    fig = Figure(figsize=(9.0, 7.0), layout="constrained")
    axes = fig.subplots(1, len(TASKS), squeeze=False)[0]
    image = None
    for ax, name in zip(axes, TASKS, strict=True):
        by = {(r["shape"], r["clearance_mm"], r["material"]): r for r in rows if r["task"] == name}
        grid = np.full((len(fits), len(MATERIALS)), np.nan)
        for i, (shape, clearance) in enumerate(fits):
            for j, material in enumerate(MATERIALS):
                r = by.get((shape, clearance, material))
                if r is None:
                    continue
                if r["refused"] is not None:
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, color="0.8"))
                    ax.text(j, i, "refused", ha="center", va="center", fontsize=7)
                    continue
                grid[i, j] = 100 * r["success"]
                force = "–" if r["p95_peak_force_n"] is None else f"{r['p95_peak_force_n']:.0f} N"
                tick = " ✓" if all(r["meets"].values()) else ""
                text = f"{grid[i, j]:.0f}%{tick}\n{force}"
                ax.text(j, i, text, ha="center", va="center", fontsize=7)
        image = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
        ax.set_xticks(range(len(MATERIALS)), list(MATERIALS))
        ax.set_yticks(range(len(fits)), [f"{s}, {c:g} mm" for s, c in fits], fontsize=8)
        for edge in range(len(CLEARANCES_MM), len(fits), len(CLEARANCES_MM)):
            ax.axhline(edge - 0.5, color="black", linewidth=1.0)  # between the shapes
        ax.set_title(name, fontsize=10)
    if image is not None:
        fig.colorbar(image, ax=list(axes), label="success, %", shrink=0.6)
    fig.suptitle("success (colour) and p95 peak |F|; ✓: meets the targets", fontsize=9)
    return save_figure(fig, path)


def write_conditions(
    spec: Spec, rows: list[dict[str, Any]], out: Path, quick: bool, report: dict[str, Any]
) -> dict[str, Any]:
    """Write the table (``NAME.md``, ``NAME.json``: ``report``, the runner's, with the rows
    added) and then its heat map (``NAME.png``), each atomically; the JSON written."""
    figure = out / f"{spec.name}.png"
    made: dict[str, Any] = {k: report[k] for k in ("git", "versions", "machine") if k in report}
    text = format_conditions(spec, rows, quick) + f"\n![{figure.stem}]({figure.name})\n"
    if "git" in made and "machine" in made:
        text += format_made_by(spec.name, quick, out, made)
    data = {**report, "targets": TARGETS, "conditions": rows}
    write_text(out / f"{spec.name}.md", text)
    write_json(out / f"{spec.name}.json", data)
    conditions_figure(rows, figure)
    return data


__all__ = [
    "CLEARANCES_MM",
    "MATERIALS",
    "NAME",
    "SHAPES",
    "TARGETS",
    "TASKS",
    "TIGHTEST_MM",
    "condition_rows",
    "conditions",
    "conditions_figure",
    "format_conditions",
    "label",
    "paper_beside",
    "refusal",
    "reproduce_conditions",
    "scenario",
    "system_keys",
    "target_force_n",
    "unmatched_paper_cases",
]
