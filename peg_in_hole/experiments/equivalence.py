"""The committed tables' untrained cells set against their rows again, today's code recomputing
them (``python benchmarks/equivalence.py --cells``), and the tolerance of a comparison across
processor classes.

Same-seed episodes are bit-identical only on one class of processor
(:func:`peg_in_hole.provenance.machine`): a table made on this class is compared bit for bit,
one made on another (its ``machine``) within tolerance, :data:`SIGMAS` standard errors of the
difference for a success rate and :data:`RELATIVE_TOLERANCE` for steps, time and peak force. A
cell that runs another cell's trained model cannot be recomputed without training: it is
reported as not checked, with why.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

from peg_in_hole import provenance
from peg_in_hole.experiments.cells import CELL_REF
from peg_in_hole.experiments.runner import _rows, run_cell
from peg_in_hole.experiments.specs import SPECS

REPOSITORY = Path(__file__).resolve().parents[2]
"""The repository whose ``results/<spec>/<spec>.json`` are the committed tables."""

ROW_KEYS = ("success_per_seed", "median_steps", "mean_time_s", "p95_peak_force_n")
"""The entries of a table's row that an untrained cell's recomputation is set against."""
RELATIVE_TOLERANCE = 0.10
"""Across processor classes: how far (relative) a row's steps, time or peak force may be from
the committed one's (same-seed episodes there end differently: not comparable bit for bit)."""
SIGMAS = 3.0
"""Across processor classes: how many standard errors of the difference of two success rates
(binomial, pooled, each over the cell's trials) a seed's success may be from the committed one."""


def within_tolerance(now: dict[str, Any], then: dict[str, Any], trials: int) -> list[str]:
    """The row entries of ``now`` outside the tolerance of a comparison across processor
    classes (:data:`SIGMAS` for success rates, :data:`RELATIVE_TOLERANCE` for the rest), each
    as "key committed -> now"."""
    out = []
    for key in ROW_KEYS:
        a, b = then[key], now[key]
        if key == "success_per_seed":
            if len(a) != len(b):
                out.append(f"{key} {a} -> {b}")
                continue
            for x, y in zip(a, b, strict=True):
                if rates_apart(x, y, trials):
                    out.append(f"{key} {a} -> {b} (more than {SIGMAS:g} standard errors)")
                    break
        elif (a is None) != (b is None) or (
            a is not None and abs(b - a) > RELATIVE_TOLERANCE * max(abs(a), 1e-9)
        ):
            out.append(f"{key} {a} -> {b} (more than {100 * RELATIVE_TOLERANCE:g}%)")
    return out


def rates_apart(a: float, b: float, trials: int) -> bool:
    """Whether two success rates over ``trials`` each are more than :data:`SIGMAS` standard
    errors of their difference apart (binomial, pooled; at least one trial)."""
    pooled = (a + b) / 2
    return bool(abs(a - b) > max(SIGMAS * (pooled * (1 - pooled) * 2 / trials) ** 0.5, 1 / trials))


def untrained_cells() -> tuple[list[str], list[str]]:
    """Every spec's cells that need no training, computed afresh (5×50 each) and set against
    the row the committed table holds for them: their cached results hold only if today's code
    evaluates them to the same summary. Trained cells are checked through their cache keys
    (tests/test_runner.py); recomputing them means retraining.

    A table made on this processor class is compared bit for bit; one made on another class
    (its ``machine``) within tolerance (:func:`within_tolerance`). Returns the differences and
    what could not be checked, with why."""
    diffs: list[str] = []
    unchecked: list[str] = []
    here = provenance.machine()
    with tempfile.TemporaryDirectory() as tmp:
        for name, build in SPECS.items():
            spec = build(False)
            path = REPOSITORY / "results" / name / f"{name}.json"
            if not path.is_file():
                print(f"cell {name}: no committed table to compare with")
                continue
            committed = json.loads(path.read_text())
            made_on = committed.get("machine")
            rows = {r["label"]: r for r in committed["rows"]}
            for cell in spec.cells:
                if cell.train is not None or cell.label not in rows:
                    continue  # trained, or a row added after the table was committed
                where = f"cell {name} / {cell.label:<36}"
                needs = [p for p in cell.policy.split("+") if p.startswith(CELL_REF)]
                if needs:
                    why = f"its policy runs the trained model of {', '.join(needs)}"
                    print(f"{where} not checked: {why} (recomputing it means retraining)")
                    unchecked.append(f"cell {name} / {cell.label}: {why}")
                    continue
                try:
                    result = {**run_cell(cell, Path(tmp), progress=False), "label": cell.label}
                except ValueError as why:
                    print(f"{where} not checked: {why}")
                    unchecked.append(f"cell {name} / {cell.label}: {why}")
                    continue
                (now,) = _rows(spec, [{**result, "trained": False}])
                then = rows[cell.label]
                if made_on == here:
                    bad = [k for k in ROW_KEYS if now[k] != then[k]]
                    print(
                        f"{where} {'same as committed' if not bad else 'DIFFERENT: ' + ', '.join(bad)}"
                    )
                    diffs += [f"cell {name} {cell.label}: {k}" for k in bad]
                    continue
                other = f"made on {made_on}" if made_on else "made on an unrecorded processor class"
                outside = within_tolerance(now, then, cell.trials * cell.groups)
                same = all(now[k] == then[k] for k in ROW_KEYS)
                verdict = (
                    "the same to the bit"
                    if same
                    else "within tolerance"
                    if not outside
                    else "OUTSIDE TOLERANCE: " + "; ".join(outside)
                )
                print(f"{where} {other}, not comparable bit for bit: {verdict}")
                if not same and not outside:
                    print("    " + ", ".join(f"{k} {then[k]} -> {now[k]}" for k in ROW_KEYS))
                diffs += [f"cell {name} {cell.label} (across classes): {o}" for o in outside]
    return diffs, unchecked


__all__ = [
    "RELATIVE_TOLERANCE",
    "ROW_KEYS",
    "SIGMAS",
    "rates_apart",
    "untrained_cells",
    "within_tolerance",
]
