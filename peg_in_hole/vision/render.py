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

    The GL context is made on first use (so an env that never renders opens none) and sized
    from the model's offscreen buffer. The pipeline is MuJoCo's own (``mjv_updateScene``,
    ``mjr_render``, ``mjr_readPixels``) without ``mujoco.Renderer``'s per-frame Python
    decoding of segmentation frames (two 64×64 views: 7.6 ms before, 2.5 ms after,
    ``benchmarks/search_step.py``).
    """

    def __init__(self, model: mujoco.MjModel, cameras: tuple[str, ...] = names.CAMERAS) -> None:
        self.model = model
        self.cameras = cameras
        self.height = int(model.vis.global_.offheight)
        self.width = int(model.vis.global_.offwidth)
        self._geom_class = geom_classes(model)
        self._camera_ids = [model.camera(c).id for c in cameras]
        self._gl: Any = None

    _GL_STATE = ("_gl", "_scene", "_context", "_option", "_perturb", "_camera", "_rect", "_pixels")
    """What belongs to this process's GL context: not copied or pickled, made again on use."""

    def __getstate__(self) -> dict[str, Any]:
        state = {k: v for k, v in self.__dict__.items() if k not in self._GL_STATE}
        state["_gl"] = None
        return state

    @property
    def camera_ids(self) -> list[int]:
        """The model's ids of the cameras, in order."""
        return list(self._camera_ids)

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of every frame."""
        return self.height, self.width

    def _ready(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            return
        self._gl = mujoco.GLContext(self.width, self.height)
        self._gl.make_current()
        self._scene = mujoco.MjvScene(self.model, maxgeom=1000)
        self._context = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._pixels = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def _render(self, data: mujoco.MjData, camera_id: int, segment: bool) -> np.ndarray:
        """Render one camera into the pixel buffer; rows come back bottom-up (GL order)."""
        self._camera.fixedcamid = camera_id
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._option,
            self._perturb,
            self._camera,
            mujoco.mjtCatBit.mjCAT_ALL,
            self._scene,
        )
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return self._pixels

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        """RGB frames of both cameras, (n_cameras, H, W, 3) uint8."""
        self._ready()
        out = np.empty((len(self.cameras), self.height, self.width, 3), dtype=np.uint8)
        for k, cam in enumerate(self._camera_ids):
            out[k] = self._render(data, cam, segment=False)[::-1]
        return out

    def labels(self, data: mujoco.MjData) -> np.ndarray:
        """Ground-truth class of every pixel of both cameras, (n_cameras, H, W) uint8."""
        self._ready()
        out = np.empty((len(self.cameras), self.height, self.width), dtype=np.uint8)
        for k, cam in enumerate(self._camera_ids):
            pixels = self._render(data, cam, segment=True)
            # With IDCOLOR each scene geom i is drawn in the colour i + 1 (24 bits, R low);
            # 0 is the background. The table maps that colour to the geom's class.
            scene = self._scene
            table = np.zeros(scene.ngeom + 1, dtype=np.uint8)
            for i in range(scene.ngeom):
                g = scene.geoms[i]
                if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                    table[g.segid + 1] = self._geom_class[g.objid]
            ids = pixels[..., 0].astype(np.int64)
            if scene.ngeom >= 255:
                ids |= pixels[..., 1].astype(np.int64) << 8 | pixels[..., 2].astype(np.int64) << 16
            out[k] = table[np.minimum(ids, scene.ngeom)][::-1]
        return out

    def close(self) -> None:
        """Free the GL context."""
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None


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
