"""Offscreen rendering of the two search cameras: RGB frames and per-pixel class labels.

MuJoCo's segmentation render gives, per pixel, the id and type of the object it shows; the
classes follow from which body a geom belongs to: the peg's body is PEG, the hole block's body
is HOLE, everything else (arm, table, pedestal, sky) is BACKGROUND. The labels are therefore
exact for the rendered geometry and cost one extra render, which is what makes the dataset
"auto-labelled".

Rendering is fast only when the model's offscreen buffer equals the image size and shadows and
multisampling are off; the scene builder writes both from ``CameraConfig``. Set
``MUJOCO_GL=egl`` for headless use.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from peg_in_hole.sim import names

BACKGROUND, PEG, HOLE = 0, 1, 2
"""Pixel classes."""
CLASSES = ("background", "peg", "hole")
"""Class names, indexed by class."""


def geom_classes(model: mujoco.MjModel) -> np.ndarray:
    """The class of every geom (ngeom,) uint8, from the body it belongs to."""
    peg = model.body(names.PEG_BODY).id
    hole = model.body(names.HOLE_BODY).id
    out = np.full(model.ngeom, BACKGROUND, dtype=np.uint8)
    out[model.geom_bodyid == peg] = PEG
    out[model.geom_bodyid == hole] = HOLE
    return out


class SegmentedCameras:
    """Both search cameras of one model: ``rgb()`` (2, H, W, 3) uint8, ``labels()`` (2, H, W) uint8.

    The renderer is made on first use (so an env that never renders opens no GL context) and
    sized from the model's offscreen buffer.
    """

    def __init__(self, model: mujoco.MjModel, cameras: tuple[str, ...] = names.CAMERAS) -> None:
        self.model = model
        self.cameras = cameras
        self.height = int(model.vis.global_.offheight)
        self.width = int(model.vis.global_.offwidth)
        self._classes = np.append(geom_classes(model), BACKGROUND)  # index -1 → background
        self._renderer: Any = None
        self._segmenting = False

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of every frame."""
        return self.height, self.width

    def _ready(self, segmentation: bool) -> Any:
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        if segmentation != self._segmenting:
            if segmentation:
                self._renderer.enable_segmentation_rendering()
            else:
                self._renderer.disable_segmentation_rendering()
            self._segmenting = segmentation
        return self._renderer

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        """RGB frames of both cameras, (n_cameras, H, W, 3) uint8."""
        r = self._ready(False)
        out = np.empty((len(self.cameras), self.height, self.width, 3), dtype=np.uint8)
        for k, cam in enumerate(self.cameras):
            r.update_scene(data, camera=cam)
            r.render(out=out[k])
        return out

    def labels(self, data: mujoco.MjData) -> np.ndarray:
        """Ground-truth class of every pixel of both cameras, (n_cameras, H, W) uint8."""
        r = self._ready(True)
        out = np.empty((len(self.cameras), self.height, self.width), dtype=np.uint8)
        seg = np.empty((self.height, self.width, 2), dtype=np.int32)
        for k, cam in enumerate(self.cameras):
            r.update_scene(data, camera=cam)
            r.render(out=seg)
            ids = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
            out[k] = self._classes[ids]
        return out

    def close(self) -> None:
        """Free the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def project(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str, points: np.ndarray
) -> np.ndarray:
    """Pixel (row, column) of world points (n, 3) in ``camera``'s image, float (n, 2).

    A pinhole model of MuJoCo's camera: looking along −z of the camera frame, vertical field
    of view ``fovy``, image size from the offscreen buffer.
    """
    cam = model.camera(camera).id
    h, w = int(model.vis.global_.offheight), int(model.vis.global_.offwidth)
    pos, mat = data.cam_xpos[cam], data.cam_xmat[cam].reshape(3, 3)
    local = (np.atleast_2d(points) - pos) @ mat  # camera frame: x right, y up, z backwards
    f = 0.5 * h / np.tan(np.radians(model.cam_fovy[cam]) / 2)
    col = w / 2 + f * local[:, 0] / -local[:, 2]
    row = h / 2 - f * local[:, 1] / -local[:, 2]
    out: np.ndarray = np.stack((row, col), axis=1)
    return out
