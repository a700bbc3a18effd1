"""The committed record of finished cells: what a table and its figures are made from, kept in
the repository so that a grid outlives the machine its cells were computed on.

A cell's folder under ``runs/reproduce/cells/<key>`` holds its models, checkpoints and replay
buffer (megabytes each) and a tick-level record of every evaluated trial (3–11 MB). None of
that is needed to remake a table: the archive keeps, per cell,

    results/cells/<key>/{cell.json, result.json, train/{config.json, result.json,
                         selection.jsonl, monitor/*.csv}, eval/{summary.json, trials.npz}}

with the trials' tick records thinned to one sample in :data:`TICK_STRIDE` (the figures draw
paths, not single ticks) in float32: about 100–250 KB a cell. ``reproduce`` stores every cell it
finishes or reads back, and restores a cell it lacks from the archive before training it, so
the next machine starts where the last one stopped. A restored cell holds no model: a cell that
names it (``cell:KEY``) cannot start from it, and :func:`restored` says so.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
from pathlib import Path

import numpy as np

from peg_in_hole.experiments.records import read_record
from peg_in_hole.io import atomic_path

ARCHIVE = Path("results") / "cells"
"""Where ``peg-in-hole reproduce`` keeps its finished cells (a full run's; never a quick one's),
inside the repository (:data:`REPOSITORY`), wherever the command runs from."""
REPOSITORY = Path(__file__).resolve().parents[2]
"""The checkout the package runs from (or, installed, the folder above the package)."""


def resolve_archive(given: str | Path | None, repository: Path | None = None) -> Path | None:
    """The record of finished cells that ``reproduce --archive GIVEN`` uses: ``None`` for
    ``none``; for no ``--archive``, the repository's :data:`ARCHIVE` (whatever the working
    folder; ``repository``: default :data:`REPOSITORY`); a folder named explicitly must exist. Otherwise one ``ValueError``: a run that
    silently found no record would spend hours training cells the record holds."""
    if given is not None and str(given) == "none":
        return None
    repository = REPOSITORY if repository is None else repository
    if given is None:
        default = repository / ARCHIVE
        if default.is_dir():
            return default
        raise ValueError(
            f"no record of finished cells at {default} (the package is not in its repository "
            "checkout): give --archive FOLDER, or --archive none to compute every cell here"
        )
    folder = Path(given)
    if not folder.is_dir():
        raise ValueError(
            f"--archive {given}: no such folder (from {Path.cwd()}); the repository's record is "
            f"{repository / ARCHIVE}; make the folder to start a new record, or give --archive "
            "none to compute every cell here"
        )
    return folder


TICK_STRIDE = 25
"""Tick records keep every this-many-th tick and each trial's last (25: one per insertion step)."""
KEPT = (
    "cell.json",
    "result.json",
    "train/config.json",
    "train/result.json",
    "train/selection.jsonl",
    "eval/summary.json",
)
"""The small files of a finished cell the archive copies as they are."""
MARK = "ARCHIVED"
"""File a restored cell's folder holds: it came from the archive, without its models."""


def thin_trials(source: Path, target: Path, stride: int = TICK_STRIDE) -> Path:
    """``source``'s trials.npz with every tick record thinned to each ``stride``-th tick and
    each trial's last, in float32; the per-trial outcomes are kept whole."""
    with np.load(source) as z:
        data = {k: z[k] for k in z.files}
    ticks = data["ticks"].astype(np.int64)
    bounds = np.concatenate([[0], np.cumsum(ticks)])
    keep = [
        np.unique(np.r_[np.arange(lo, hi, stride), hi - 1]) if hi > lo else np.empty(0, int)
        for lo, hi in itertools.pairwise(bounds)
    ]
    index = np.concatenate(keep).astype(np.int64) if keep else np.empty(0, np.int64)
    data["ticks"] = np.array([len(k) for k in keep], dtype=np.int64)
    for name in ("time", "position_mm", "wrench"):
        data[name] = data[name][index].astype(np.float32)
    with atomic_path(target) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **data)
    return target


def store(folder: Path, archive: Path) -> Path | None:
    """Archive the finished cell in ``folder`` as ``archive/<key>`` (once: an archived cell is
    left as it is); None if the cell is not finished or came from the archive itself."""
    target = archive / folder.name
    if target.is_dir() or not (folder / "result.json").is_file() or (folder / MARK).exists():
        return None
    archive.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=archive))
    try:
        for name in KEPT:
            if (folder / name).is_file():
                (staging / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(folder / name, staging / name)
        for monitor in sorted((folder / "train" / "monitor").glob("*.monitor.csv")):
            (staging / "train" / "monitor").mkdir(parents=True, exist_ok=True)
            shutil.copy2(monitor, staging / "train" / "monitor" / monitor.name)
        if (folder / "eval" / "trials.npz").is_file():
            thin_trials(folder / "eval" / "trials.npz", staging / "eval" / "trials.npz")
        staging.chmod(0o755)
        staging.rename(target)  # the whole record appears at once, or none of it
    finally:
        if staging.exists():
            shutil.rmtree(staging)
    return target


def restore(key: str, archive: Path, cells: Path) -> bool:
    """Copy ``archive/<key>`` into ``cells/<key>`` when that cell is not finished there; whether
    it was restored. Each file is copied whole (temporary file, then rename) and ``result.json``
    last, so an interrupted restore leaves an unfinished cell, never a half-read result; the
    copy is marked :data:`MARK` (no models). An archived record that does not hold up
    (:func:`~peg_in_hole.experiments.records.read_record`) is refused, naming its file. Call it
    holding the cell's lock."""
    source, target = archive / key, cells / key
    if not (source / "result.json").is_file() or (target / "result.json").is_file():
        return False
    read_record(source / "result.json", key)
    files = sorted(p for p in source.rglob("*") if p.is_file() and p.name != "result.json")
    files += [source / "train" / "result.json", source / "result.json"]
    target.mkdir(parents=True, exist_ok=True)
    (target / MARK).write_text(f"restored from {source}; its models were not kept\n")
    for path in files:
        if path.is_file():
            with atomic_path(target / path.relative_to(source)) as tmp:
                shutil.copyfile(path, tmp)
    return True


def restored(folder: Path) -> bool:
    """Whether the cell in ``folder`` came from the archive (and so holds no model)."""
    return (folder / MARK).exists()
