"""What a results file records about where it came from: git revision, package versions, and
the class of processor (same-seed results differ in their last bits between classes)."""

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


VECTOR_EXTENSIONS = ("avx512f", "avx2", "avx", "sse4_2")
"""x86 vector extensions, widest first, that :func:`machine` names the widest of."""


def machine() -> str:
    """The class of processor a result's last bits depend on: architecture, vendor and widest
    vector extension, e.g. ``x86_64-GenuineIntel-avx512f``. MuJoCo and PyTorch take AVX-512
    code paths where the processor has them, and same-seed results then differ from an AVX2
    machine's in the last bits (google-deepmind/mujoco#2659), which a contact-rich episode can
    grow into another outcome. Off Linux, the architecture and ``platform.processor()``."""
    arch = platform.machine() or "unknown"
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return "-".join(p for p in (arch, platform.processor().replace(" ", "_")) if p)
    fields: dict[str, str] = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    flags = set(fields.get("flags", fields.get("Features", "")).split())
    vendor = fields.get("vendor_id", fields.get("CPU implementer", "")).replace(" ", "_")
    widest = next((f for f in VECTOR_EXTENSIONS if f in flags), "")
    return "-".join(p for p in (arch, vendor, widest) if p)


def provenance() -> dict[str, object]:
    """The ``git``, ``versions`` and ``machine`` entries of a results file."""
    return {"git": git_revision(), "versions": package_versions(), "machine": machine()}
