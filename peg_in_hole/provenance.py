"""What a results file records about where it came from: git revision, package versions."""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path

PACKAGES = ("peg_in_hole", "numpy", "mujoco", "gymnasium", "stable_baselines3", "torch")
"""Packages whose versions every results file records."""


def git_revision() -> str:
    """The checkout's commit, with ``-dirty`` when it has uncommitted changes; else "unknown"."""
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{rev}-dirty" if dirty else rev


def package_versions() -> dict[str, str]:
    """Python and the versions of :data:`PACKAGES` (``"missing"`` when not installed)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out


def provenance() -> dict[str, object]:
    """The ``git`` and ``versions`` entries of a results file."""
    return {"git": git_revision(), "versions": package_versions()}
