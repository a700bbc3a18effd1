"""What a results file records about where it came from."""

from __future__ import annotations

import platform
from pathlib import Path

import pytest

import peg_in_hole.provenance as prov


def test_the_machine_class_names_architecture_vendor_and_widest_vector_extension(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(
        "processor\t: 0\nvendor_id\t: GenuineIntel\nflags\t\t: fpu sse4_2 avx avx2 avx512f\n\n"
        "processor\t: 1\nvendor_id\t: GenuineIntel\nflags\t\t: fpu sse4_2 avx avx2 avx512f\n"
    )
    real = Path

    def fake(path: str) -> Path:
        return cpuinfo if path == "/proc/cpuinfo" else real(path)

    monkeypatch.setattr(prov, "Path", fake)
    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    assert prov.machine() == "x86_64-GenuineIntel-avx512f"
    cpuinfo.write_text("vendor_id\t: AuthenticAMD\nflags\t\t: fpu sse4_2 avx avx2\n")
    assert prov.machine() == "x86_64-AuthenticAMD-avx2"
    cpuinfo.unlink()  # no /proc: the architecture and what platform says of the processor
    monkeypatch.setattr(platform, "processor", lambda: "arm")
    assert prov.machine() == "x86_64-arm"


def test_every_results_file_records_the_machine_class() -> None:
    record = prov.provenance()
    assert set(record) == {"git", "versions", "machine"}
    assert str(record["machine"]).startswith(platform.machine())
