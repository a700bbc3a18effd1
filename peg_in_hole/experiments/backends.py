"""Where ``reproduce`` computes its cells: in this process (``local``, the default) or as Ray
tasks (``ray``), on this machine or on a Ray cluster.

Either way a cell is computed by :func:`~peg_in_hole.experiments.runner.run_cell` into the same
cache, ``<cells>/cells/<key>/``, under the same key, so the two backends share cells and a grid
started on one finishes on the other. On Ray each uncached cell is one task of one CPU, with
torch on one thread; a cell that trains on another cell's policy (``cell:KEY``, phased learning)
is submitted once that cell is done. On a multi-machine cluster every node must see the cells
folder at the same absolute path (a shared file system); ``docs/results.md`` says how to run it.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from peg_in_hole.config import as_dict
from peg_in_hole.experiments.cells import CELL_REF, Cell
from peg_in_hole.locks import LockBusyError

RunCell = Callable[..., Any]
"""``run_cell(cell, root, progress=False)``: computes one cell into ``root/cells/<key>`` (the
runner's; passed in, so that this module does not import the runner that uses it)."""

BACKENDS = ("local", "ray")
"""Valid values of ``reproduce --backend``."""

_REF = re.compile(re.escape(CELL_REF) + r"([0-9a-f]{16})")


def check_backend(backend: str, address: str | None) -> None:
    """One clear ``ValueError`` for an unknown backend, or an address without Ray."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {BACKENDS}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError("--address names a Ray cluster: it needs --backend ray")


def dependencies(cell: Cell) -> set[str]:
    """The keys of the cells whose trained policy ``cell`` uses (``cell:KEY`` in its policy or
    its training config)."""
    text = cell.policy + (repr(as_dict(cell.train)) if cell.train is not None else "")
    return set(_REF.findall(text))


def _done(root: Path, key: str) -> bool:
    return (root / "cells" / key / "result.json").is_file()


def _remote_cell(run: RunCell, cell: Cell, root: str) -> str:
    """One cell in a Ray worker: ``"done"``, or ``"busy"`` when another process holds it (the
    caller's local loop then waits for that process, as it does without Ray)."""
    torch.set_num_threads(1)
    try:
        run(cell, Path(root), progress=False)
    except LockBusyError:
        return "busy"
    return "done"


def restore_recorded(cells: Sequence[Cell], root: Path, archive: Path, run: RunCell) -> None:
    """Bring every cell of ``cells`` that the record ``archive``
    (:mod:`~peg_in_hole.experiments.archive`) holds into ``root/cells`` through ``run``, which
    restores under the cell's lock: Ray's tasks see only the cache, so they then get just the
    cells the record lacks. A cell another process holds is left to it."""
    for cell in cells:
        if (archive / cell.key / "result.json").is_file():
            with contextlib.suppress(LockBusyError):  # the holder finishes it
                run(cell, root, progress=False, archive=archive)


def compute_on_ray(
    cells: Sequence[Cell],
    root: Path,
    run: RunCell,
    address: str | None = None,
    num_cpus: int | None = None,
    on_cell: Any = None,
) -> list[str]:
    """Compute every uncached cell of ``cells`` as a Ray task (``run`` on it) into
    ``root/cells``.

    ``address``: a running cluster (``ray start --head`` prints it; ``auto`` finds the local
    one); None starts a local one bound to 127.0.0.1 with ``num_cpus`` CPUs (None: all). Returns
    the keys left to the caller: those another process was computing, and those that need
    them. A failed cell raises one error naming it.
    """
    try:
        import ray
    except ImportError:
        raise ValueError(
            "--backend ray needs Ray, an optional extra: pip install 'peg_in_hole[ray]'"
        ) from None

    root = Path(root).resolve()
    todo = {c.key: c for c in cells if not _done(root, c.key)}
    if not todo:
        return []
    labels = {key: cell.label for key, cell in todo.items()}
    for cell in todo.values():
        missing = {k for k in dependencies(cell) if k not in todo and not _done(root, k)}
        if missing:
            raise ValueError(
                f"cell {cell.label!r} needs cells {sorted(missing)}, which are neither cached "
                "nor part of this run"
            )
    started = not ray.is_initialized()
    if started:
        if address is None:
            ray.init(
                num_cpus=num_cpus,
                include_dashboard=False,
                log_to_driver=False,
                _node_ip_address="127.0.0.1",
            )
        else:
            ray.init(address=address, log_to_driver=False)
    busy: list[str] = []
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_remote_cell)
        running: dict[Any, str] = {}
        finished: set[str] = set()
        while todo or running:
            ready = [
                k
                for k, c in todo.items()
                if all(_done(root, d) or d in finished for d in dependencies(c))
            ]
            for key in ready:
                running[remote.remote(run, todo.pop(key), str(root))] = key
            if not running:  # what is left waits on cells another process holds
                busy += sorted(todo)
                break
            [ref], _ = ray.wait(list(running), num_returns=1)
            key = running.pop(ref)
            try:
                status = ray.get(ref)
            except ray.exceptions.RayTaskError as why:  # one line naming the cell, as the CLI shows
                cause = why.cause
                raise ValueError(
                    f"cell {key} ({labels[key]!r}) failed on Ray: {type(cause).__name__}: {cause}"
                ) from None
            if status == "busy":
                busy.append(key)
            else:
                finished.add(key)
            if on_cell is not None:
                on_cell(key)
    finally:
        if started:
            ray.shutdown()
    return busy


__all__ = ["BACKENDS", "check_backend", "compute_on_ray", "dependencies", "restore_recorded"]
