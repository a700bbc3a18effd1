"""Where cameras enter the deployment: anything with :meth:`Cameras.frames`.

The control process asks for the two views' newest frames after each search step and sends
them to the decision process, which segments them. :class:`ModelCameras` renders the model's
data: the simulated scene (``sim``), or the kinematic twin mirrored from a real arm (``ur``,
until real cameras are plugged in). Rendering a simulated camera is the camera's own time, not
the control loop's (``simulated``: the loop pauses its clock around it); a real camera that
streams on its own hardware returns its newest frames at once and is not simulated.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray


class Cameras(Protocol):
    """The two search cameras as the control process sees them."""

    simulated: bool
    """Whether a frame is computed here (the control loop's clock pauses around it)."""

    def frames(self) -> NDArray[np.uint8]:
        """The newest frame of each camera, (n_cameras, H, W, 3) RGB uint8, in the order and at
        the size the U-Net was trained on (``names.CAMERAS``, 64×64 for the shipped one)."""
        ...


class ModelCameras:
    """The assembly env's two cameras rendering its model's data now."""

    simulated = True

    def __init__(self, env: Any) -> None:
        if env.search.cameras is None:
            raise ValueError("the search stage has no cameras (observation must be 'tri-modal')")
        self.env = env

    def frames(self) -> NDArray[np.uint8]:
        out: NDArray[np.uint8] = np.ascontiguousarray(self.env.search.cameras.rgb(self.env.data))
        return out


VIEW_CHANNELS = 8
"""Bytes per pixel of a ``view`` blob: RGB, the peg's label in the level view (1 or 0), and the
level view's flat source pixel as a little-endian uint32 (``OUTSIDE``: none)."""
OUTSIDE = 0xFFFFFFFF


def pack_view(
    frames: NDArray[np.uint8], maps: NDArray[np.int64], peg: NDArray[np.bool_]
) -> NDArray[np.uint8]:
    """The ``view`` blob of one search observation, (n_cameras, H, W, 8) uint8: the frames
    (n_cameras, H, W, 3) with what rectifies their masks onto the measured face, the maps
    (n_cameras, H·W) and where the turned cameras see the peg (n_cameras, H, W)
    (:meth:`~peg_in_hole.envs.search_views.SearchViews.level_view`)."""
    n, h, w, _ = frames.shape
    source = np.where(maps < 0, OUTSIDE, maps).astype("<u4").reshape(n, h, w, 1)
    return np.concatenate(
        [frames, peg.reshape(n, h, w, 1).astype(np.uint8), source.view(np.uint8)], axis=-1
    )


def unpack_view(
    blob: NDArray[np.uint8],
) -> tuple[NDArray[np.uint8], NDArray[np.int64], NDArray[np.bool_]]:
    """:func:`pack_view`'s frames, maps and peg back from its blob; a blob of another shape or
    with a source pixel outside its frame is a ``ValueError``."""
    if blob.ndim != 4 or blob.shape[-1] != VIEW_CHANNELS:
        raise ValueError(f"a view blob is (n, H, W, {VIEW_CHANNELS}), got {blob.shape}")
    n, h, w, _ = blob.shape
    frames = np.ascontiguousarray(blob[..., :3])
    peg = blob[..., 3] == 1
    source = np.ascontiguousarray(blob[..., 4:]).view("<u4").reshape(n, h * w).astype(np.int64)
    source[source == OUTSIDE] = -1
    if source.max(initial=-1) >= h * w:
        raise ValueError(f"a view blob's source pixel {int(source.max())} is outside its frame")
    return frames, source, peg


__all__ = ["OUTSIDE", "VIEW_CHANNELS", "Cameras", "ModelCameras", "pack_view", "unpack_view"]
