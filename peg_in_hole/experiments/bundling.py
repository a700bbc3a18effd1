"""Ship a training run's selected model as the task's bundled policy, after the protocol has
evaluated it on a seed it never trained on."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from peg_in_hole.agents.bundle import bundle_policy, check_run
from peg_in_hole.agents.training import load_train_config
from peg_in_hole.config import override
from peg_in_hole.envs.registry import POLICY_DIR, default_rewards, task, task_of
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.io import read_json


def bundle_run(
    run: str | Path,
    seed: int,
    command: str,
    groups: int = 5,
    trials: int = 50,
    dest: str | Path | None = None,
    force: bool = False,
    shipped_as: str | None = None,
) -> tuple[Path, list[tuple[str, dict[str, Any]]]]:
    """Evaluate ``run/best/model.zip`` (groups × trials on ``seed``) and copy it into ``dest``
    (default: the task's package-data folder, or with ``shipped_as`` the folder of that named
    shipped policy of the task) with a manifest of how it was made.

    The env evaluated is the run's training env with the task's default reward and the real
    touch-off (``task.touch_off_from_truth`` is a training shortcut); a task may
    ask for more than one evaluation of the model (the search: with the U-Net's masks, how it
    ships, and with the simulator's). A model that evaluates worse than the one shipped now
    (lower success, or the same success at a higher p95 peak force) is refused unless
    ``force``; the one it replaces is kept in ``dest/previous/``. Everything is checked before
    ``dest`` is touched, and ``dest`` then changes all at once
    (:func:`~peg_in_hole.agents.bundle.bundle_policy`). Returns the manifest's path and the
    table rows.
    """
    run = Path(run)
    config_file = run / "config.json"
    if not config_file.is_file():
        raise ValueError(f"{config_file} is missing: is {run} a training run folder?")
    name = read_json(config_file, "the run's config").get("task", "insertion")
    run_config = load_train_config(config_file, {}, task_name=task(name).name)
    trained = run_config.env
    spec = task_of(trained)
    if run_config.time_feature:
        raise ValueError(
            f"{run} trained with time_feature=true: only policies of the 12-entry "
            "observation (Eq. 25) are shipped, which the bundled envs and the decision process build"
        )
    if shipped_as is not None and shipped_as not in spec.shipped:
        raise ValueError(
            f"--as must be one of the {spec.name} task's named policies {tuple(spec.shipped)}, "
            f"got {shipped_as!r}"
        )
    folder = spec.bundled if shipped_as is None else spec.shipped[shipped_as]
    if not folder and dest is None:
        raise ValueError(
            f"the {spec.name} task ships no policy of its own (its stages' policies are the "
            f"{' and '.join(spec.stages) or 'other tasks'}'s): bundle each stage's run instead"
        )
    check_run(run)  # a selected model and finished records, before the evaluations' minutes
    env = default_rewards(trained)
    if getattr(getattr(env, "task", None), "touch_off_from_truth", False):
        env = override(env, {"task.touch_off_from_truth": False})  # a training shortcut only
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
    target = Path(dest) if dest is not None else POLICY_DIR / folder
    extra = {label: summaries[label] for label in others}
    _check_not_worse(target, summaries[first], force)
    manifest = bundle_policy(run, target, summaries[first], command, extra=extra)
    return manifest, rows


def _check_not_worse(target: Path, new: dict[str, Any], force: bool) -> None:
    manifest = target / "manifest.json"
    if force or not manifest.is_file():
        return
    old = read_json(manifest, "the shipped policy's manifest")["evaluation"]
    new_peak, old_peak = _peak(new), _peak(old)
    worse = new["success_rate"] < old["success_rate"] or (
        new["success_rate"] == old["success_rate"] and new_peak > old_peak
    )
    if worse:
        raise ValueError(
            f"the run evaluates worse than the policy shipped in {target} (success "
            f"{100 * new['success_rate']:.1f}% against {100 * old['success_rate']:.1f}%, p95 peak "
            f"force {new_peak:.2f} N against {old_peak:.2f} N); pass --force to ship it anyway"
        )


def _peak(summary: dict[str, Any]) -> float:
    """A summary's p95 peak force; infinite where none was measured (every trial diverged)."""
    force = summary["max_force_n"]["p95"]
    return math.inf if force is None else float(force)
