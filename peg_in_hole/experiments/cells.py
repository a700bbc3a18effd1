"""A cell of the experiment grid (one trained-and-evaluated policy) and a spec (a paper result's
cells beside the paper's numbers); a cell's cache key is the hash of everything that decides
its result."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from peg_in_hole.agents.training import TrainConfig, default_train_config
from peg_in_hole.config import as_dict, flatten, override
from peg_in_hole.envs.registry import (
    TASKS,
    default_rewards,
    system_config,
    system_of,
    task,
    task_of,
)
from peg_in_hole.experiments.archive import restored
from peg_in_hole.experiments.table6 import TABLE_6_PAPER, PaperStages
from peg_in_hole.systems import SYSTEMS

QUICK = {"timesteps": 12_000, "eval_every": 4_000, "eval_episodes": 10, "checkpoint_every": 4_000}
"""What ``--quick`` changes in every cell's training; evaluation shrinks to 2 groups × 10."""
EVAL_SEED = 2024
"""The evaluation seed of every cell (never used in training or model selection)."""


@dataclass(frozen=True)
class Cell:
    """One trained-and-evaluated policy of a spec."""

    label: str
    """Row name in the table, e.g. "PPO"."""
    train: TrainConfig | None
    """How to train it; None for a policy that needs no training (``policy`` names it)."""
    policy: str = ""
    """For untrained cells: a built-in policy name (``impedance``, ``scripted``, ``zero``)."""
    groups: int = 5
    """Evaluation groups."""
    trials: int = 50
    """Trials per group."""
    seed: int = EVAL_SEED
    """Evaluation seed."""
    task: str = "insertion"
    """The task of an untrained cell's policy (a trained cell's task is its env config's)."""
    env: tuple[tuple[str, Any], ...] = ()
    """Env config keys the evaluation sets, as (dotted key, value) pairs (the shipped search
    runs on the U-Net's masks)."""

    @property
    def task_name(self) -> str:
        """The cell's task."""
        return self.task if self.train is None else task_of(self.train.env).name

    def evaluated_env(self, root: Path | None = None) -> Any:
        """The env config the cell's evaluation runs: a trained cell's training env with the
        task's default reward (evaluations score outcomes), else the ``paper`` system's config
        of the task (a cell of another system names its skills' keys in ``env``), with ``env``
        set on top. ``root`` (the folder whose ``cells`` the ``cell:`` references name)
        resolves the references to model paths; without it they stay references."""
        if self.train is None:  # the paper's method unless ``env`` names another's keys
            base = system_config(self.task_name, "paper", bundled=False)
        else:
            train = self.train if root is None else resolve_train(self.train, root)
            base = default_rewards(train.env)
        return override(base, dict(self.env)) if self.env else base

    @property
    def key(self) -> str:
        """Hash of everything that determines the cell's result (not its label): the key's
        schema (:data:`CELL_KEY_SCHEMA`), every field of the cell with its whole training
        config, the env config it is evaluated on, and the files of the shipped policies it
        runs or starts from. A changed value, a new option or a new default makes a new key."""
        data = {k: v for k, v in as_dict(self).items() if k != "label"}
        data["schema"] = CELL_KEY_SCHEMA
        data["evaluated_env"] = as_dict(self.evaluated_env())
        spec, parts = task(self.task_name), self.policy.split("+")
        # a staged task's ``A+B`` names each stage's policy among that stage's task's
        staged = bool(spec.stages) and len(parts) == len(spec.stages)
        owners = [task(name) for name in spec.stages] if staged else [spec] * len(parts)
        named = [
            str(owner.shipped_model(part))
            for owner, part in zip(owners, parts, strict=True)
            if part in owner.shipped
        ]
        if named:  # a named shipped policy: its own file counts
            data["shipped"] = hashlib.sha256(
                b"".join(Path(m).read_bytes() if Path(m).is_file() else b"missing" for m in named)
            ).hexdigest()[:16]
        starts_bundled = self.train is not None and self.train.init_from == "bundled"
        if starts_bundled or {"bundled", "nominal"} & set(self.policy.split("+")):
            # the shipped files count too
            data["bundled"] = bundled_digest(system_of(self.evaluated_env()))
        blob = json.dumps(data, sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


CELL_KEY_SCHEMA = 3
"""Version of what :attr:`Cell.key` hashes. A config that gains an option or changes a default
changes every key it touches by itself; bump this when the recipe of the key changes, and re-file
the committed records (``results/cells/<key>``) under their new keys once, cell by cell of every
spec, rather than teaching the key to give the old hashes. 1: options added after a cell was
cached left out at the value that kept its old behaviour, the env config in its layout before the
redesign of issue 12; 2: the whole config (issue 34); 3: of the shipped files, only those the cell's system may run."""


def _plain(value: Any) -> Any:
    """A value as JSON reads it back (tuples as lists), for comparing config subtrees."""
    return json.loads(json.dumps(value, default=str))


def bundled_digest(system: str = "paper") -> str:
    """Hash of the shipped model files a ``bundled`` or ``nominal`` policy may run under
    ``system`` (:func:`~peg_in_hole.envs.registry.system_of`'s name): every task's own, and
    those the system ships for its tasks (:attr:`~peg_in_hole.systems.System.policies`; none
    for a custom method, which runs each task's own)."""
    digest = hashlib.sha256()
    models = [spec.bundled_model for spec in TASKS.values() if spec.bundled]
    if system in SYSTEMS:
        policies = SYSTEMS[system].policies.items()
        models += [task(name).shipped_model(shipped) for name, shipped in sorted(policies)]
    for model in dict.fromkeys(models):
        digest.update(model.read_bytes() if model.is_file() else b"missing")
    return digest.hexdigest()[:16]


@dataclass(frozen=True)
class Spec:
    """A paper result: its cells and the paper's numbers to set beside them."""

    name: str
    """Command name, e.g. "table4"."""
    title: str
    """What it reproduces."""
    cells: tuple[Cell, ...]
    """The cells, in table order; cells with the same label are seeds of one row."""
    paper: dict[str, float] = field(default_factory=dict)
    """The paper's average success per row label, 0–1."""
    figure: Callable[[Spec, list[dict[str, Any]], Path], Path] | None = None
    """A figure of the spec's own (its rows, the output folder → the file written)."""
    stage_paper: PaperStages = TABLE_6_PAPER
    """The paper table an assembly row's stages are set beside (name, rows)."""
    reference: str = "PPO"
    """The row the others are measured against in the interval estimates (the probability
    that a seed of it scores above a seed of another row)."""
    notes: Callable[[Spec, Path], str] | None = None
    """Markdown of the spec's own after its table (the spec, the cells' root → the text)."""


def row_settings(spec: Spec) -> dict[str, dict[str, Any]]:
    """Each trained row's training settings that differ from its task's defaults, as dotted
    keys (its first cell's; a row's seeds differ only in ``seed``, which is left out)."""
    out: dict[str, dict[str, Any]] = {}
    for cell in spec.cells:
        if cell.train is None or cell.label in out:
            continue
        mine = flatten(_plain(as_dict(cell.train)))
        method = system_of(cell.train.env)  # against its own system's defaults
        base = default_train_config(cell.task_name, method if method in SYSTEMS else "paper")
        default = flatten(_plain(as_dict(base)))
        out[cell.label] = {k: v for k, v in mine.items() if k != "seed" and default.get(k, v) != v}
    return out


def format_settings(spec: Spec) -> str:
    """Markdown: every trained row's settings (:func:`row_settings`), or "" if none."""
    settings = row_settings(spec)
    if not settings:
        return ""
    lines = [
        "### Training settings (keys that differ from the task's training defaults)\n",
        "| row | settings |",
        "|---|---|",
    ]
    for label, keys in settings.items():
        text = ", ".join(f"`{k}={json.dumps(v)}`" for k, v in sorted(keys.items()))
        lines.append(f"| {label} | {text or 'the defaults'} |")
    return "\n".join(lines) + "\n"


def format_made_by(name: str, quick: bool, out: Path, made: dict[str, Any]) -> str:
    """Markdown: the command that made a table, and the checkout and machine class it ran on
    (``made``: :func:`peg_in_hole.provenance.provenance`)."""
    command = f"peg-in-hole reproduce {name}{' --quick' if quick else ''} --out {out}"
    return f"\nMade by `{command}` at {made['git']} on {made['machine']}.\n"


CELL_REF = "cell:"
"""A policy string ``cell:KEY`` names the selected model of another cell of the same cells folder
(phased learning's insertion skill trains on the hand-offs of its own search skill); a cell's
key holds the reference, not the folder it resolves to."""


def resolve(policy: str, root: Path) -> str:
    """``policy`` with each ``cell:KEY`` part (``A+B`` names two) replaced by the path of that
    cell's selected model under ``root``; one clear error if it is not trained yet."""
    parts = []
    for part in policy.split("+"):
        if part.startswith(CELL_REF):
            path = root / "cells" / part[len(CELL_REF) :] / "train" / "best" / "model.zip"
            if not path.is_file():
                why = "run it first"
                if restored(path.parents[2]):
                    why = f"restored from the archive without its model; remove {path.parents[2]}"
                    why += " to train it"
                raise ValueError(f"{part} is not trained yet ({path} is missing): {why}")
            part = str(path)
        parts.append(part)
    return "+".join(parts)


def resolve_train(cfg: TrainConfig, root: Path) -> TrainConfig:
    """``cfg`` with a ``cell:`` reference in its env's ``search_policy`` resolved."""
    env = cfg.env
    if isinstance(getattr(env, "search_policy", None), str) and CELL_REF in env.search_policy:
        return replace(cfg, env=replace(env, search_policy=resolve(env.search_policy, root)))
    return cfg
