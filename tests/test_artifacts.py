"""Files that must be whole or absent: atomic writes that name the file they could not write,
an evaluation's results before its figures and video, and the exported ONNX folder (all of
its graphs and the manifest naming them, or the folder as it was)."""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from peg_in_hole import io as io_module
from peg_in_hole.deploy import artifacts
from peg_in_hole.deploy.artifacts import (
    ensure_onnx,
    export_assembly,
    load_assembly,
    verified_folder,
)
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy
from peg_in_hole.envs.registry import task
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


@pytest.fixture(scope="module")
def custom_export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder exported from another search model file (a copy of the small search)."""
    root = tmp_path_factory.mktemp("custom")
    small = task("search").shipped_model("small")
    shutil.copytree(small.parent, root / "mine")
    export_assembly(root / "onnx", {"search": str(root / "mine" / small.name)})
    return root / "onnx"


def _copy(folder: Path, to: Path) -> tuple[Path, dict[str, bytes]]:
    shutil.copytree(folder, to)
    return to, {p.name: p.read_bytes() for p in to.iterdir()}


def test_an_export_is_all_or_nothing_and_a_mixed_folder_is_refused_at_load(
    custom_export: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, before = _copy(custom_export, tmp_path / "onnx")

    def full(path: Any, weights: Any = None) -> Path:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(artifacts, "export_segmenter", full)  # after both stages' graphs
    with pytest.raises(OSError, match="No space"):
        export_assembly(out)  # the shipped search over the custom one
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # as it was, no temporary
    monkeypatch.undo()

    # the renames cut short before the manifest's: new graphs under the old manifest
    real = os.replace

    def cut(src: Any, dst: Any) -> None:
        if Path(dst).name == "manifest.json":
            raise OSError(errno.EIO, "Input/output error")
        real(src, dst)

    monkeypatch.setattr(io_module.os, "replace", cut)
    with pytest.raises(OSError):
        export_assembly(out)
    monkeypatch.undo()
    assert (out / "manifest.json").read_bytes() == before["manifest.json"]
    assert (out / "search.onnx").read_bytes() != before["search.onnx"]  # the shipped search's
    with pytest.raises(ValueError, match=r"search\.onnx is not the graph its manifest names"):
        load_assembly(out)
    # ensure_onnx exports it again from the model files the manifest names
    ensure_onnx(out)
    manifest = verified_folder(out)
    assert (
        json.loads(before["manifest.json"])["stages"]["search"]["source"]
        == (manifest["stages"]["search"]["source"])
    )
    assert manifest["segmenter"]["onnx_sha256"]  # every graph's sha256 recorded


def test_a_cut_graph_or_a_manifest_of_another_shape_is_one_line(
    custom_export: Path, tmp_path: Path
) -> None:
    out, before = _copy(custom_export, tmp_path / "onnx")
    graph = out / "search.onnx"
    graph.write_bytes(before["search.onnx"][:5000])
    with pytest.raises(
        ValueError, match=rf"{re.escape(str(graph))} is not the graph its manifest names"
    ):
        load_assembly(out)
    with pytest.raises(ValueError, match=rf"{re.escape(str(graph))} is not a readable ONNX graph"):
        OnnxPolicy(graph)
    manifest = out / "manifest.json"
    for text, what in (("[1, 2]", "list"), ('{"stages": []}', "dict"), ("{", "not valid JSON")):
        manifest.write_text(text)
        for call in (load_assembly, ensure_onnx):
            with pytest.raises(ValueError, match=rf"{re.escape(str(manifest))} .*{what}") as caught:
                call(out)
            assert "\n" not in str(caught.value)
    assert graph.read_bytes() == before["search.onnx"][:5000]  # nothing replaced on the way


def test_a_custom_graph_whose_model_file_is_gone_is_kept_or_refused(
    custom_export: Path, tmp_path: Path
) -> None:
    out, before = _copy(custom_export, tmp_path / "onnx")
    manifest = json.loads(before["manifest.json"])
    manifest["stages"]["search"]["source"] = str(tmp_path / "gone" / "model.zip")
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert ensure_onnx(out) == out
    assert (out / "search.onnx").read_bytes() == before["search.onnx"]  # kept, not re-exported
    high = (30.0, 10.0, 5.0, 5.0, 5.0, 5.0, 50.0, 50.0, 80.0, 2.0, 2.0, 2.0)  # y's bound: 15 → 10
    ensure_onnx(out, (("search.task.obs_high", high),))  # new maps: exported again, search kept
    again = verified_folder(out)
    assert again["features"] != manifest["features"]
    assert again["stages"]["search"] == manifest["stages"]["search"]
    assert (out / "search.onnx").read_bytes() == before["search.onnx"]
    (out / "search.onnx").write_bytes(before["search.onnx"][:5000])
    with pytest.raises(ValueError, match=r"which is gone, and cannot be kept.*--search MODEL\.zip"):
        ensure_onnx(out)
    assert (out / "search.onnx").read_bytes() == before["search.onnx"][:5000]  # not the shipped


def test_a_model_of_the_other_stage_is_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole import cli

    search = str(task("search").bundled_model)
    insertion = str(task("assembly-insertion").bundled_model)
    out = tmp_path / "onnx"
    with pytest.raises(ValueError, match=r"--search .* is not a search model: its observation"):
        export_assembly(out, {"search": insertion})
    code = cli.main(["export", "onnx", "--insertion", search, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith(f"error: --insertion {search} is not an insertion model")
    assert not out.exists()  # refused before anything was written


def test_a_folder_follows_what_the_system_ships_and_keeps_a_chosen_file(tmp_path: Path) -> None:
    from peg_in_hole.deploy.artifacts import ensure_onnx, read_manifest, stage_model

    other = task("assembly-insertion").bundled_model  # an insertion model robust does not ship
    assert stage_model("insertion").resolve() != other.resolve()
    chosen = tmp_path / "chosen"
    export_assembly(chosen, {"insertion": str(other)})
    ensure_onnx(chosen)
    stages = read_manifest(chosen)["stages"]
    assert stages["insertion"]["chosen"] and Path(stages["insertion"]["source"]) == other
    assert not stages["search"]["chosen"]
    # the same folder as an export of another system's default: made again from today's
    manifest = json.loads((chosen / "manifest.json").read_text())
    manifest["stages"]["insertion"]["chosen"] = False
    (chosen / "manifest.json").write_text(json.dumps(manifest))
    ensure_onnx(chosen)
    insertion = read_manifest(chosen)["stages"]["insertion"]
    assert Path(insertion["source"]).resolve() == stage_model("insertion").resolve()
    assert not insertion["chosen"]
