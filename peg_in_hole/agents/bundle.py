"""Ship a trained run's selected model as package data, with a manifest of how it was made."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from peg_in_hole.agents.algorithms import model_class
from peg_in_hole.io import atomic_path, write_json
from peg_in_hole.provenance import provenance


def bundle_policy(
    run: Path,
    dest: Path,
    evaluation: dict[str, Any],
    command: str,
    extra: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """Copy ``run/best`` into ``dest`` and write ``dest/manifest.json``; returns the manifest.

    ``extra`` adds further evaluations of the same model, by name, without their configs.
    """
    best = run / "best"
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (best / name).is_file():
            raise ValueError(f"{best / name} is missing: is {run} a finished training run?")
    dest.mkdir(parents=True, exist_ok=True)
    config = json.loads((run / "config.json").read_text())
    _ship_model(best / "model.zip", dest / "model.zip", config["config"]["algo"])
    shutil.copyfile(best / "vecnormalize.pkl", dest / "vecnormalize.pkl")
    result = json.loads((run / "result.json").read_text())
    manifest = {
        "training_command": config["command"],
        "bundle_command": command,
        "algo": config["config"]["algo"],
        "seed": config["config"]["seed"],
        "timesteps": result["num_timesteps"],
        "wall_time_s": result["wall_time_s"],
        "selected": result["best_selection"],
        "training_git": config["git"],
        "training_versions": config["versions"],
        "train_config": config["config"],
        "evaluation": _results(evaluation),
        "evaluation_env": evaluation["config"]["env"],
        **{name: _results(e) for name, e in (extra or {}).items()},
        **{f"bundle_{k}": v for k, v in provenance().items()},
    }
    return write_json(dest / "manifest.json", manifest)


def _results(evaluation: dict[str, Any]) -> dict[str, Any]:
    """An evaluation summary without its config and figure paths."""
    return {k: v for k, v in evaluation.items() if k not in ("config", "figures")}


def _ship_model(source: Path, target: Path, algo: str) -> None:
    """Save the model with a fresh optimizer: Adam's moment estimates are twice the size of
    the weights (17 of the search policy's 26 MB) and not needed to act. Fine-tuning a shipped
    model starts its moments over."""
    model = model_class(algo).load(source, device="cpu")
    policy = model.policy
    if algo == "ppo":
        policy.optimizer = policy.optimizer_class(
            policy.parameters(), lr=model.lr_schedule(1.0), **policy.optimizer_kwargs
        )
    with atomic_path(target) as tmp:
        model.save(tmp)  # the temporary name ends in .zip, so SB3 writes it as named
