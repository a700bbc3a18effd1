"""The README's headline table, made from the committed results: each row reads its numbers
from one results file under ``results/``, sets them beside the paper's and links to the page
the file belongs to.

``peg-in-hole report --readme README.md`` writes the table between the README's two markers;
``--check`` says whether the README holds what the results give. A row's condition (system,
seed, scenario) is part of its text, so a row compares like with like.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

BEGIN = (
    "<!-- headline: made by `peg-in-hole report --readme README.md` from results/; do not edit -->"
)
END = "<!-- end of headline -->"
MAX_CELL = 200
"""Characters a cell may hold (links count as written)."""


def pct(x: float) -> str:
    return f"{100 * x:.1f}%"


def _row(data: dict[str, Any], label: str) -> dict[str, Any]:
    for row in data["rows"]:
        if row["label"] == label:
            return dict(row)
    raise KeyError(f"no row {label!r} in {data.get('spec', 'the results')}")


def _iqm(data: dict[str, Any], label: str) -> str:
    for row in data["intervals"]:
        if row["label"] == label:
            iqm = row["iqm"]
            return f"{pct(iqm['point'])} [{100 * iqm['low']:.1f}, {100 * iqm['high']:.1f}]"
    raise KeyError(f"no interval {label!r} in {data.get('spec', 'the results')}")


def _system(s: dict[str, Any]) -> str:
    return f"{pct(s['success_rate'])}, {s['time_s']['mean']:.2f} s, {s['max_force_n']['p95']:.1f} N"


def _conditions(data: dict[str, Any]) -> str:
    def met(task: str) -> str:
        cells = [c for c in data["conditions"] if c["task"] == task]
        good = sum(1 for c in cells if c["meets"] and all(c["meets"].values()))
        return f"{good} of {len(cells)}"

    return f"{met('assembly')}; {met('insertion')}"


def _ablation(data: dict[str, Any]) -> str:
    whole = _row(data, "robust, whole")
    spiral = _row(data, "spiral for the learned search")
    force = _row(data, "the PI force law alone for the learned insertion")
    return (
        f"{pct(whole['success'])}, {whole['mean_time_s']:.2f} s; spiral search "
        f"{pct(spiral['success'])}; PI force law insertion {pct(force['success'])}, "
        f"{force['mean_time_s']:.2f} s"
    )


def _table6(data: dict[str, Any]) -> str:
    row = _row(data, "PPO, phased (shipped)")
    return f"{pct(row['success'])}, {row['mean_time_s']:.2f} s"


def _table4(data: dict[str, Any]) -> str:
    labels = ("PPO", "SAC", "TD3", "DDPG")
    return "; ".join(_iqm(data, label) for label in labels)


def _fig15(data: dict[str, Any]) -> str:
    return "; ".join(_iqm(data, label) for label in ("fuzzy reward", "traditional reward"))


def _table5(data: dict[str, Any]) -> str:
    labels = ("w1=0.2, w2=0.8", "w1=0.15, w2=0.85", "w1=0.4, w2=0.6", "w1=0.3, w2=0.7")
    return ", ".join(pct(_row(data, label)["success"]) for label in labels)


def _table11(data: dict[str, Any]) -> str:
    labels = ("tri-modal", "force-position", "position", "force")
    return ", ".join(pct(_row(data, label)["success"]) for label in labels)


def _deploy(d: dict[str, Any]) -> str:
    return (
        f"{pct(d['success_rate'])}, {d['deadline_misses']} misses, "
        f"{d['p95_peak_force_n']:.1f} N, {d['round_trip_ms']['p99']:.2f} ms"
    )


@dataclass(frozen=True)
class Headline:
    """One row: what it measures, the results file it reads, and the paper's figure."""

    result: str
    source: str
    """The results file, relative to the repository root."""
    page: str
    """The page the row links to, relative to the repository root."""
    ours: Callable[[dict[str, Any]], str]
    paper: str
    command: str


ROWS = (
    Headline(
        "`robust` system, whole assembly, nominal, seed 2026: success, mean time, p95 peak force",
        "results/systems/robust_nominal_2026/summary.json",
        "results/systems/robust_nominal_2026.txt",
        _system,
        "98%, 5.72 s (Table 6)",
        "`peg-in-hole evaluate assembly --seed 2026`",
    ),
    Headline(
        "`robust`, whole assembly, randomized, ±10° hole tilt, seed 2026: the same",
        "results/systems/robust_randomized_tilt10_2026/summary.json",
        "results/systems/robust_randomized_tilt10_2026.txt",
        _system,
        "96%, 6.50 s, 70 N (Table 9, ±10°)",
        "`peg-in-hole evaluate assembly --randomize --tilt-range 10 --seed 2026`",
    ),
    Headline(
        "`robust`, randomized, 3 shapes × 4 fits (1.0–0.1 mm) × 3 materials, 1×50 a cell: "
        "cells meeting the targets, whole assembly; insertion alone",
        "results/conditions/conditions.json",
        "results/conditions/conditions.md",
        _conditions,
        "–",
        "`peg-in-hole reproduce conditions`",
    ),
    Headline(
        "`robust`, randomized, ±10°: the whole system; with the spiral for the learned search; "
        "with the PI force law for the learned insertion",
        "results/ablation/ablation.json",
        "results/ablation/ablation.md",
        _ablation,
        "–",
        "`peg-in-hole reproduce ablation`",
    ),
    Headline(
        "Table 6, `paper` system, whole assembly, nominal, seed 2024: success, mean time",
        "results/table6/table6.json",
        "results/table6/table6.md",
        _table6,
        "98%, 5.72 s",
        "`peg-in-hole reproduce table6`",
    ),
    Headline(
        "Table 4, insertion at the 1 mm fit, 5 seeds a row: PPO, SAC, TD3, DDPG; IQM [95% CI]",
        "results/table4/table4.json",
        "results/table4/table4.md",
        _table4,
        "99.2%, 58.0%, 52.4%, 94.0%",
        "`peg-in-hole reproduce table4`",
    ),
    Headline(
        "Fig. 15, insertion at the 1 mm fit, 5 seeds each: fuzzy, traditional reward; IQM [95% CI]",
        "results/fig15/fig15.json",
        "results/fig15/fig15.md",
        _fig15,
        "93.8%, 86.0%",
        "`peg-in-hole reproduce fig15`",
    ),
    Headline(
        "Table 5, traditional reward at (w1, w2) = (0.2, 0.8), (0.15, 0.85), (0.4, 0.6), "
        "(0.3, 0.7); mean of 5 seeds",
        "results/table5/table5.json",
        "results/table5/table5.md",
        _table5,
        "90.2%, 70.8%, 87.4%, 99.0%",
        "`peg-in-hole reproduce table5`",
    ),
    Headline(
        "Table 11, search by observation, 3 seeds a row: tri-modal, force-position, position, "
        "force; mean",
        "results/table11/table11.json",
        "results/table11/table11.md",
        _table11,
        "100%, 100%, 74.4%, 63.7%",
        "`peg-in-hole reproduce table11`",
    ),
    Headline(
        "`robust` deployed on the sim backend, 100 assemblies at 200 Hz on the wall clock: "
        "success, deadline misses, p95 peak force, observation to action p99",
        "results/deploy/robust/run_2026.json",
        "results/deploy/robust/run_2026.txt",
        _deploy,
        "87% on the real robot (Table 7); 97.78 ms",
        "`peg-in-hole run --backend sim --trials 100 --seed 2026`",
    ),
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def table(root: str | Path = ".", rows: tuple[Headline, ...] = ROWS) -> str:
    """The headline table as Markdown, its numbers read from ``root``'s results files."""
    root = Path(root)
    lines = ["| result | this project | paper | made by |", "| --- | --- | --- | --- |"]
    for row in rows:
        data = json.loads((root / row.source).read_text())
        cells = (f"[{row.result}]({row.page})", row.ours(data), row.paper, row.command)
        for cell in cells:
            if len(cell) > MAX_CELL:
                raise ValueError(
                    f"a headline cell is {len(cell)} characters (> {MAX_CELL}): {cell}"
                )
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def with_table(readme: str, made: str) -> str:
    """``readme`` with the text between its two markers replaced by ``made``."""
    if BEGIN not in readme or END not in readme:
        raise ValueError(f"the README must hold the two markers {BEGIN!r} and {END!r}")
    head, rest = readme.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{made}{END}{tail}"
