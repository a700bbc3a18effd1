"""The paper's Table 6 layout for whole-assembly evaluations: search success, insertion
success and assembly time per group, ours above the paper's, and the figures the targets of
the assembly are judged on."""

from __future__ import annotations

from typing import Any

from peg_in_hole.experiments.paper import FIG_17_STEPS, TABLE_6

_ROWS = (
    ("search_success", "search success", True),
    ("insertion_success", "insertion success", True),
    ("assembly_time_s", "assembly time s", False),
)


def _cell(value: float | None, percent: bool) -> str:
    if value is None:
        return "–"
    return f"{100 * value:.1f}%" if percent else f"{value:.2f}"


def _ratio(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def _average(summary: dict[str, Any], key: str) -> float | None:
    value = {
        "search_success": summary["search_success_rate"],
        "insertion_success": summary["insertion_success_rate"],
    }.get(key, summary["time_s"]["mean"])
    return None if value is None else float(value)


PaperStages = tuple[str, dict[str, tuple[float, ...]]]
"""A paper table in Table 6's layout: its name and its rows (Table 6, or Table 9 under tilt)."""
TABLE_6_PAPER: PaperStages = ("Table 6", TABLE_6)


def format_table6(
    rows: list[tuple[str, dict[str, Any]]], paper: PaperStages = TABLE_6_PAPER
) -> str:
    """Table 6 for each labelled assembly summary, the paper's rows (``paper``) after ours."""
    n_groups = len(rows[0][1]["groups"]) if rows else 5
    head = ["", *(f"exp {g + 1}" for g in range(n_groups)), "average"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, summary in rows:
        table = summary["table6"]
        for key, name, percent in _ROWS:
            cells = [_cell(v, percent) for v in table[key]]
            cells.append(_cell(_average(summary, key), percent))
            lines.append(f"| {name}: {label} | " + " | ".join(cells) + " |")
    title, numbers = paper
    if n_groups == len(numbers["search_success"]) - 1:
        for key, name, percent in _ROWS:
            cells = [_cell(v, percent) for v in numbers[key]]
            lines.append(f"| {name}: paper {title} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def assembly_lines(label: str, s: dict[str, Any], paper: PaperStages = TABLE_6_PAPER) -> list[str]:
    """The assembly's figures beside its targets (``paper``'s averages), one line each."""
    numbers = paper[1]
    h = s["handoff"]
    peaks = s["stage_peaks"]
    total = s["steps"]["median"]
    steps = s["stage_steps"]
    return [
        f"{label}: overall {100 * s['success_rate']:.1f}% of {s['n_trials']} "
        f"(paper {100 * numbers['insertion_success'][-1]:.0f}%), "
        f"search {_cell(s['search_success_rate'], True)}, insertion after a hand-off "
        f"{_cell(s['insertion_success_rate'], True)}, mean simulated time "
        f"{_cell(s['time_s']['mean'], False)} s (paper {numbers['assembly_time_s'][-1]:.2f} s)",
        f"  steps of the successes: median total {total if total is None else f'{total:g}'} "
        f"(paper Fig. 17: {FIG_17_STEPS[0]}-{FIG_17_STEPS[1]}), search median "
        f"{steps['search']['median']}, insertion median {steps['insertion']['median']}",
        f"  peak |F| p95: whole {s['max_force_n']['p95']:.1f} N, search "
        f"{_cell(peaks['search']['force_n']['p95'], False)} N, insertion "
        f"{_cell(peaks['insertion']['force_n']['p95'], False)} N; peak |M| p95 whole "
        f"{s['max_torque_nm']['p95']:.2f} N·m",
        f"  hand-off: {h['fired']} fired, precision {_ratio(h['precision'])}, recall "
        f"{_ratio(h['recall'])} ({h['true_positives']} of {h['in_mouth_episodes']} with the peg "
        "in the mouth), "
        f"{h['false_handoffs']} false; force-limit ends {s['force_limit_trials']}, "
        f"unstable {s['sim_unstable_trials']}",
    ]


__all__ = ["TABLE_6_PAPER", "PaperStages", "assembly_lines", "format_table6"]
