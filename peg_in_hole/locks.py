"""Lock files that prove their holder: one process at a time in a run folder or a cell.

A lock file names its holder: host, process id and the process's start time (from
``/proc/<pid>/stat`` where the system has it). A lock is held only while that process runs:
a lock whose process is gone, or whose process id now belongs to another process (a reused id:
its start time differs), is stale and taken over. A lock from another host is taken at face
value (its process cannot be checked from here).

Taking a lock, stale or not, happens under an exclusive ``fcntl.flock`` on a guard file beside
it (``.<lock name>.guard``, kept): the kernel releases that guard when its process ends, so a
crash never leaves it held, and of several processes taking over one stale lock at once exactly
one finds it stale and replaces it; the others then find the winner's live record.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class LockBusyError(RuntimeError):
    """Another live process holds the lock."""


def process_start(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux), or None where the
    system does not say (then only the process's existence is checked)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # The command name (field 2) may hold spaces and parentheses: split after its last ")".
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[19]  # field 22 of the whole line: starttime


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def holder(lock: Path) -> dict[str, object] | None:
    """Who holds ``lock``: its record if that process is alive (or on another host), None if
    the lock is stale, unreadable or absent."""
    try:
        text = lock.read_text()
    except OSError:
        return None
    try:
        record = json.loads(text)
        host, pid = str(record["host"]), int(record["pid"])
    except (ValueError, KeyError, TypeError):
        host, _, rest = text.partition(" ")  # the earlier "host pid" form
        if not rest.strip().isdigit():
            return None
        record, pid = {"host": host, "pid": int(rest)}, int(rest)
    if host != socket.gethostname():
        return dict(record)
    if not _alive(pid):
        return None
    start = process_start(pid)
    if start is not None and record.get("start") not in (None, start):
        return None  # the id was reused by another process
    return dict(record)


def guard_path(lock: Path) -> Path:
    """The guard file under whose ``flock`` ``lock`` is taken (kept beside it)."""
    return lock.with_name(f".{lock.name}.guard")


@contextmanager
def _guarded(lock: Path) -> Iterator[None]:
    """Hold the exclusive ``flock`` of ``lock``'s guard file for the block (blocking: the
    block is a few file operations; the kernel drops the guard of a process that dies)."""
    fd = os.open(guard_path(lock), os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the flock


def acquire(lock: Path, what: str) -> None:
    """Take ``lock`` or raise :class:`LockBusyError` naming ``what`` and the holder; a stale
    lock is taken over (by exactly one of several processes taking it at once)."""
    lock.parent.mkdir(parents=True, exist_ok=True)
    pid = os.getpid()
    me = {"host": socket.gethostname(), "pid": pid, "start": process_start(pid)}
    with _guarded(lock):
        if lock.exists() or lock.is_symlink():
            held = holder(lock)
            if held is not None:
                raise LockBusyError(
                    f"{what} is in use by process {held['pid']} on {held['host']} "
                    f"(lock file {lock})"
                )
            lock.unlink(missing_ok=True)  # stale: its process is gone
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:  # made meanwhile by a process that did not take the guard
            raise LockBusyError(f"{what}: its lock {lock} was taken meanwhile") from None
        with os.fdopen(fd, "w") as handle:
            json.dump(me, handle)


@contextmanager
def locked(lock: Path, what: str) -> Iterator[None]:
    """Hold ``lock`` for the block (:func:`acquire`); released when the block ends."""
    acquire(lock, what)
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


__all__ = ["LockBusyError", "acquire", "guard_path", "holder", "locked", "process_start"]
