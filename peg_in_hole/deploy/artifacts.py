"""The exported folder the deployment runs: kept current with the model files it was exported
from (:func:`ensure_onnx`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from peg_in_hole.deploy.onnxpolicy import (
    GRAPH_FORMAT,
    STAGE_TASKS,
    deployed_config,
    export_assembly,
)
from peg_in_hole.envs.features import maps_to_dict
from peg_in_hole.vision.unet import SHIPPED


def ensure_onnx(folder: str | Path, changes: tuple[tuple[str, Any], ...] = ()) -> Path:
    """``folder`` with both stages' ONNX graphs and the feature maps of the deployed env with
    ``changes``. A folder exported from other model files (``export onnx --search M``) keeps
    them, and its int8 stages stay int8; it is exported again, from the same files (the
    shipped ones where it names none), when a graph is missing, a source file has changed
    since, the maps differ or it was written in another :data:`~peg_in_hole.deploy.
    onnxpolicy.GRAPH_FORMAT`."""
    folder = Path(folder)
    config = deployed_config(changes)
    maps = maps_to_dict(config.feature_maps())
    manifest = folder / "manifest.json"
    sources: dict[str, str] = {}
    int8: tuple[str, ...] = ()
    if manifest.is_file():
        written = json.loads(manifest.read_text())
        stages = written.get("stages", {})
        sources = {
            stage: str(info["source"])
            for stage, info in stages.items()
            if stage in STAGE_TASKS and Path(str(info.get("source", ""))).is_file()
        }
        int8 = tuple(s for s, info in stages.items() if s in STAGE_TASKS and info.get("int8"))
        unet = written.get("segmenter", {})
        current = (folder / "unet.onnx").is_file() and unet.get("source_sha256") == _sha(SHIPPED)
        current = current and all(
            stage in stages and _stage_current(folder / f"{stage}.onnx", stages[stage])
            for stage in STAGE_TASKS
        )
        if current and written.get("features") == maps and written.get("format") == GRAPH_FORMAT:
            return folder
    export_assembly(folder, sources, config=config, int8=int8)
    return folder


def _stage_current(graph: Path, info: dict[str, Any]) -> bool:
    """Whether a stage's exported ``graph`` still stands for its manifest entry ``info``: its
    source file unchanged, or gone (the graph is then all there is of it)."""
    source = Path(str(info.get("source", "")))
    if not graph.is_file() or not info.get("source"):
        return False
    return not source.is_file() or info.get("source_sha256") == _sha(source)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


__all__ = ["ensure_onnx"]
