"""MuJoCo's warnings as Python log records, not a ``MUJOCO_LOG.TXT`` in the working folder.

Without a handler MuJoCo appends every warning (an unstable simulation, too many contacts) to
``MUJOCO_LOG.TXT`` in whatever folder the process runs from, and prints it. Importing
:mod:`peg_in_hole` installs :func:`route_mujoco_warnings` once per process (the subprocess
envs of a training import it too), so the warnings go to the ``peg_in_hole.mujoco`` logger:
each distinct warning at ``WARNING`` its first :data:`REPEATS` times, then at ``DEBUG``.
"""

from __future__ import annotations

import logging
import re
from collections import Counter

import mujoco

LOGGER = logging.getLogger("peg_in_hole.mujoco")
"""Where MuJoCo's warnings go."""
REPEATS = 3
"""How many times one warning (its text without the simulated time) is logged at WARNING."""

_seen: Counter[str] = Counter()
_TIME = re.compile(r"\s*Time = [-+0-9.eE]+\.?\s*$")


def _warn(message: str) -> None:
    text = str(message).strip()
    kind = _TIME.sub("", text)
    _seen[kind] += 1
    if _seen[kind] <= REPEATS:
        more = " (further ones at DEBUG level)" if _seen[kind] == REPEATS else ""
        LOGGER.warning("MuJoCo: %s%s", text, more)
    else:
        LOGGER.debug("MuJoCo: %s", text)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to :data:`LOGGER` instead of ``MUJOCO_LOG.TXT`` (idempotent)."""
    if mujoco.get_mju_user_warning() is not _warn:
        mujoco.set_mju_user_warning(_warn)


__all__ = ["LOGGER", "REPEATS", "route_mujoco_warnings"]
