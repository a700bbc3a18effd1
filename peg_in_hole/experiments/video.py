"""Videos of evaluation trials, rendered at the physics ticks, encoded with H.264.

While a chosen trial runs, :class:`VideoRecorder` observes every control tick of the env's arm
(:meth:`~peg_in_hole.control.controller.ComplianceController.observe`), from before the reset
on, so the settle, touch-off and zeroing moves show too: it keeps each tick's simulated time,
``qpos``, ``qvel`` and F/T reading. An observed trial's steps run in the Python tick loop,
which is bit-identical to the C loop, and the recorder only reads: a recorded trial's outcome
is the unrecorded one's. Each step's info labels its ticks with the stage (``search``,
``insertion``; ``set-up`` before step one) and marks the hand-off.

The trial's frames (:mod:`~peg_in_hole.experiments.video_frames`) are rendered when the video is
written, from a copy of the trial's model (its randomized values, a tilted hole) and a data of
their own: the env's data and its renderers (the search's 64×64 cameras) are untouched. A frame
every :data:`FRAME_S` of simulated time (10 ms, 4× slow motion at :data:`FPS`), 20 or 40 ms for
a trial longer than :data:`MAX_FRAMES` frames at the finer step: never fewer than 25 frames a
simulated second. The encoder is the ffmpeg of imageio-ffmpeg's wheel: libx264, yuv420p,
CRF :data:`CRF`.
"""

from __future__ import annotations

import copy
import errno
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import imageio_ffmpeg  # type: ignore[import-untyped]
import numpy as np

from peg_in_hole.experiments.video_frames import Take, render_take
from peg_in_hole.io import atomic_path

FPS = 25
"""Frames per second of the video."""
FRAME_S = (0.01, 0.02, 0.04)
"""Simulated time between frames, s: the first that keeps a trial within :data:`MAX_FRAMES`
(else the last, real time at :data:`FPS`)."""
MAX_FRAMES = 300
"""Frames of one trial at which the next, coarser :data:`FRAME_S` is taken."""
CRF = 28
"""libx264's constant rate factor (lower: larger files, finer pictures)."""
SETUP = "set-up"
"""The stage label of the ticks before the episode's first step (settle, touch-off, zeroing)."""


@dataclass
class _Trial:
    """What the recorder keeps of the trial it is watching."""

    title: str
    tick_s: float
    time: list[float]
    qpos: list[np.ndarray]
    qvel: list[np.ndarray]
    wrench: list[tuple[float, ...]]
    stages: list[str]
    handoff: int | None = None
    """Ticks before the hand-off; None: none."""
    success: bool | None = None


class VideoRecorder:
    """Records chosen trials of one env, tick by tick, and writes them as one MP4.

    ``label`` heads every frame (the task, system and policy); ``stage`` names the ticks of a
    task whose infos carry no ``stage`` (the insertion's, the search's own).
    """

    def __init__(self, env: Any, path: str | Path, label: str = "", stage: str = "") -> None:
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ValueError(f"--video must name an .mp4 file, got {str(path)!r}")
        self.path, self.env, self.label, self.stage = path, env, label, stage
        self.takes: list[Take] = []
        """The finished trials, each rendered when the video is written."""
        self._trial: _Trial | None = None

    def start(self, title: str) -> None:
        """A new trial, before its reset: watch every tick from here."""
        self._trial = _Trial(title, self.env.controller.config.tick_s, [], [], [], [], [])
        self.env.controller.observe(self._tick)

    def _tick(self, held: tuple[float, ...]) -> None:
        trial, data = self._trial, self.env.data
        assert trial is not None
        trial.time.append(float(data.time))
        trial.qpos.append(data.qpos.copy())
        trial.qvel.append(data.qvel.copy())
        trial.wrench.append(held)

    def _label(self, stage: str) -> None:
        trial = self._trial
        assert trial is not None
        trial.stages.extend([stage] * (len(trial.time) - len(trial.stages)))

    def reset(self, info: dict[str, Any]) -> None:
        """The reset is done: the ticks so far were its moves."""
        self._label(SETUP)

    def step(self, info: dict[str, Any]) -> None:
        """A step is done: its ticks ran in ``info["stage"]``; the hand-off if it made one."""
        trial = self._trial
        assert trial is not None
        stage = str(info.get("stage", self.stage))
        self._label(stage)
        if trial.handoff is None and stage == "search" and info.get("handoff"):
            trial.handoff = len(trial.time)
        trial.success = bool(info.get("is_success", False))

    def finish(self) -> None:
        """The trial is over: stop watching; keep its record with a copy of its model."""
        trial = self._trial
        self.env.controller.observe(None)
        self._trial = None
        if trial is None or not trial.time:
            return
        count = len(trial.time)
        first = trial.time[0] - trial.tick_s  # the reset's state, a tick before the first
        frame_s = next((s for s in FRAME_S if count * trial.tick_s / s <= MAX_FRAMES), FRAME_S[-1])
        drawn = getattr(self.env, "drawn", None) or {}
        tilt = [drawn[k] for k in ("hole_tilt_x_deg", "hole_tilt_y_deg") if k in drawn]
        title = f"{self.label}\n{trial.title}".strip()
        if tilt:  # the drawn value the pictures show
            title += "  hole tilted " + "/".join(f"{v:+.1f}°" for v in tilt)
        self.takes.append(
            Take(
                title=title,
                model=copy.deepcopy(self.env.model),
                time=np.asarray(trial.time) - first,
                qpos=np.asarray(trial.qpos),
                qvel=np.asarray(trial.qvel),
                wrench=np.asarray(trial.wrench, dtype=np.float64),
                stages=trial.stages + [self.stage] * (count - len(trial.stages)),
                handoff=trial.handoff,
                success=trial.success,
                frame_s=frame_s,
                fps=FPS,
            )
        )

    def write(self) -> Path:
        """Render and encode the trials to ``path``: to a temporary name, read back (every
        frame there), then renamed. The encoder can end without an error on a full disk, its
        file cut short; that file is never renamed, and the ``OSError`` names ``path``."""
        with atomic_path(self.path) as tmp:
            writer = imageio.get_writer(
                str(tmp),
                format="FFMPEG",
                fps=FPS,
                codec="libx264",
                pixelformat="yuv420p",
                quality=None,
                ffmpeg_params=["-crf", str(CRF), "-preset", "medium"],
                macro_block_size=16,
            )
            count = 0
            try:
                for take in self.takes:
                    for frame in render_take(take):
                        writer.append_data(frame)
                        count += 1
            finally:
                writer.close()
            _check_frames(tmp, count)
        return self.path

    def close(self) -> None:
        """Stop watching (a trial cut short by an error)."""
        if self._trial is not None:
            self.env.controller.observe(None)
            self._trial = None


def _check_frames(path: Path, expected: int) -> None:
    """``OSError`` unless the MP4 at ``path`` reads back with ``expected`` frames (ffmpeg copies
    its stream to nowhere: no decoding)."""
    try:
        frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    except RuntimeError:
        frames = 0
    if frames != expected:
        raise OSError(
            errno.EIO,
            f"the video encoder wrote {frames} of {expected} frames readably (is the disk full?)",
        )


__all__ = ["CRF", "FPS", "FRAME_S", "MAX_FRAMES", "VideoRecorder"]
