"""The frames of one recorded trial (:class:`Take`), 960×528 pixels each.

Top, a header: the trial, the stage (``set-up``, ``search``, ``insertion``, each in its colour;
an orange ``HAND-OFF`` banner for :data:`HANDOFF_S` seconds of video from the hand-off; the
outcome over the last frame, held for :data:`HOLD_S`), the simulated time and the slow-down.
Middle, 320 pixels tall: a close-up of the hole's mouth, cut away (a free camera 7 cm from it,
the hole's pieces on its side hidden, so the peg tip shows against the chamfer and in the
bore), a third-person view of the cell, the two search cameras (``front`` and ``side``) and
under them a close-up of the mouth from above (no site markers in any). Bottom: the force and
torque at the sensor as strip charts that grow with the simulated time, the stages shaded and
the hand-off a dashed line (drawn once per trial with matplotlib's Agg canvas, then revealed
up to each frame's time).

Each frame's state is the last tick at or before its time, put in a data of the take's own
model copy (``qpos``, ``qvel``, ``time``, then ``mj_forward``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import mujoco
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from peg_in_hole.sim import names

WIDTH, HEADER, BIG, SMALL, CHART = 960, 32, 320, 160, 176
"""Frame width; header, view and chart heights, pixels (the frame is 528 pixels tall)."""
HANDOFF_S = 1.0
"""Seconds of video the hand-off banner shows for."""
HOLD_S = 1.0
"""Seconds of video the last frame is held for, the outcome on it."""
COLOURS = {
    "set-up": "#6b6b6b",
    "search": "#1f77b4",
    "hand-off": "#ff7f0e",
    "insertion": "#2ca02c",
    "success": "#2ca02c",
    "failure": "#d62728",
}
"""Banner colour of each stage and outcome (any other stage: dark grey)."""
CUT_AWAY = (0.07, 150.0, -10.0)
"""The cut-away close-up: distance m, azimuth and elevation deg, looking at the mouth."""
CLOSE_UP = (0.09, 60.0, -35.0)
"""The close-up from above: distance m, azimuth and elevation deg, looking at the mouth."""
THIRD = (0.32, 135.0, -25.0)
"""The third-person camera: distance m, azimuth and elevation deg, looking at the mouth."""


@dataclass
class Take:
    """One recorded trial: every tick's state and reading, and how to show it."""

    title: str
    model: mujoco.MjModel
    """A copy of the trial's model (its randomized values)."""
    time: np.ndarray
    """Simulated time of each tick from the trial's reset, s (n,)."""
    qpos: np.ndarray
    """(n, nq)"""
    qvel: np.ndarray
    """(n, nv)"""
    wrench: np.ndarray
    """The F/T reading latched in each tick, N and N·m, world axes (n, 6)."""
    stages: list[str]
    """Each tick's stage (n)."""
    handoff: int | None
    """Ticks before the hand-off; None: none."""
    success: bool | None
    frame_s: float
    """Simulated time between frames, s."""
    fps: int
    """Frames per second of video."""

    @property
    def slowdown(self) -> float:
        """Seconds of video per second of simulated time."""
        return 1.0 / (self.fps * self.frame_s)


def _canvas(fig: Figure, height: int) -> np.ndarray:
    """``fig`` drawn, as RGB exactly ``WIDTH`` × ``height`` (the canvas may round)."""
    canvas: Any = FigureCanvasAgg(fig)  # matplotlib's Agg canvas is untyped
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[..., :3]
    out = np.full((height, WIDTH, 3), 255, np.uint8)
    h, w = min(height, image.shape[0]), min(WIDTH, image.shape[1])
    out[:h, :w] = image[:h, :w]
    return out


def _segments(stages: list[str]) -> list[tuple[str, int, int]]:
    """Runs of one stage: (stage, first tick, end tick)."""
    out: list[tuple[str, int, int]] = []
    for k, stage in enumerate(stages):
        if out and out[-1][0] == stage:
            out[-1] = (stage, out[-1][1], k + 1)
        else:
            out.append((stage, k, k + 1))
    return out


class _Chart:
    """The force and torque traces of a whole take, revealed up to a time."""

    def __init__(self, take: Take) -> None:
        fig = Figure(figsize=(WIDTH / 100, CHART / 100), dpi=100, layout="constrained")
        axes = fig.subplots(1, 2)
        t, end = take.time, float(take.time[-1])
        for ax, cols, unit, name in (
            (axes[0], slice(0, 3), "N", "F"),
            (axes[1], slice(3, 6), "N·m", "M"),
        ):
            for stage, a, b in _segments(take.stages):
                start = 0.0 if a == 0 else float(t[a - 1])
                ax.axvspan(
                    start, float(t[b - 1]), color=COLOURS.get(stage, "#444444"), alpha=0.1, lw=0
                )
            for k, axis in enumerate("xyz"):
                ax.plot(t, take.wrench[:, cols][:, k], lw=0.8, label=f"{name}_{axis}")
            if take.handoff is not None:
                ax.axvline(float(t[take.handoff - 1]), color=COLOURS["hand-off"], lw=1.0, ls="--")
            ax.set_xlim(0.0, 1.01 * end)  # the traces' ends clear of the frame
            ax.set_ylabel(f"{name} [{unit}]", fontsize=7)
            ax.set_xlabel("simulated time [s]", fontsize=7)
            ax.tick_params(labelsize=6)
            ax.legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
        self.image = _canvas(fig, CHART)
        self._boxes = []
        for ax in axes:
            box = ax.get_window_extent()
            x0, x1 = (ax.transData.transform([(0.0, 0.0), (end, 0.0)])[:, 0]).tolist()
            rows = (CHART - int(box.y1) + 1, CHART - int(box.y0) - 1)
            self._boxes.append((x0, x1, int(box.x1) - 1, rows))
        self._end = max(end, 1e-9)

    def at(self, time_s: float) -> np.ndarray:
        """The chart with everything after ``time_s`` blank, a cursor at it."""
        out = self.image.copy()
        for x0, x1, right, (top, bottom) in self._boxes:
            x = round(x0 + (x1 - x0) * min(max(time_s / self._end, 0.0), 1.0))
            if x + 1 < right:
                out[top:bottom, x + 1 : right] = 255
            out[top:bottom, min(x, right - 1)] = (90, 90, 90)
        return out


class _Header:
    """The header line: one matplotlib drawing per banner (the title, the banner, the speed),
    the clock's digits put in from glyphs drawn once."""

    CELLS: ClassVar[dict[str, int]] = {**dict.fromkeys("0123456789 ", 9), ".": 5}
    """Pixels of each character of the clock."""
    STAGE, CLOCK = 470, 700
    """Centre pixel of the stage; left pixel of the clock's digits."""

    def __init__(self, title: str, speed: str) -> None:
        self.title, self.speed = title, speed
        self._banners: dict[tuple[str, str], np.ndarray] = {}
        self._glyphs = {c: self._text(c, w) for c, w in self.CELLS.items()}

    @staticmethod
    def _text(text: str, width: int) -> np.ndarray:
        """How much of each pixel of a ``width``-pixel cell ``text`` covers, 0 to 1."""
        fig = Figure(figsize=(width / 100, HEADER / 100), dpi=100)
        fig.patch.set_facecolor("black")
        fig.text(0.5, 0.5, text, ha="center", va="center", color="white", fontsize=10)
        canvas: Any = FigureCanvasAgg(fig)  # matplotlib's Agg canvas is untyped
        canvas.draw()
        cover: np.ndarray = np.asarray(canvas.buffer_rgba())[:HEADER, :width, 0] / 255.0
        return cover[:, :, None]

    def _banner(self, stage: str, colour: str) -> np.ndarray:
        key = (stage, colour)
        if key not in self._banners:
            fig = Figure(figsize=(WIDTH / 100, HEADER / 100), dpi=100)
            fig.patch.set_facecolor(colour)
            style: dict[str, Any] = {"va": "center", "color": "white", "fontsize": 10}
            fig.text(0.01, 0.5, self.title, ha="left", **{**style, "fontsize": 8})
            fig.text(self.STAGE / WIDTH, 0.5, stage, ha="center", weight="bold", **style)
            fig.text((self.CLOCK - 4) / WIDTH, 0.5, "t =", ha="right", **style)
            right = self.CLOCK + sum(self.CELLS[c] for c in " 0.000") + 4
            fig.text(right / WIDTH, 0.5, "s", ha="left", **style)
            fig.text(0.99, 0.5, self.speed, ha="right", **style)
            canvas: Any = FigureCanvasAgg(fig)
            canvas.draw()
            self._banners[key] = np.asarray(canvas.buffer_rgba())[:HEADER, :WIDTH, :3].copy()
        return self._banners[key]

    def draw(self, stage: str, colour: str, time_s: float) -> np.ndarray:
        """The header of a frame in ``stage`` (its banner ``colour``) at ``time_s``."""
        out = self._banner(stage, colour).copy()
        x = self.CLOCK
        for char in f"{time_s:6.3f}":
            cover = self._glyphs[char]  # white on the banner, by the glyph's coverage
            cell = out[:, x : x + cover.shape[1]]
            cell[:] = (cell * (1.0 - cover) + 255.0 * cover).astype(np.uint8)
            x += cover.shape[1]
        return out


def _tag(text: str, width: int) -> np.ndarray:
    """A small caption patch (white on black) for a view's corner."""
    fig = Figure(figsize=(width / 100, 0.16), dpi=100)
    fig.patch.set_facecolor("black")
    fig.text(0.03, 0.5, text, va="center", color="white", fontsize=7)
    canvas: Any = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _camera(lookat: np.ndarray, pose: tuple[float, float, float]) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance, cam.azimuth, cam.elevation = pose
    return cam


def _near_side(
    model: mujoco.MjModel, data: mujoco.MjData, mouth: np.ndarray, azimuth_deg: float
) -> np.ndarray:
    """The hole's pieces on a camera's side of the mouth (hidden: a view into the bore)."""
    pieces = np.flatnonzero(model.geom_bodyid == model.body(names.HOLE_BODY).id)
    az = np.radians(azimuth_deg)
    towards = np.array([np.cos(az), np.sin(az), 0.0])  # horizontal, from the camera
    out: np.ndarray = pieces[(data.geom_xpos[pieces] - mouth) @ towards < 0.0]
    return out


def render_take(take: Take) -> Iterator[np.ndarray]:
    """The take's frames: one every ``take.frame_s`` of simulated time from its reset, its
    last tick, then that one held :data:`HOLD_S` with the outcome."""
    model = take.model
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), BIG)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), BIG)
    data = mujoco.MjData(model)
    big, small = mujoco.Renderer(model, BIG, BIG), mujoco.Renderer(model, SMALL, SMALL)
    wide = mujoco.Renderer(model, SMALL, BIG)
    try:
        data.qpos[:] = take.qpos[0]
        mujoco.mj_forward(model, data)
        mouth = data.site_xpos[model.site(names.HOLE_MOUTH_SITE).id].copy()
        cut, none = _near_side(model, data, mouth, CUT_AWAY[1]), np.zeros(0, np.int64)
        shots: list[tuple[Any, Any, int, int, str, np.ndarray]] = [  # renderer, camera,
            (big, _camera(mouth, CUT_AWAY), 0, 0, "close-up, cut away: the mouth", cut),
            (big, _camera(mouth, THIRD), BIG, 0, "third person", none),  # left, top pixel,
            *(  # caption, the hole's pieces hidden
                (small, cam, 2 * BIG + k * SMALL, 0, f"{cam} camera", none)
                for k, cam in enumerate(names.CAMERAS[:2])
            ),
            (wide, _camera(mouth, CLOSE_UP), 2 * BIG, SMALL, "close-up from above", none),
        ]
        tags = [_tag(shot[4], 6 * len(shot[4]) + 10) for shot in shots]
        option = mujoco.MjvOption()
        option.sitegroup[:] = 0  # no site markers (the tip's, the bottom's)
        speed = "real time" if take.slowdown <= 1.0 else f"{take.slowdown:g}x slow motion"
        chart, header = _Chart(take), _Header(take.title, speed)
        handoff = None if take.handoff is None else float(take.time[take.handoff - 1])
        end = float(take.time[-1])
        count = int(end / take.frame_s + 1e-9) + 1
        times = [k * take.frame_s for k in range(count)]
        if times[-1] < end:
            times.append(end)

        def frame(time_s: float, banner: str | None = None) -> np.ndarray:
            k = max(int(np.searchsorted(take.time, time_s + 1e-9, side="right")) - 1, 0)
            data.qpos[:], data.qvel[:], data.time = take.qpos[k], take.qvel[k], take.time[k]
            mujoco.mj_forward(model, data)
            stage = take.stages[k]
            since = None if handoff is None else (time_s - handoff) * take.slowdown
            if banner is None and since is not None and 0.0 <= since < HANDOFF_S:
                banner = "hand-off"
            label = banner or stage
            text = "HAND-OFF: search -> insertion" if label == "hand-off" else label
            top = header.draw(text, COLOURS.get(label, "#444444"), time_s)
            views = np.empty((BIG, WIDTH, 3), np.uint8)
            for (renderer, cam, x, y, _, hidden), tag in zip(shots, tags, strict=True):
                alpha = model.geom_rgba[hidden, 3].copy()
                model.geom_rgba[hidden, 3] = 0.0  # not drawn
                renderer.update_scene(data, camera=cam, scene_option=option)
                model.geom_rgba[hidden, 3] = alpha
                image = renderer.render()
                views[y : y + image.shape[0], x : x + image.shape[1]] = image
                views[y : y + tag.shape[0], x : x + tag.shape[1]] = tag
            return np.concatenate((top, views, chart.at(time_s)), axis=0)

        for time_s in times:
            yield frame(time_s)
        outcome = {True: "success", False: "failure", None: "end"}[take.success]
        last = frame(end, outcome)
        for _ in range(max(1, round(HOLD_S * take.fps))):
            yield last
    finally:
        for renderer in (big, small, wide):
            renderer.close()


__all__ = ["Take", "render_take"]
