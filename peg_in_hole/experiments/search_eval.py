"""The 5×50 protocol on ``PegInHole-Search-v0``, the spiral baseline, and the detector's score.

The summary has the insertion evaluation's fields (success_rate, groups, steps, time_s,
max_force_n, max_torque_nm, config, seed, git, versions) plus ``range_violations`` (episodes
ended by leaving the search range) and ``detector`` (episode-level precision and recall of the
drop detector against the ground truth ``in_mouth``: a detection is true when the peg was in
the mouth at the step it fired; an episode counts for recall when the peg was in the mouth at
any step).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.control.spiral import ArchimedesSpiral, SpiralConfig
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.experiments.evaluate import (
    Trial,
    check_protocol,
    run_trial,
    save_trials,
    summarize,
    trial_seeds,
)
from peg_in_hole.io import write_json

SEARCH_POLICIES = ("bundled", "spiral", "zero")
"""Search policies that need no file; anything else is a path to a trained model."""
BUNDLED_SEARCH = Path(__file__).resolve().parent.parent / "policies" / "search_ppo" / "model.zip"
"""The shipped search policy."""


@dataclass(frozen=True)
class SearchEvalConfig:
    """One search evaluation run."""

    policy: str = "bundled"
    """``bundled``, ``spiral``, ``zero`` or a trained model's path."""
    groups: int = 5
    """Groups of trials."""
    trials: int = 50
    """Trials per group."""
    seed: int = 0
    """Seed of the trials' start states."""
    env: SearchEnvConfig = field(default_factory=SearchEnvConfig)
    """The environment evaluated."""
    spiral: SpiralConfig = field(default_factory=SpiralConfig)
    """The spiral baseline's geometry."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        check_protocol(self.groups, self.trials, self.seed)
        self.spiral.validate()


class SpiralPolicy:
    """The Archimedes spiral as a policy on the search env's position features."""

    def __init__(self, env: SearchEnv, config: SpiralConfig | None = None) -> None:
        if env.task.observation not in ("force-position", "position", "tri-modal"):
            raise ValueError("the spiral needs the position features (task.observation)")
        self.env = env
        self.spiral = ArchimedesSpiral(config)
        self._low = np.array(env.task.obs_low[:2])
        self._span = np.array(env.task.obs_high[:2]) - self._low

    def reset(self) -> None:
        """Start a new spiral at the current position."""
        self.spiral.reset()

    def __call__(self, obs: Any) -> np.ndarray:
        features = obs["features"] if isinstance(obs, dict) else obs
        here = self._low + (np.asarray(features[:2], dtype=np.float64) + 1.0) * 0.5 * self._span
        target = self.spiral.next()
        action = (target - here) / self.env.task.max_translation_mm
        out: np.ndarray = np.clip(action, -1.0, 1.0).astype(np.float32)
        return out


def make_search_policy(cfg: SearchEvalConfig, env: SearchEnv) -> Callable[[Any], np.ndarray]:
    """The policy named by ``cfg.policy``."""
    from peg_in_hole.experiments.policies import model_policy

    if cfg.policy == "spiral":
        return SpiralPolicy(env, cfg.spiral)
    if cfg.policy == "zero":
        return lambda obs: np.zeros(2, dtype=np.float32)
    if cfg.policy == "bundled":
        if not BUNDLED_SEARCH.is_file():
            raise ValueError(
                f"no search policy ships with this version ({BUNDLED_SEARCH} is missing); "
                "use --policy spiral or a model file"
            )
        return model_policy(BUNDLED_SEARCH, "ppo")
    if not Path(cfg.policy).is_file():
        raise ValueError(
            f"policy must be one of {SEARCH_POLICIES} or a model file, got {cfg.policy!r}"
        )
    return model_policy(cfg.policy, "ppo")


@dataclass
class SearchTrial:
    """A trial's record and what the detector did."""

    trial: Trial
    out_of_range: bool
    fired_in_mouth: bool
    ever_in_mouth: bool


def run_search_trial(env: SearchEnv, policy: Any, seed: int, group: int, index: int) -> SearchTrial:
    """One episode from the start drawn by ``seed``, with what the detector did."""
    seen = {"ever": False, "fired": False, "out": False}

    def watch(info: dict[str, Any]) -> None:
        seen["ever"] |= bool(info["in_mouth"])
        seen["fired"] |= bool(info["is_success"] and info["in_mouth"])
        seen["out"] = bool(info["out_of_range"])

    trial = run_trial(env, policy, seed, group, index, on_step=watch)
    return SearchTrial(trial, seen["out"], seen["fired"], seen["ever"])


def run_search_trials(cfg: SearchEvalConfig, progress: bool = True) -> list[SearchTrial]:
    """Every trial of the protocol, with a progress bar."""
    from tqdm import tqdm

    cfg.validate()
    env = SearchEnv(cfg.env)
    policy = make_search_policy(cfg, env)
    seeds = trial_seeds(cfg.seed, cfg.groups * cfg.trials)
    out = []
    for n, seed in enumerate(
        tqdm(seeds, desc=f"search {cfg.policy}", unit="trial", disable=not progress)
    ):
        out.append(run_search_trial(env, policy, seed, n // cfg.trials, n % cfg.trials))
    env.close()
    return out


def detector_scores(trials: list[SearchTrial]) -> dict[str, Any]:
    """Episode-level precision and recall of the drop detector against ``in_mouth``."""
    fired = [t for t in trials if t.trial.success]
    true_pos = sum(t.fired_in_mouth for t in fired)
    in_mouth = [t for t in trials if t.ever_in_mouth]
    caught = sum(t.trial.success and t.fired_in_mouth for t in in_mouth)
    return {
        "episodes": len(trials),
        "fired": len(fired),
        "true_positives": true_pos,
        "in_mouth_episodes": len(in_mouth),
        "precision": true_pos / len(fired) if fired else None,
        "recall": caught / len(in_mouth) if in_mouth else None,
    }


def summarize_search(trials: list[SearchTrial], cfg: SearchEvalConfig) -> dict[str, Any]:
    """The JSON summary of a search run: the insertion summary's fields and the search's own."""
    return {
        **summarize([t.trial for t in trials], cfg, task="search"),
        "observation": cfg.env.task.observation,
        "masks": cfg.env.task.masks,
        "range_violations": sum(t.out_of_range for t in trials),
        "detector": detector_scores(trials),
    }


def evaluate_search(
    cfg: SearchEvalConfig,
    out: str | Path | None = None,
    json_path: str | Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the protocol; write the summary, the trials and the figures when asked."""
    trials = run_search_trials(cfg, progress=progress)
    summary = summarize_search(trials, cfg)
    if out is not None:
        from peg_in_hole.experiments.figures import write_figures

        plain = [t.trial for t in trials]
        summary["figures"] = [
            str(p) for p in write_figures(plain, Path(out), f"search {cfg.policy}")
        ]
        summary["trials_file"] = str(save_trials(plain, Path(out) / "trials.npz"))
        write_json(Path(out) / "summary.json", summary)
    if json_path is not None:
        write_json(json_path, summary)
    return summary


def bundle_search(
    run: str | Path,
    dest: str | Path,
    seed: int,
    command: str,
    groups: int = 5,
    trials: int = 50,
) -> tuple[Path, list[tuple[str, dict[str, Any]]]]:
    """Evaluate a search run's selected model and ship it into ``dest``.

    A tri-modal model is evaluated with the U-Net's masks on the rendered frames (how it
    ships; the manifest's ``evaluation``) and with the simulator's masks
    (``evaluation_ground_truth_masks``). Returns the manifest's path and the table rows.
    """
    from peg_in_hole.agents.bundle import bundle_policy
    from peg_in_hole.agents.training import load_train_config
    from peg_in_hole.config import override

    run = Path(run)
    env = load_train_config(run / "config.json", {}, task="search").env
    if not isinstance(env, SearchEnvConfig):
        raise ValueError(f"{run}/config.json is not a search run")
    model = str(run / "best" / "model.zip")
    sources = ("unet", "ground-truth") if env.task.observation == "tri-modal" else ("",)
    summaries: dict[str, dict[str, Any]] = {}
    for masks in sources:
        changed = override(env, {"task.masks": masks}) if masks else env
        cfg = SearchEvalConfig(policy=model, groups=groups, trials=trials, seed=seed, env=changed)
        summaries[masks] = evaluate_search(cfg, out=run / f"bundle_eval_{masks or 'features'}")
    rows = [(f"{run.name} best {masks}".strip(), summaries[masks]) for masks in sources]
    extra = {"evaluation_ground_truth_masks": summaries["ground-truth"]} if len(sources) > 1 else {}
    manifest = bundle_policy(run, Path(dest), summaries[sources[0]], command, extra=extra)
    return manifest, rows
