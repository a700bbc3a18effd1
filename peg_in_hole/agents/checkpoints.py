"""A policy's files on disk: the SB3 model and the observation normalizer saved beside it.

Every checkpoint folder holds ``model.zip`` and ``vecnormalize.pkl`` (SB3's VecNormalize
statistics), written atomically; evaluation loads the statistics frozen (SB3 #468: a model
evaluated without its normalizer sees different inputs than it was trained on).
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.io import atomic_path, write_json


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
