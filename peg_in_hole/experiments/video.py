"""Videos of evaluation trials: the two search cameras and a third-person view side by side,
the F/T trace and the active stage drawn under them, one frame per policy step (8 Hz, the
policy's own rate: the state between two steps is not kept), encoded to MP4 with the encoder
that imageio-ffmpeg's wheel carries.

The frames are rendered through a copy of the env's model whose offscreen buffer matches the
video's view size, so the env's own renderers (the search's 64×64 cameras) are untouched.
"""

from __future__ import annotations

import copy
import errno
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import imageio_ffmpeg  # type: ignore[import-untyped]
import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from peg_in_hole.io import atomic_path
from peg_in_hole.sim import names

VIEW = 240
"""Pixels of each view (square)."""
FPS = 8
"""Frames per second: the policy rate, so the video runs at simulated time."""


class VideoRecorder:
    """Records frames of chosen trials of one env and writes them as one MP4."""

    def __init__(self, env: Any, path: str | Path, view: int = VIEW) -> None:
        path = Path(path)
        if path.suffix.lower() != ".mp4":
            raise ValueError(f"--video must name an .mp4 file, got {str(path)!r}")
        self.path, self.view = path, view
        self.env = env
        model = copy.deepcopy(env.model)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), view)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), view)
        self._model = model
        self._renderer = mujoco.Renderer(model, view, view)
        self._third = mujoco.MjvCamera()
        self._third.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._third.lookat[:] = env.mouth
        self._third.distance, self._third.azimuth, self._third.elevation = 0.32, 135.0, -25.0
        self.frames: list[np.ndarray] = []
        self._trace: list[tuple[float, np.ndarray, str]] = []
        self._title = ""

    def start(self, title: str) -> None:
        """A new trial: its first frame (the start state) comes with the reset."""
        self._trace = []
        self._title = title
        self._frame("start")

    def step(self, info: dict[str, Any]) -> None:
        """One frame after a policy step."""
        log = self.env.last_log
        if log is not None:
            for t, w in zip(log.time_s, log.wrench, strict=True):
                self._trace.append((float(t), w, str(info.get("stage", ""))))
        stage = str(info.get("stage", ""))
        if info.get("handoff") and stage == "search":
            stage = "hand-off"
        self._frame(stage)

    def _views(self) -> np.ndarray:
        data = self.env.data
        out = []
        for cam in names.CAMERAS:
            self._renderer.update_scene(data, camera=cam)
            out.append(self._renderer.render().copy())
        self._renderer.update_scene(data, camera=self._third)
        out.append(self._renderer.render().copy())
        return np.concatenate(out, axis=1)

    def _plot(self, width: int, stage: str) -> np.ndarray:
        fig = Figure(figsize=(width / 100, 1.6), dpi=100, layout="constrained")
        ax = fig.add_subplot()
        if self._trace:
            t = np.array([p[0] for p in self._trace])
            w = np.array([p[1] for p in self._trace])
            t0 = t[0]
            for k, axis in enumerate("xyz"):
                ax.plot(t - t0, w[:, k], lw=0.8, label=f"F_{axis}")
            stages = [p[2] for p in self._trace]
            if "insertion" in stages:
                ax.axvline(float(t[stages.index("insertion")] - t0), color="k", lw=0.8, ls="--")
            ax.legend(fontsize=6, ncol=3, loc="upper right")
        ax.set_xlabel("simulated time [s]", fontsize=7)
        ax.set_ylabel("F [N]", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_title(f"{self._title}   stage: {stage}", fontsize=8)
        canvas: Any = FigureCanvasAgg(fig)  # matplotlib's Agg canvas is untyped
        canvas.draw()
        image: np.ndarray = np.asarray(canvas.buffer_rgba())[..., :3]
        return image

    def _frame(self, stage: str) -> None:
        views = self._views()
        plot = self._plot(views.shape[1], stage)
        if plot.shape[1] != views.shape[1]:  # the canvas may round the width
            pad = np.full((plot.shape[0], views.shape[1], 3), 255, np.uint8)
            n = min(plot.shape[1], views.shape[1])
            pad[:, :n] = plot[:, :n]
            plot = pad
        frame = np.concatenate((views, plot), axis=0)
        h, w = (frame.shape[0] // 16) * 16, (frame.shape[1] // 16) * 16  # the codec's blocks
        self.frames.append(np.ascontiguousarray(frame[:h, :w]))

    def write(self) -> Path:
        """Encode the frames to ``path``: to a temporary name, read back (every frame there),
        then renamed. The encoder can end without an error on a full disk, its file cut short;
        that file is never renamed, and the ``OSError`` names ``path``."""
        with atomic_path(self.path) as tmp:
            writer = imageio.get_writer(
                str(tmp), format="FFMPEG", fps=FPS, codec="libx264", macro_block_size=16
            )
            try:
                for frame in self.frames:
                    writer.append_data(frame)
            finally:
                writer.close()
            _check_frames(tmp, len(self.frames))
        return self.path

    def close(self) -> None:
        """Free the renderer."""
        self._renderer.close()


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


__all__ = ["FPS", "VideoRecorder"]
