"""Ship a trained run's selected model as package data, with a manifest of how it was made.

The shipped folder changes all at once or not at all: the new model, its normalizer, its
manifest and ``previous/`` (the files it replaces) are written into a staging folder beside it,
every input checked first (:func:`check_run`), and the staging folder is then swapped in with
one exchange of the two folders (Linux ``renameat2``; elsewhere two renames in a row).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from peg_in_hole.agents.algorithms import model_class
from peg_in_hole.agents.training import load_train_config
from peg_in_hole.envs.registry import system_of
from peg_in_hole.io import atomic_path, write_json
from peg_in_hole.provenance import provenance

SHIPPED = ("model.zip", "vecnormalize.pkl", "manifest.json")
"""The files of a shipped policy that a bundle replaces (one generation is kept in
``previous/``)."""


def check_run(run: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``run``'s ``config.json`` and ``result.json`` if it is a finished training run with a
    selected model (``best/model.zip`` and its ``vecnormalize.pkl``) whose records hold what a
    manifest reports; else one ``ValueError`` naming the file or entry that is missing."""
    best = run / "best"
    if not (best / "model.zip").is_file():
        raise ValueError(
            f"{run} has no selected model ({best / 'model.zip'} is missing): only a run's model "
            "selection is shipped; train with eval_every > 0 until its first evaluation"
        )
    if not (best / "vecnormalize.pkl").is_file():
        raise ValueError(
            f"{best / 'vecnormalize.pkl'} is missing: the selected model's "
            "normalizer statistics are shipped beside it"
        )
    records: list[dict[str, Any]] = []
    for name, keys in (
        ("config.json", ("command", "git", "versions", "config")),
        ("result.json", ("num_timesteps", "wall_time_s", "best_selection")),
    ):
        path = run / name
        if not path.is_file():
            raise ValueError(
                f"{path} is missing: {run} is not a finished training run (resume it to its end)"
            )
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as why:
            raise ValueError(f"{path} cannot be read as JSON ({why})") from None
        missing = [k for k in keys if not isinstance(record, dict) or k not in record]
        if missing:
            raise ValueError(f"{path} lacks {', '.join(missing)}: is {run} a training run?")
        records.append(record)
    config, result = records
    for key in ("algo", "seed"):
        if not isinstance(config["config"], dict) or key not in config["config"]:
            raise ValueError(f"{run / 'config.json'} lacks config.{key}")
    return config, result


def bundle_policy(
    run: Path,
    dest: Path,
    evaluation: dict[str, Any],
    command: str,
    extra: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """Ship ``run/best`` as ``dest`` with ``dest/manifest.json``; returns the manifest.

    The files ``dest`` held are kept in ``dest/previous/``; ``dest`` changes all at once, after
    everything was checked and written. ``extra`` adds further evaluations of the same model,
    by name, without their configs.
    """
    config, result = check_run(run)
    if not isinstance(evaluation.get("config"), dict) or "env" not in evaluation["config"]:
        raise ValueError(f"the evaluation to ship with {run} lacks its config.env")
    best = run / "best"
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
        # the method and the world it was trained in, and where
        "system": system_of(
            load_train_config(run / "config.json", {}, config.get("task", "insertion")).env
        ),
        "trained_conditions": {
            "conditions": config["config"].get("conditions"),
            "randomize": config["config"]["env"].get("randomize"),
        },
        "training_machine": config.get("machine"),
        "evaluation": _results(evaluation),
        "evaluation_env": evaluation["config"]["env"],
        **{name: _results(e) for name, e in (extra or {}).items()},
        **{f"bundle_{k}": v for k, v in provenance().items()},
    }
    dest.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{dest.name}.staging.", dir=dest.parent))
    try:
        if dest.is_dir():  # what the folder holds besides the shipped files stays
            for entry in dest.iterdir():
                if entry.name not in (*SHIPPED, "previous"):
                    copy = shutil.copytree if entry.is_dir() else shutil.copy2
                    copy(entry, staging / entry.name)
            if (dest / "model.zip").is_file():
                (staging / "previous").mkdir()
                for name in SHIPPED:
                    if (dest / name).is_file():
                        shutil.copy2(dest / name, staging / "previous" / name)
        _ship_model(best / "model.zip", staging / "model.zip", config["config"]["algo"])
        shutil.copyfile(best / "vecnormalize.pkl", staging / "vecnormalize.pkl")
        write_json(staging / "manifest.json", manifest)
        staging.chmod(0o755)
        _swap_in(staging, dest)
    finally:
        if staging.exists():
            shutil.rmtree(staging)
    return dest / "manifest.json"


RENAME_EXCHANGE = 2
"""``renameat2``'s flag that exchanges two paths atomically (Linux 3.15)."""
AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Exchange the folders ``a`` and ``b`` in one step; False where the system cannot."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p]
    renameat2.argtypes += [ctypes.c_uint]
    if renameat2(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _swap_in(staging: Path, dest: Path) -> None:
    """Put ``staging`` where ``dest`` is, all at once; the old ``dest``, if any, ends up at
    ``staging`` (for the caller to remove)."""
    if not dest.exists():
        staging.rename(dest)
        return
    if _exchange(staging, dest):
        return
    old = staging.with_name(staging.name + ".old")
    dest.rename(old)  # between these two renames the folder is missing, never half-written
    try:
        staging.rename(dest)
    except OSError:
        old.rename(dest)
        raise
    old.rename(staging)


def _results(evaluation: dict[str, Any]) -> dict[str, Any]:
    """An evaluation summary without its config and figure paths."""
    return {k: v for k, v in evaluation.items() if k not in ("config", "figures")}


def _ship_model(source: Path, target: Path, algo: str) -> None:
    """Save the model with a fresh optimizer: Adam's moment estimates are twice the size of
    the weights (17 of the search policy's 26 MB) and not needed to act. Fine-tuning a shipped
    model starts its moments over."""
    try:
        model = model_class(algo).load(source, device="cpu")
    except Exception as why:  # a truncated or foreign file: SB3 raises many kinds
        raise ValueError(f"{source} is not a readable {algo} model ({why})") from None
    policy = model.policy
    if algo == "ppo":
        policy.optimizer = policy.optimizer_class(
            policy.parameters(), lr=model.lr_schedule(1.0), **policy.optimizer_kwargs
        )
    with atomic_path(target) as tmp:
        model.save(tmp)  # the temporary name ends in .zip, so SB3 writes it as named
