"""A policy's files on disk: the SB3 model and the observation normalizer saved beside it.

Every checkpoint folder holds ``model.zip`` and ``vecnormalize.pkl`` (SB3's VecNormalize
statistics), written atomically; evaluation loads the statistics frozen (SB3 #468: a model
evaluated without its normalizer sees different inputs than it was trained on).
"""

from __future__ import annotations

import copy
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch

from peg_in_hole.envs.registry import task
from peg_in_hole.io import atomic_path, read_json, write_json


def save_policy(
    model: Any, normalizer: Any, folder: Path, extra: dict[str, Any] | None = None
) -> None:
    """Write ``model.zip`` and ``vecnormalize.pkl`` (and ``state.json``) atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / "model.zip") as tmp:
        model.save(tmp)
    with atomic_path(folder / "vecnormalize.pkl") as tmp, open(tmp, "wb") as handle:
        pickle.dump(normalizer, handle)
    if extra is not None:
        write_json(folder / "state.json", extra)


REPLAY = "replay_buffer.pkl"
"""An off-policy checkpoint's replay buffer, beside its model (a resumed run goes on learning
from what it had collected, not from an empty buffer)."""


def save_checkpoint(model: Any, normalizer: Any, folder: Path, state: dict[str, Any]) -> None:
    """:func:`save_policy` with the training state, and an off-policy model's replay buffer
    (written first: ``state.json`` records how many transitions the buffer beside it holds)."""
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_path(folder / REPLAY) as tmp:
            model.save_replay_buffer(tmp)
        state = {**state, "replay_transitions": int(buffer.size())}
    save_policy(model, normalizer, folder, state)


def load_replay(model: Any, folder: Path, state: dict[str, Any]) -> bool:
    """Put the replay buffer saved in ``folder`` back into an off-policy ``model``; False when
    there is none, or it is not the one ``state`` names (a kill between the two writes)."""
    path = folder / REPLAY
    if getattr(model, "replay_buffer", None) is None or not path.is_file():
        return False
    model.load_replay_buffer(path)
    if int(model.replay_buffer.size()) != state.get("replay_transitions"):
        model.replay_buffer.reset()
        return False
    return True


def load_normalizer(model_path: str | Path) -> Any | None:
    """The frozen observation normalizer saved beside ``model_path`` by :func:`save_policy`.

    None when the model has none (trained without normalization).
    """
    stats = Path(model_path).with_name("vecnormalize.pkl")
    if not stats.is_file():
        return None
    try:
        with open(stats, "rb") as handle:
            normalizer = pickle.load(handle)
    except Exception as err:  # a truncated pickle raises many kinds
        raise ValueError(
            f"{stats} is not a readable normalizer file ({type(err).__name__}); "
            "restore it from the run's checkpoint"
        ) from None
    if not hasattr(normalizer, "normalize_obs"):
        raise ValueError(f"{stats} holds no observation normalizer ({type(normalizer).__name__})")
    normalizer.training = False
    return normalizer


def frozen_copy(venv: Any) -> Any:
    """A copy of the normalizer's statistics for use outside training (no updates).

    VecNormalize pickles without its wrapped environments, so a round trip is a detached copy.
    """
    frozen = pickle.loads(pickle.dumps(venv))
    frozen.class_attributes, frozen.returns = {}, np.zeros(1)  # what pickling it again expects
    frozen.training = False
    frozen.norm_reward = False
    return frozen


def checkpoint_state(out: Path) -> dict[str, Any]:
    """The run's last checkpoint's ``state.json`` (steps trained, training time); one clear
    ``ValueError`` naming the file when it is missing or not what a checkpoint writes."""
    path = out / "last" / "state.json"
    if not path.is_file():
        raise ValueError(f"{path} is missing: the checkpoint beside it is incomplete")
    state = read_json(path, "checkpoint state")
    steps = state.get("num_timesteps") if isinstance(state, dict) else None
    if not isinstance(steps, int) or isinstance(steps, bool) or steps < 0:
        raise ValueError(
            f"checkpoint state {path} holds no step count (num_timesteps); the checkpoint "
            "cannot be resumed: restore the file or start a new run with --out"
        )
    return dict(state)


def wall_so_far(out: Path, resume: bool) -> float:
    """Training time of the run's earlier segments, s: from the last checkpoint (which a kill
    after it keeps), else from the last finished segment's result."""
    if not resume:
        return 0.0
    for path in (out / "last" / "state.json", out / "result.json"):
        if path.is_file():
            value = read_json(path).get("wall_time_s")
            if isinstance(value, (int, float)):
                return float(value)
    return 0.0


def init_source(name: str, task_name: str) -> Path:
    """The model file ``init_from`` names: ``bundled`` (the task's shipped model), a run
    folder (``best/`` else ``final/``) or a model .zip; one clear error if there is none."""
    if name == "bundled":
        spec = task(task_name)
        if not spec.bundled:
            raise ValueError(f"init_from: the {task_name} task ships no policy to start from")
        return spec.bundled_model
    path = Path(name)
    if path.is_dir():
        for sub in ("best", "final"):
            if (path / sub / "model.zip").is_file():
                return path / sub / "model.zip"
    elif path.suffix == ".zip" and path.is_file():
        return path
    raise ValueError(
        f"init_from must be bundled, a run folder (with best/ or final/model.zip) or a model "
        f".zip, got {name!r}"
    )


def initialize_from(model: Any, venv: Any, source: Path, log_std: float | None = None) -> None:
    """Copy a trained policy's weights and its normalizer into a new ``model`` and ``venv``
    (the same algorithm and spaces; one clear error otherwise); ``log_std`` restarts the
    Gaussian policy's exploration there (None keeps the source's)."""
    trained = type(model).load(source, device="cpu")
    for name in ("observation_space", "action_space"):
        if getattr(trained, name) != getattr(model, name):
            raise ValueError(
                f"init_from {source}: its {name.replace('_', ' ')} differs from this task's"
            )
    model.policy.load_state_dict(trained.policy.state_dict())
    stats = load_normalizer(source)
    if stats is not None:
        venv.obs_rms = copy.deepcopy(stats.obs_rms)
        venv.ret_rms = copy.deepcopy(stats.ret_rms)
    if log_std is not None:
        with torch.no_grad():
            model.policy.log_std.fill_(log_std)
