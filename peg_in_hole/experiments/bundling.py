"""Ship a training run's selected model as the task's bundled policy, after the protocol has
evaluated it on a seed it never trained on."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from peg_in_hole.agents.bundle import bundle_policy
from peg_in_hole.agents.training import load_train_config
from peg_in_hole.config import override
from peg_in_hole.envs.registry import POLICY_DIR, task, task_of
from peg_in_hole.experiments.protocol import EvalConfig, evaluate


def bundle_run(
    run: str | Path,
    seed: int,
    command: str,
    groups: int = 5,
    trials: int = 50,
    dest: str | Path | None = None,
) -> tuple[Path, list[tuple[str, dict[str, Any]]]]:
    """Evaluate ``run/best/model.zip`` (groups × trials on ``seed``) and copy it into ``dest``
    (default: the task's package-data folder) with a manifest of how it was made.

    The env evaluated is the run's training env with the task's default reward; a task may
    ask for more than one evaluation of the model (the search: with the U-Net's masks, how it
    ships, and with the simulator's). Returns the manifest's path and the table rows.
    """
    run = Path(run)
    config_file = run / "config.json"
    if not config_file.is_file():
        raise ValueError(f"{config_file} is missing: is {run} a training run folder?")
    name = json.loads(config_file.read_text()).get("task", "insertion")
    trained = load_train_config(config_file, {}, task_name=task(name).name).env
    spec = task_of(trained)
    env = replace(trained, reward=spec.config_class().reward)
    model = str(run / "best" / "model.zip")
    summaries: dict[str, dict[str, Any]] = {}
    for label, changes in spec.bundle_evaluations(env).items():
        cfg = EvalConfig(
            task=spec.name,
            policy=model,
            groups=groups,
            trials=trials,
            seed=seed,
            env=override(env, changes),
        )
        summaries[label] = evaluate(cfg, out=run / f"bundle_{label}")
    rows = [(f"{run.name} best {label}", s) for label, s in summaries.items()]
    first, *others = summaries
    target = Path(dest) if dest is not None else POLICY_DIR / spec.bundled
    extra = {label: summaries[label] for label in others}
    manifest = bundle_policy(run, target, summaries[first], command, extra=extra)
    return manifest, rows
