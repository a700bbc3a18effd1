"""Model selection and checkpoints during a training run: every ``eval_every`` steps the
model runs deterministic episodes from fixed selection seeds through the evaluation's episode
loop, and the best so far is saved to ``best/``; every ``checkpoint_every`` steps the model
and its normalizer go to ``last/`` with the steps and the training time so far."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from peg_in_hole.agents.checkpoints import frozen_copy, save_checkpoint, save_policy
from peg_in_hole.agents.curves import write_curves
from peg_in_hole.agents.environments import make_mixed_env
from peg_in_hole.agents.episodes import run_episode, selection_score
from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.envs.registry import step_seconds
from peg_in_hole.io import write_json


def selection_episodes(
    model: Any, normalizer: Any, env: Any, seeds: list[int]
) -> dict[str, float | int | None]:
    """Deterministic episodes from fixed seeds through the evaluation's episode loop: success
    rate, mean steps, p95 peak force, mean return."""
    policy = ModelPolicy(model, normalizer)
    trials = [run_episode(env, policy, seed, record_ticks=False) for seed in seeds]
    return selection_score(trials)


SELECTION_LOG = "selection.jsonl"
"""Every model-selection evaluation of a run, one JSON line each (steps, wall time, scores)."""


def selection_history(run: Path) -> list[dict[str, float]]:
    """The run's model-selection evaluations in order (a line cut short by a kill is left
    out)."""
    path = Path(run) / SELECTION_LOG
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def steps_to_selection(run: Path, level: float) -> tuple[int, float] | None:
    """Environment steps and wall time until the selection success first reached ``level``
    (None if it never did)."""
    for row in selection_history(run):
        if row["success_rate"] >= level:
            return int(row["num_timesteps"]), float(row["wall_time_s"])
    return None


def _score(result: dict[str, Any]) -> tuple[float, float, float]:
    """Higher is better: success first, then fewer steps, then lower peak force (none measured,
    every episode diverged: the worst)."""
    force = result["p95_peak_force_n"]
    peak = math.inf if force is None else float(force)
    return (float(result["success_rate"]), -float(result["mean_steps"]), -peak)


def callbacks(
    cfg: Any, out: Path, venv: Any, progress: bool, clock: Callable[[], float]
) -> list[Any]:
    eval_env = make_mixed_env(cfg.env, cfg.conditions, cfg.time_feature)
    seeds = [cfg.eval_seed + i for i in range(cfg.eval_episodes)]
    previous = out / "best" / "eval.json"
    best_score = _score(json.loads(previous.read_text())) if previous.is_file() else None

    class Periodic(BaseCallback):
        """Checkpoints, model selection and the progress bar, on environment-step counts."""

        def __init__(self) -> None:
            super().__init__()
            self.best = best_score
            self.bar: Any = None
            self.next_eval = self.next_ckpt = 0

        def _on_training_start(self) -> None:
            self.next_eval = (self.num_timesteps // cfg.eval_every + 1) * cfg.eval_every
            self.next_ckpt = (self.num_timesteps // cfg.checkpoint_every + 1) * cfg.checkpoint_every
            self.bar = tqdm(
                total=cfg.timesteps,
                initial=self.num_timesteps,
                unit="step",
                desc=f"train {cfg.algo}",
                mininterval=5.0,
                disable=not progress,
                file=sys.stderr,
            )

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if n >= self.next_eval:
                self.next_eval += cfg.eval_every
                self._evaluate(n)
            if n >= self.next_ckpt:
                self.next_ckpt += cfg.checkpoint_every
                state = {"num_timesteps": n, "wall_time_s": clock()}
                save_checkpoint(self.model, venv, out / "last", state)
                write_curves(out, step_seconds(cfg.env))
            return True

        def _evaluate(self, n: int) -> None:
            frozen = frozen_copy(venv)
            result = selection_episodes(self.model, frozen, eval_env, seeds)
            for key, value in result.items():
                self.logger.record(f"selection/{key}", value)
            record = {"num_timesteps": n, "wall_time_s": clock(), **result}
            with open(out / SELECTION_LOG, "a") as handle:  # one line per evaluation
                handle.write(json.dumps(record) + "\n")
            if self.best is None or _score(result) > self.best:
                self.best = _score(result)
                save_policy(self.model, frozen, out / "best")
                write_json(
                    out / "best" / "eval.json", {**result, "num_timesteps": n, "seeds": seeds}
                )

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return [Periodic()]
