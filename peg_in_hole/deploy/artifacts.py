"""The exported folder the deployment runs: both stages' ONNX graphs, the U-Net's and the
manifest that names their sources and sha256.

:func:`export_assembly` writes the folder, all or nothing; :func:`verified_folder` checks a
folder against its manifest before it is loaded (:func:`load_assembly`); :func:`ensure_onnx`
keeps it current with the model files it was exported from. :func:`deployed_config` is the
assembly's config as the deployment runs it, whose feature maps the manifest records.
"""

from __future__ import annotations

import hashlib
import json
from contextlib import ExitStack
from pathlib import Path
from typing import Any, cast

from peg_in_hole.agents.policies import ModelPolicy, StagedPolicy
from peg_in_hole.deploy.onnxpolicy import (
    GRAPH_FORMAT,
    OnnxPolicy,
    export_policy,
    export_segmenter,
    quantize_graph,
)
from peg_in_hole.envs.assembly import AssemblyEnvConfig
from peg_in_hole.envs.features import maps_to_dict
from peg_in_hole.envs.registry import shipped_policy, system_config, task
from peg_in_hole.io import atomic_path, read_json
from peg_in_hole.systems import DEFAULT_SYSTEM
from peg_in_hole.vision.unet import SHIPPED

STAGE_TASKS = {"search": "search", "insertion": "assembly-insertion"}
"""The task whose shipped policy each stage of the assembly runs (phased learning)."""


def deployed_config(
    changes: tuple[tuple[str, Any], ...] = (), system: str = DEFAULT_SYSTEM
) -> AssemblyEnvConfig:
    """The assembly's config as the deployment runs ``system`` (:mod:`peg_in_hole.systems`)
    with ``changes`` (the scenario, on the sim backend): exactly what ``evaluate assembly
    --system SYSTEM`` evaluates."""
    return cast(AssemblyEnvConfig, system_config("assembly", system, dict(changes)))


MANIFEST = "manifest.json"
"""The file of an exported folder that names its graphs, their sources and their sha256."""


def export_assembly(
    out: str | Path,
    sources: dict[str, str] | None = None,
    config: AssemblyEnvConfig | None = None,
    int8: tuple[str, ...] = (),
    kept: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Write ``search.onnx`` and ``insertion.onnx`` (what the system of ``config`` ships for each
    stage, or the model files in ``sources``), ``unet.onnx`` (the shipped segmenter) and
    ``manifest.json`` into ``out``; returns the manifest. The manifest also holds each stage's feature map (Eq. 25's
    bounds, from ``config``, default :func:`deployed_config`), with which the decision process
    builds the observations from the control process's measurements. The stages named in
    ``int8`` have their matrix products' weights stored as int8 (:func:`quantize_graph`); the
    manifest says which. The stages in ``kept`` (stage → its old manifest entry) keep the
    graph ``out`` holds, intact, as it is (:func:`ensure_onnx`:
    its source is gone).

    All or nothing: every model is loaded and checked against its stage's task first; every
    graph is written under a temporary name, and only when all are written are they renamed
    onto their names, the manifest last. The manifest records each graph's sha256, so a folder
    whose renames were cut short is told apart at load (:func:`verified_folder`)."""
    unknown = [s for s in int8 if s not in STAGE_TASKS]
    if unknown:
        raise ValueError(f"int8 stages must be among {list(STAGE_TASKS)}, got {unknown}")
    unknown = [s for s in (*(sources or {}), *(kept or {})) if s not in STAGE_TASKS]
    if unknown:
        raise ValueError(f"model stages must be among {list(STAGE_TASKS)}, got {unknown}")
    out = Path(out)
    kept = kept or {}
    for stage, info in kept.items():
        problem = graph_problem(out / f"{stage}.onnx", info)
        if problem:
            raise ValueError(f"{out / f'{stage}.onnx'} cannot be kept: it {problem}")
    config = config or deployed_config()
    policies = {
        stage: _stage_policy(stage, (sources or {}).get(stage), config)
        for stage in STAGE_TASKS
        if stage not in kept
    }
    maps = config.feature_maps()
    manifest: dict[str, Any] = {
        "format": GRAPH_FORMAT,
        "stages": {},
        "features": maps_to_dict(maps),
    }
    with ExitStack() as renames:  # each renamed when the stack closes, in reverse order
        written = renames.enter_context(atomic_path(out / MANIFEST))  # so: renamed last
        for stage in STAGE_TASKS:
            if stage in kept:
                manifest["stages"][stage] = dict(kept[stage])
                continue
            source, policy = policies[stage]
            graph = renames.enter_context(atomic_path(out / f"{stage}.onnx"))
            export_policy(policy, graph)
            if stage in int8:
                quantize_graph(graph)
            manifest["stages"][stage] = {
                "source": str(source),
                # a file given for the stage, not what the system ships for it
                "chosen": stage in (sources or {}),
                "source_sha256": _sha(source),
                "onnx": f"{stage}.onnx",
                "onnx_sha256": _sha(graph),
                "int8": stage in int8,
            }
        unet = renames.enter_context(atomic_path(out / "unet.onnx"))
        export_segmenter(unet)
        manifest["segmenter"] = {
            "source": str(SHIPPED),
            "source_sha256": _sha(SHIPPED),
            "onnx": "unet.onnx",
            "onnx_sha256": _sha(unet),
        }
        written.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return manifest


def _stage_policy(stage: str, source: str | None, config: Any) -> tuple[Path, ModelPolicy]:
    """The model file a stage runs (default: the one the system of ``config`` ships for it)
    and the loaded model; a ``ValueError`` naming ``--stage`` for a file that is not a model,
    or a model of another stage (its observation or action space is not the stage task's)."""
    shipped = stage_model(stage, config)
    path = Path(source or shipped)
    try:
        policy = ModelPolicy.load(path)
    except ValueError as err:
        raise ValueError(f"--{stage}: {err}") from None
    if source is not None and path.resolve() != shipped.resolve():
        reference = ModelPolicy.load(shipped).model  # its spaces: the task env's
        for name in ("observation_space", "action_space"):
            mine, theirs = getattr(policy.model, name), getattr(reference, name)
            if mine != theirs:
                other = " or ".join(s for s in STAGE_TASKS if s != stage)
                article = "an" if stage[0] in "aeiou" else "a"
                raise ValueError(
                    f"--{stage} {path} is not {article} {stage} model: its "
                    f"{name.replace('_', ' ')} {mine} is not the {STAGE_TASKS[stage]} task's "
                    f"{theirs} (a {other} model, or one of another observation mode?)"
                )
    return path, policy


def stage_model(stage: str, config: Any = None) -> Path:
    """The model file the system of ``config`` (default: :func:`deployed_config`'s) ships for
    ``stage``."""
    spec = task(STAGE_TASKS[stage])
    return spec.shipped_model(shipped_policy(spec, config or deployed_config()))


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(folder: str | Path) -> dict[str, Any]:
    """``folder``'s export manifest, its shape checked (a JSON object whose ``stages`` and
    ``segmenter`` are objects); one ``ValueError`` naming the file otherwise."""
    path = Path(folder) / MANIFEST
    again = f"export the folder again (`peg-in-hole export onnx --out {folder}`)"
    if not path.is_file():
        raise ValueError(f"{folder} has no {MANIFEST}: {again}")
    data = read_json(path, "export manifest")
    stages = data.get("stages") if isinstance(data, dict) else None
    if (
        not isinstance(data, dict)
        or not isinstance(stages, dict)
        or not all(isinstance(v, dict) for v in stages.values())
        or not isinstance(data.get("segmenter", {}), dict)
    ):
        raise ValueError(
            f"{path} is not an export manifest (a JSON object whose 'stages' and "
            f"'segmenter' are objects, got {type(data).__name__}): {again}"
        )
    return data


def graph_entries(manifest: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each graph file of an exported folder → its manifest entry (empty where it has none)."""
    entries = {f"{s}.onnx": manifest["stages"].get(s, {}) for s in STAGE_TASKS}
    entries["unet.onnx"] = manifest.get("segmenter", {})
    return entries


def graph_problem(graph: Path, entry: dict[str, Any]) -> str | None:
    """Why ``graph`` is not the one its manifest ``entry`` names (missing, no sha256 recorded,
    another sha256), or ``None``."""
    if not graph.is_file():
        return "is missing"
    want = entry.get("onnx_sha256")
    if not isinstance(want, str):
        return "has no sha256 in the manifest (an older export)"
    if _sha(graph) != want:
        return (
            "is not the graph its manifest names (another sha256): changed, cut short, or "
            "left by an export that did not finish"
        )
    return None


def export_command_line(
    folder: str | Path, manifest: dict[str, Any], models: dict[str, str] | None = None
) -> str:
    """The ``export onnx`` command that writes ``folder`` again from the model files (and
    int8 stages) ``manifest`` names, or those in ``models`` (stage → file)."""
    words = ["peg-in-hole export onnx", f"--out {folder}"]
    for stage, info in manifest.get("stages", {}).items():
        source = (models or {}).get(stage) or str(info.get("source", ""))
        if stage in STAGE_TASKS and source:
            if (models or {}).get(stage) or info.get("chosen"):
                words.append(f"--{stage} {source}")
            if info.get("int8"):
                words.append(f"--int8 {stage}")
    return " ".join(words)


def verified_folder(folder: str | Path) -> dict[str, Any]:
    """``folder``'s manifest, once every graph it names is there with the sha256 it records:
    what the decision process may load. One ``ValueError`` naming the file otherwise (a
    missing or unreadable manifest, a graph missing, changed or cut short), with the command
    that exports the folder again."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    for name, entry in graph_entries(manifest).items():
        problem = graph_problem(folder / name, entry)
        if problem:
            raise ValueError(
                f"{folder / name} {problem}; export the folder again: "
                f"`{export_command_line(folder, manifest)}`"
            )
    return manifest


def load_assembly(folder: str | Path) -> StagedPolicy:
    """Both stages' exported policies as one staged policy (the assembly's observation), from
    a folder :func:`verified_folder` passes."""
    folder = Path(folder)
    verified_folder(folder)
    return StagedPolicy(OnnxPolicy(folder / "search.onnx"), OnnxPolicy(folder / "insertion.onnx"))


def ensure_onnx(
    folder: str | Path, changes: tuple[tuple[str, Any], ...] = (), system: str = DEFAULT_SYSTEM
) -> Path:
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
    config = deployed_config(changes, system)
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
    for stage in STAGE_TASKS:
        info = written["stages"].get(stage)
        if info is None:  # a manifest without the stage: its shipped policy
            current = False
            continue
        if info.get("int8"):
            int8.append(stage)
        graph = folder / f"{stage}.onnx"
        problem = graph_problem(graph, info)
        if not info.get("chosen"):  # what the system ships now, wherever it was exported from
            shipped = stage_model(stage, config)
            current = current and problem is None and info.get("source_sha256") == _sha(shipped)
            continue
        source = Path(str(info.get("source", "")))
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


__all__ = [
    "MANIFEST",
    "STAGE_TASKS",
    "deployed_config",
    "ensure_onnx",
    "export_assembly",
    "export_command_line",
    "graph_entries",
    "graph_problem",
    "load_assembly",
    "read_manifest",
    "verified_folder",
]
