"""Files that must be whole or absent: atomic writes that name the file they could not write,
an evaluation's results before its figures and video, and the exported ONNX folder (all of
its graphs and the manifest naming them, or the folder as it was)."""

from __future__ import annotations

import errno
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from peg_in_hole.experiments import video as video_module
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.experiments.trials import load_trials
from peg_in_hole.io import atomic_write, write_json


@pytest.mark.parametrize("code", [errno.EFBIG, errno.ENOSPC])
def test_a_failed_atomic_write_names_its_file_and_leaves_the_old_one(
    tmp_path: Path, code: int
) -> None:
    target = tmp_path / "summary.json"
    write_json(target, {"kept": True})

    def full(handle: Any) -> None:
        handle.write("{")
        raise OSError(code, "File too large" if code == errno.EFBIG else "No space left")

    with pytest.raises(OSError) as caught:
        atomic_write(target, full)
    assert caught.value.errno == code and caught.value.filename == str(target)
    assert json.loads(target.read_text()) == {"kept": True}  # the old file, whole
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary left
    # an error about another file keeps that file's name
    other = tmp_path / "elsewhere.txt"
    with pytest.raises(FileNotFoundError) as read:
        atomic_write(target, lambda h: h.write(other.read_text()))
    assert read.value.filename == str(other)


def test_the_cli_prints_the_file_a_full_disk_stopped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole import cli

    def full(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.EFBIG, "File too large")

    monkeypatch.setattr(np, "savez_compressed", full)
    out = tmp_path / "eval"
    argv = ["evaluate", "insertion", "--policy", "zero", "--groups", "1", "--trials", "1"]
    code = cli.main([*argv, "--out", str(out)])
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar
    assert code != 0 and last == f"error: File too large: {out / 'trials.npz'}"


_ENCODER = video_module.imageio.get_writer


def _no_space_writer(path: str, **kwargs: Any) -> Any:
    """An encoder whose disk fills after its first frame."""

    class Writer:
        def __init__(self) -> None:
            self.handle = open(path, "wb")  # noqa: SIM115 - closed by close()

        def append_data(self, frame: np.ndarray) -> None:
            if self.handle.tell():
                raise OSError(errno.ENOSPC, "No space left on device")
            self.handle.write(frame.tobytes()[:1000])

        def close(self) -> None:
            self.handle.close()

    return Writer()


def _truncating_writer(path: str, **kwargs: Any) -> Any:
    """The real encoder, its file cut short as it closes without an error (ffmpeg's end on a
    full disk: imageio does not look at its exit status)."""
    writer = _ENCODER(path, **kwargs)

    class Writer:
        def append_data(self, frame: np.ndarray) -> None:
            writer.append_data(frame)

        def close(self) -> None:
            writer.close()
            data = Path(path).read_bytes()
            Path(path).write_bytes(data[: len(data) // 2])

    return Writer()


@pytest.mark.parametrize("writer", [_no_space_writer, _truncating_writer])
def test_a_video_the_disk_cannot_hold_loses_no_results_and_leaves_no_mp4(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, writer: Any
) -> None:
    monkeypatch.setattr(video_module.imageio, "get_writer", writer)
    cfg = EvalConfig(task="insertion", policy="scripted", groups=1, trials=2, seed=3)
    out, clip = tmp_path / "eval", tmp_path / "clip.mp4"
    with pytest.raises(OSError) as caught:
        evaluate(cfg, out=out, progress=False, video=clip, video_trials=(1,))
    assert caught.value.filename == str(clip)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_trials"] == 2 and len(load_trials(out / "trials.npz")) == 2
    assert all(Path(f).is_file() for f in summary["figures"])  # the figures, before the video
    assert not clip.exists() and list(tmp_path.glob(".clip*")) == []  # nothing under any name
