"""Registering a camera's view on the tool it sees.

A camera mounted a little off its calibration (:mod:`peg_in_hole.vision.realism`: 2 mm,
0.5°) moves the whole scene in its image: at the search cameras' 0.25 m a 0.5° turn is about
2 mm at the hole, two pixels of a 64×64 view. The robot knows where its own peg is (the arm's
kinematics), so the peg is a calibration target it always carries: where the model expects
the peg in a calibrated camera's view against where the camera sees it gives the view's
offset, and every later frame of the episode is moved back by it. The hole then appears where
a calibrated camera would show it, to within a pixel.
"""

from __future__ import annotations

import numpy as np

from peg_in_hole.vision.render import PEG


def peg_shift(observed: np.ndarray, expected: np.ndarray, max_px: int = 8) -> np.ndarray:
    """Per camera, the whole-pixel (rows, columns) move that puts the peg of ``observed`` on
    the peg of ``expected`` (both (n_cameras, H, W) class masks): the difference of the peg
    pixels' centroids, rounded and clipped to ±``max_px``; zero where either view shows no peg."""
    shifts = np.zeros((len(observed), 2), dtype=np.int64)
    for k, (seen, model) in enumerate(zip(observed, expected, strict=True)):
        a, b = np.argwhere(seen == PEG), np.argwhere(model == PEG)
        if len(a) and len(b):
            shifts[k] = np.clip(np.rint(b.mean(axis=0) - a.mean(axis=0)), -max_px, max_px)
    return shifts


def shift_masks(masks: np.ndarray, shifts: np.ndarray, fill: int = 0) -> np.ndarray:
    """``masks`` (n_cameras, H, W) with camera k's view moved by ``shifts[k]`` (rows,
    columns) whole pixels; what comes in at the edges is ``fill`` (background)."""
    out = np.full_like(masks, fill)
    h, w = masks.shape[1:]
    for k, (dy, dx) in enumerate(shifts):
        dy, dx = int(dy), int(dx)
        src = masks[k, max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)]
        out[k, max(0, dy) : max(0, dy) + src.shape[0], max(0, dx) : max(0, dx) + src.shape[1]] = src
    return out


__all__ = ["peg_shift", "shift_masks"]
