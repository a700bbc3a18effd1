"""The experiment runner: one spec per paper result, cells cached by the hash of their config.

A cell is one (training, evaluation) pair: train a policy with ``TrainConfig`` (or use a
non-learning policy), then run the 5×50 protocol on it. Its folder is named by the hash of its
whole config, so a finished cell is never recomputed, a changed config is a new cell, and a
killed run picks up where it stopped: finished cells are read back, an unfinished training
resumes from its last checkpoint.

    runs/reproduce/cells/<hash>/{cell.json, train/, eval/, result.json}
    runs/reproduce/<spec>/<spec>.md, <spec>.json, figures

The cells folder is shared by every spec, so a cell two specs have in common (PPO with the
fuzzy reward is in Table 4 and in Fig. 15) is trained once. Several ``reproduce`` processes may
run at once on the same cells folder: a cell being computed holds a lock file naming its
process, the others pass over it and come back for its result when they have nothing else to do.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from peg_in_hole.agents.curves import load_monitor
from peg_in_hole.agents.training import train
from peg_in_hole.config import as_dict
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.archive import MARK, restore, restored, store
from peg_in_hole.experiments.backends import check_backend, compute_on_ray, restore_recorded
from peg_in_hole.experiments.cells import (
    Cell,
    Spec,
    format_made_by,
    format_settings,
    resolve,
    resolve_train,
    row_settings,
)
from peg_in_hole.experiments.comparison import normalized_curves, write_comparison
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.experiments.records import read_record
from peg_in_hole.experiments.statistics import (
    REPS,
    SEED,
    Interval,
    improvement_probabilities,
    iqm_intervals,
    plot_performance_profiles,
)
from peg_in_hole.experiments.table6 import assembly_lines, format_table6
from peg_in_hole.io import write_json, write_text
from peg_in_hole.locks import LockBusyError, acquire
from peg_in_hole.provenance import provenance


class CellBusyError(LockBusyError):
    """Another live process is computing this cell."""


def _lock(folder: Path) -> Path:
    """Take the cell's lock file, or raise CellBusyError naming the live process that holds it
    (:mod:`peg_in_hole.locks`: a lock left by a dead process, or by a process id now reused by
    another process, is taken over)."""
    lock = folder / "lock"
    try:
        acquire(lock, f"cell {folder.name}")
    except LockBusyError as why:
        raise CellBusyError(str(why)) from None
    return lock


def run_cell(
    cell: Cell, root: Path, progress: bool = True, archive: Path | None = None
) -> dict[str, Any]:
    """The cell's evaluation summary, computed once and cached under ``root/cells/<key>``.

    With ``archive`` (:mod:`peg_in_hole.experiments.archive`), a cell the cache lacks is first
    restored from there, and a finished cell is stored there. Raises CellBusyError when
    another live process is computing the same cell.
    """
    folder = root / "cells" / cell.key
    done = folder / "result.json"
    if not done.is_file():
        lock = _lock(folder)
        try:
            if archive is not None:
                restore(cell.key, archive, root / "cells")
            if not done.is_file():  # not finished by another process between check and lock
                _compute(cell, folder, progress)
        finally:
            lock.unlink(missing_ok=True)
    if archive is not None:
        store(folder, archive)
    return read_record(done, cell.key)


def _compute(cell: Cell, folder: Path, progress: bool) -> None:
    done = folder / "result.json"
    (folder / MARK).unlink(missing_ok=True)  # an interrupted restore: trained here after all
    write_json(folder / "cell.json", {"label": cell.label, "cell": as_dict(cell)})
    spec = task(cell.task_name)
    algo = "ppo"
    root = folder.parent.parent
    policy = resolve(cell.policy, root)
    if cell.train is not None:
        algo = cell.train.algo
        run = folder / "train"
        resume = (run / "last" / "model.zip").is_file()
        if not resume and run.exists():
            shutil.rmtree(run)  # killed before its first checkpoint: nothing to resume from
        train(
            resolve_train(cell.train, root),
            run,
            resume=resume,
            progress=progress,
            command=f"reproduce cell {cell.key}",
        )
        policy = str(run / "best" / "model.zip")
    summary = evaluate(
        EvalConfig(
            task=spec.name,
            policy=policy,
            algo=algo,
            groups=cell.groups,
            trials=cell.trials,
            seed=cell.seed,
            env=cell.evaluated_env(root),  # outcomes, not the training reward
            time_feature=cell.train is not None and cell.train.time_feature,
        ),
        out=folder / "eval",
        progress=progress,
    )
    write_json(done, {"label": cell.label, "key": cell.key, "summary": summary})


def _rows(spec: Spec, results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows: dict[str, list[dict[str, Any]]] = {}
    learned: dict[str, list[float | None]] = {}
    tasks: dict[str, str] = {}
    for r in results:
        rows.setdefault(r["label"], []).append(r["summary"])
        tasks[r["label"]] = r.get("task", "")
        if r.get("trained"):
            learned.setdefault(r["label"], []).append(r.get("steps_to_90"))
    out = []
    for label, runs in rows.items():
        success = [s["success_rate"] for s in runs]
        steps = [s["steps"]["median"] for s in runs if s["steps"]["median"] is not None]
        times = [s["time_s"]["mean"] for s in runs if s["time_s"]["mean"] is not None]
        peaks = [p for s in runs if (p := s["max_force_n"]["p95"]) is not None]  # none: diverged
        ours = sum(success) / len(success)
        paper = spec.paper.get(label)
        out.append(
            {
                "label": label,
                "task": tasks[label],
                "seeds": len(runs),
                "success_per_seed": success,
                "success": ours,
                "median_steps": sum(steps) / len(steps) if steps else None,
                "mean_time_s": sum(times) / len(times) if times else None,
                "p95_peak_force_n": max(peaks) if peaks else None,
                "paper_success": paper,
                "difference": None if paper is None else ours - paper,
                "steps_to_90_per_seed": learned.get(label, []),
            }
        )
    return out


NO_RECORD = "no record"
"""What a trained cell reports as its steps to 90% when its episode monitor is gone (a
missing record is not a run that never learned)."""


def steps_to_success(monitor: Path, level: float = 0.9, window: int = 100) -> float | str | None:
    """Training environment steps until the success rate of the last ``window`` training
    episodes first reached ``level`` (from the run's episode monitor); None if it never did,
    :data:`NO_RECORD` if the monitor holds no file."""
    if not any(monitor.glob("*.monitor.csv")):
        return NO_RECORD
    episodes = load_monitor(monitor)
    if len(episodes) < window:
        return None
    done = np.cumsum([e["l"] for e in episodes])
    success = np.array([e.get("is_success", 0.0) for e in episodes], dtype=float)
    rolling = np.convolve(success, np.ones(window) / window, mode="valid")
    hit = np.flatnonzero(rolling >= level)
    return float(done[hit[0] + window - 1]) if hit.size else None


def interval_rows(spec: Spec, rows: list[dict[str, Any]], reps: int = REPS) -> list[dict[str, Any]]:
    """The interval estimates of every row with two seeds or more (rliable,
    :mod:`peg_in_hole.experiments.statistics`): the IQM of its seeds' success with its 95%
    stratified bootstrap interval and, for a row of the same task as the spec's reference row,
    the probability that a seed of the reference scores above a seed of this row."""
    seeded = {r["label"]: r["success_per_seed"] for r in rows if r["seeds"] >= 2}
    if not seeded:
        return []
    iqms = iqm_intervals(seeded, reps=reps)
    # the reference beside the rows of its own task (a skill alone is not an assembly)
    task_of = {r["label"]: r.get("task", "") for r in rows}
    same = {k: v for k, v in seeded.items() if task_of[k] == task_of.get(spec.reference)}
    better = (
        improvement_probabilities(same, spec.reference, reps=reps) if spec.reference in same else {}
    )
    return [
        {
            "label": label,
            "seeds": len(scores),
            "iqm": iqms[label].as_dict(),
            f"p_{spec.reference}_better": better[label].as_dict() if label in better else None,
        }
        for label, scores in seeded.items()
    ]


def format_intervals(spec: Spec, intervals: list[dict[str, Any]], reps: int = REPS) -> str:
    """The interval estimates as a Markdown table ('' with none)."""
    if not intervals:
        return ""
    ref = spec.reference
    lines = [
        f"Over seeds (rliable: {reps:,} stratified bootstrap resamples, seed {SEED}, 95% "
        "intervals):",
        "",
        f"| row | seeds | IQM of success [95% CI] | P({ref} seed > row seed) [95% CI] |",
        "|---|---|---|---|",
    ]
    for r in intervals:
        iqm = Interval(**r["iqm"]).percent()
        p = r[f"p_{ref}_better"]
        better = "–" if p is None else Interval(**p).fraction()
        lines.append(f"| {r['label']} | {r['seeds']} | {iqm} | {better} |")
    return "\n".join(lines) + "\n"


def _reach(value: float | str | None) -> str:
    if value is None:
        return "never"
    return value if isinstance(value, str) else f"{value / 1000:.0f}k"


def format_rows(spec: Spec, rows: list[dict[str, Any]], quick: bool) -> str:
    """The spec's Markdown table: ours beside the paper's, with the difference."""
    head = f"## {spec.title}\n\n"
    if quick:
        head += (
            "**Quick run: budgets shrunk to fit about 15 minutes; not the paper's protocol.**\n\n"
        )
    lines = [
        "| row | seeds | success (each seed) | success | paper | difference | median steps | time s "
        "| p95 peak F N | training steps to 90% success (each seed) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        each = ", ".join(f"{100 * s:.1f}%" for s in r["success_per_seed"])
        paper = "–" if r["paper_success"] is None else f"{100 * r['paper_success']:.1f}%"
        diff = "–" if r["difference"] is None else f"{100 * r['difference']:+.1f} pt"
        steps = "–" if r["median_steps"] is None else f"{r['median_steps']:g}"
        time_s = "–" if r["mean_time_s"] is None else f"{r['mean_time_s']:.3f}"
        reach = r.get("steps_to_90_per_seed") or []
        learn = ", ".join(_reach(v) for v in reach) or "–"
        force = "–" if r["p95_peak_force_n"] is None else f"{r['p95_peak_force_n']:.2f}"
        lines.append(
            f"| {r['label']} | {r['seeds']} | {each} | {100 * r['success']:.1f}% | {paper} | {diff} "
            f"| {steps} | {time_s} | {force} | {learn} |"
        )
    return head + "\n".join(lines) + "\n"


def reproduce(
    spec: Spec,
    out: Path,
    quick: bool = False,
    progress: bool = True,
    on_cell: Callable[[int, int], None] | None = None,
    cells_root: Path | None = None,
    poll_s: float = 30.0,
    max_wait_s: float = 6 * 3600.0,
    backend: str = "local",
    address: str | None = None,
    archive: Path | None = None,
) -> dict[str, Any]:
    """Run every cell of ``spec`` (cached), write ``<name>.md``, ``<name>.json`` and figures.

    Cells live under ``cells_root/cells`` (default ``out/cells``). A cell another process is
    computing is passed over and its result awaited (polling every ``poll_s``) at the end, for
    at most ``max_wait_s`` with nothing else to do; then CellBusyError names the holder.

    ``backend`` ``ray`` computes the uncached cells first as Ray tasks
    (:mod:`peg_in_hole.experiments.backends`; ``address``: a running cluster, None: a local
    one), into the same cache; the table is then made from the cache as with ``local``.

    ``archive``: the committed record of finished cells (:mod:`~peg_in_hole.experiments.archive`)
    that cells are restored from before any is computed, and stored to once finished.
    """
    check_backend(backend, address)
    made = provenance()  # the checkout as the run began, before it writes into results/
    root = out if cells_root is None else cells_root
    if archive is not None and backend == "ray":  # the Ray tasks see only the cache
        restore_recorded(spec.cells, root, archive, run_cell)
    if backend == "ray":
        compute_on_ray(spec.cells, root, run_cell, address=address)
    results: dict[int, dict[str, Any]] = {}
    bar = tqdm(
        total=len(spec.cells), desc=f"reproduce {spec.name}", unit="cell", disable=not progress
    )
    pending = list(range(len(spec.cells)))
    waited = 0.0
    while pending:
        busy: list[int] = []
        last_busy = ""
        for k in pending:
            try:
                # A cached cell may come from another spec: this spec's label names its row.
                cell = spec.cells[k]
                trained = cell.train is not None
                monitor = root / "cells" / cell.key / "train" / "monitor"
                results[k] = {
                    **run_cell(cell, root, progress=progress, archive=archive),
                    "label": cell.label,
                    "task": cell.task_name,
                    "trained": trained,
                    "steps_to_90": steps_to_success(monitor) if trained else None,
                }
            except CellBusyError as why:
                busy.append(k)
                last_busy = str(why)
                bar.write(f"{why}; coming back to it")
                continue
            bar.update()
            if on_cell is not None:
                on_cell(len(results), len(spec.cells))
        if busy and busy == pending:
            if waited >= max_wait_s:
                bar.close()
                raise CellBusyError(
                    f"gave up after waiting {waited:.0f} s for cells held by other processes: "
                    f"{last_busy}"
                )
            time.sleep(poll_s)
            waited += poll_s
        pending = busy
    bar.close()
    ordered = [results[k] for k in range(len(spec.cells))]
    rows = _rows(spec, ordered)
    table = format_rows(spec, rows, quick)
    intervals = interval_rows(spec, rows)
    if intervals:
        table += "\n" + format_intervals(spec, intervals)
        profiles = plot_performance_profiles(
            {r["label"]: r["success_per_seed"] for r in rows if r["seeds"] >= 2},
            out / f"{spec.name}_profiles.png",
            f"{spec.name}: performance profiles over seeds",
        )
        table += f"\n![{profiles.stem}]({profiles.name})\n"
    assembly = [(r["label"], r["summary"]) for r in ordered if "table6" in r["summary"]]
    if assembly:
        paper = spec.stage_paper
        table += "\n" + format_table6(assembly, paper) + "\n\n"
        table += "\n".join(
            line for label, s in assembly for line in assembly_lines(label, s, paper)
        )
        table += "\n"
    if spec.name.startswith("fig15"):
        figure = normalized_curves(spec, root, out)
        table += f"\n![Fig. 15]({figure.name})\n"
    if settings := format_settings(spec):
        table += "\n" + settings
    if spec.figure is not None:
        figure = spec.figure(spec, rows, out)
        table += f"\n![{figure.stem}]({figure.name})\n"
    if spec.notes is not None:
        table += "\n" + spec.notes(spec, root)
    curves = tuple(dict.fromkeys(c.label for c in spec.cells if c.train is not None))
    for figure in write_comparison(spec, root, out, curves):
        table += f"\n![{figure.stem}]({figure.name})\n"
    write_text(out / f"{spec.name}.md", table + format_made_by(spec.name, quick, out, made))
    report = {
        "spec": spec.name,
        "quick": quick,
        "rows": rows,
        "intervals": intervals,
        "settings": row_settings(spec),
        "cells": [
            {"label": c.label, "key": c.key, "restored": restored(root / "cells" / c.key)}
            for c in spec.cells
        ],
        **made,
    }
    write_json(out / f"{spec.name}.json", report)
    return report
