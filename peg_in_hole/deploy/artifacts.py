"""The exported folder the deployment runs: kept current with the model files it was exported
from (:func:`ensure_onnx`)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from peg_in_hole.deploy.onnxpolicy import (
    GRAPH_FORMAT,
    MANIFEST,
    STAGE_TASKS,
    deployed_config,
    export_assembly,
    export_command_line,
    graph_problem,
    read_manifest,
)
from peg_in_hole.envs.features import maps_to_dict
from peg_in_hole.envs.registry import task
from peg_in_hole.vision.unet import SHIPPED


def ensure_onnx(folder: str | Path, changes: tuple[tuple[str, Any], ...] = ()) -> Path:
    """``folder`` with both stages' ONNX graphs and the feature maps of the deployed env with
    ``changes``. A folder exported from other model files (``export onnx --search M``) keeps
    them, and its int8 stages stay int8; it is exported again, from the same files (the
    shipped ones where it names none), when a graph is missing or is not the one its manifest
    names (sha256), a source file has changed since, the maps differ or it was written in
    another :data:`~peg_in_hole.deploy.onnxpolicy.GRAPH_FORMAT`.

    A stage whose model file is gone keeps its graph, intact, as it is: it is never replaced
    by the shipped model. Where that graph cannot be kept (missing, cut short, or of another
    graph format), a ``ValueError`` says so, as it does for a manifest that cannot be read."""
    folder = Path(folder)
    config = deployed_config(changes)
    if not (folder / MANIFEST).is_file():  # a new folder, or one whose export never finished
        export_assembly(folder, config=config)
        return folder
    written = read_manifest(folder)
    current = written.get("format") == GRAPH_FORMAT
    current = current and written.get("features") == maps_to_dict(config.feature_maps())
    unet = written.get("segmenter", {})
    current = current and unet.get("source_sha256") == _sha(SHIPPED)
    current = current and graph_problem(folder / "unet.onnx", unet) is None
    sources: dict[str, str] = {}
    kept: dict[str, dict[str, Any]] = {}
    int8: list[str] = []
    for stage, task_name in STAGE_TASKS.items():
        info = written["stages"].get(stage)
        if info is None:  # a manifest without the stage: its shipped policy
            current = False
            continue
        if info.get("int8"):
            int8.append(stage)
        graph = folder / f"{stage}.onnx"
        problem = graph_problem(graph, info)
        source = Path(str(info.get("source", "")))
        shipped = task(task_name).bundled_model
        if not source.is_file() and info.get("source_sha256") == _sha(shipped):
            source = shipped  # the shipped model, since moved (another checkout)
        if source.is_file():
            sources[stage] = str(source)
            current = current and problem is None and info.get("source_sha256") == _sha(source)
        elif problem is None and written.get("format") == GRAPH_FORMAT:
            kept[stage] = info  # the graph is all there is of its model
        else:
            why = problem or f"was written in graph format {written.get('format')}"
            raise ValueError(
                f"{graph} was exported from {info.get('source')}, which is gone, and cannot be "
                f"kept: it {why}. Export it from its model file: "
                f"`{export_command_line(folder, written, {stage: 'MODEL.zip'})}`"
            )
    if not current:
        export_assembly(folder, sources, config=config, int8=tuple(int8), kept=kept)
    return folder


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


__all__ = ["ensure_onnx"]
