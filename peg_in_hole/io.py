"""Crash-safe file output: write to a temporary file beside the target, then rename over it."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``.

    An interrupted write leaves the old file (or none) in place, never a half-written one. An
    ``OSError`` of the write (a full disk, a file too large) names ``path``, not the temporary
    file or nothing, so its one line says which file was not written.
    """
    target = Path(path)
    tmp = ""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent
        )
        os.close(fd)
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes files private; results are meant to be read
        os.replace(tmp, target)
    except OSError as err:
        named = None if err.filename is None else str(err.filename)
        if named not in (None, tmp, str(target)):
            raise  # about another file (the folder, a file read): its own name is the one
        lines = str(err).splitlines()
        strerror = err.strerror or (lines[0] if lines else "the write failed")
        raise OSError(err.errno, strerror, str(target)) from err
    finally:
        if tmp and os.path.exists(tmp):
            os.unlink(tmp)


def read_json(path: str | os.PathLike[str], what: str = "file") -> Any:
    """A JSON file's content, or one ``ValueError`` naming the file and what is wrong."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ValueError(f"{what} {path} cannot be read ({err.strerror})") from None
    except ValueError as err:
        raise ValueError(f"{what} {path} is not valid JSON ({err})") from None


def check_writable(
    folder: str | os.PathLike[str] | None, file: str | os.PathLike[str] | None = None
) -> None:
    """Before long work: ``folder`` can be made and written in, and ``file`` can be created
    beside its parent; one ``ValueError`` naming the path otherwise (nothing computed is lost
    to an output that could never be written)."""
    targets = [] if folder is None else [Path(folder)]
    if file is not None:
        if Path(file).is_dir():
            raise ValueError(f"{file} is a folder; name a file to write the JSON to")
        targets.append(Path(file).parent)
    for target in targets:
        try:
            target.mkdir(parents=True, exist_ok=True)
            fd, probe = tempfile.mkstemp(prefix=".write-check.", dir=target)
            os.close(fd)
            os.unlink(probe)
        except OSError as err:
            raise ValueError(f"cannot write to {target} ({err.strerror})") from None


def atomic_write(path: str | os.PathLike[str], write: Callable[[IO[str]], object]) -> Path:
    """Write a text file atomically with ``write(handle)``; return the final path."""
    with atomic_path(path) as tmp, open(tmp, "w", encoding="utf-8") as handle:
        write(handle)
    return Path(path)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda h: h.write(text))


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    return write_text(path, json.dumps(data, indent=2) + "\n")


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG to ``path`` atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return Path(path)
