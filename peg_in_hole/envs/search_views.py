"""What the search policy sees: the two cameras' class masks, as the mask source gives them,
registered on the peg (``task.camera_registration``) and rectified onto the measured face
(``task.view_rectification``)."""

from __future__ import annotations

import contextlib
from typing import Any

import mujoco
import numpy as np

from peg_in_hole.envs.search_config import SearchTaskConfig
from peg_in_hole.vision.realism import REALISTIC, CameraRealism
from peg_in_hole.vision.rectify import level_masks, plane_maps
from peg_in_hole.vision.registration import peg_shift, shift_masks
from peg_in_hole.vision.render import PEG, SegmentedCameras


class SearchViews:
    """The search cameras of ``model`` and the masks made of their frames, per ``task``."""

    def __init__(self, model: mujoco.MjModel, task: SearchTaskConfig) -> None:
        self.model = model
        self.cameras = SegmentedCameras(model)
        h, w = self.cameras.shape
        self.shape = (len(self.cameras.cameras), h, w)
        """The masks' shape, (n_cameras, H, W)."""
        self.realism = CameraRealism(model, REALISTIC) if task.camera_realism else None
        self._segmenter: Any = None
        if task.masks == "unet":  # the U-Net as the robot runs it: its graph on ONNX Runtime
            from peg_in_hole.vision.unet import SHIPPED_REALISM
            from peg_in_hole.vision.unet_onnx import OnnxSegmenter

            default = SHIPPED_REALISM if task.camera_realism else None
            self._segmenter = OnnxSegmenter.load(task.unet_weights or default)
        self.image_shift: np.ndarray | None = None
        """Each camera's registered view offset this episode, whole pixels (n_cameras, 2)."""
        # view rectification's, per episode: the level views' maps, and the poses of the
        # cameras turned with the measured tilt
        self._level_maps: np.ndarray | None = None
        self._turned_poses: tuple[np.ndarray, np.ndarray] | None = None

    def start(
        self,
        data: mujoco.MjData,
        register: bool,
        level: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        """At an episode's start: register the views on the peg if ``register``; rectify them
        onto the measured face if ``level`` (the mouth, world m, and the turn from the believed
        level frame to the measured one) is given."""
        self.image_shift = self._register(data) if register else None
        self._level_maps = self._turned_poses = None
        if level is not None:
            self._level_maps, self._turned_poses = self._level_view(data, *level)

    def masks(self, data: mujoco.MjData) -> np.ndarray:
        """The per-pixel classes the policy sees now, (n_cameras, H, W) uint8."""
        seen = self.seen(data)
        if self.image_shift is not None:
            seen = shift_masks(seen, self.image_shift)
        view = self.level_view(data)
        if view is not None:
            seen = level_masks(seen, *view, PEG)
        return seen

    def level_view(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray] | None:
        """This episode's rectification onto the measured face, now: the level views' maps
        (n_cameras, H·W) and where the turned cameras see the peg (n_cameras, H, W) bool; None
        when the views are not rectified (:func:`~peg_in_hole.vision.rectify.level_masks`)."""
        if self._level_maps is None:
            return None
        return self._level_maps, self._turned_labels(data) == PEG

    def seen(self, data: mujoco.MjData) -> np.ndarray:
        """The masks as the cameras give them (before any registration)."""
        if self._segmenter is not None:
            rgb = self.cameras.rgb(data)
            if self.realism is not None:
                rgb = self.realism.apply(rgb)
            labels: np.ndarray = self._segmenter.predict(rgb)
            return labels
        truth: np.ndarray = self.cameras.labels(data)
        return truth

    def _turned_labels(self, data: mujoco.MjData) -> np.ndarray:
        """The model's classes as the calibrated cameras turned with the measured tilt about
        the mouth see them (the scene as a level hole would show it)."""
        assert self._turned_poses is not None
        model, ids = self.model, self.cameras.camera_ids
        drawn = model.cam_pos[ids].copy(), model.cam_quat[ids].copy()
        model.cam_pos[ids], model.cam_quat[ids] = self._turned_poses
        mujoco.mj_camlight(model, data)
        try:
            labels: np.ndarray = self.cameras.labels(data)
        finally:
            model.cam_pos[ids], model.cam_quat[ids] = drawn
            mujoco.mj_camlight(model, data)
        return labels

    def _register(self, data: mujoco.MjData) -> np.ndarray:
        """Each camera's view offset, whole pixels (n_cameras, 2): the peg as a calibrated
        camera would show it at its pose now against the peg as the camera shows it."""
        seen = self.seen(data)
        if self.realism is None:
            expected = self.cameras.labels(data)
        else:
            with self.realism.calibrated(data):
                expected = self.cameras.labels(data)
        return peg_shift(seen, expected)

    def _level_view(
        self, data: mujoco.MjData, mouth: np.ndarray, turn: np.ndarray
    ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """For the calibrated cameras and the turn from the believed level frame to the
        measured one: :func:`~peg_in_hole.vision.rectify.plane_maps` onto the measured face,
        and the cameras' model poses (positions, quaternions) turned with it about the mouth."""
        model, ids = self.model, self.cameras.camera_ids
        with self.realism.calibrated(data) if self.realism else contextlib.nullcontext():
            cams = [
                (data.cam_xpos[i].copy(), data.cam_xmat[i].reshape(3, 3).copy(), fovy)
                for i, fovy in zip(ids, model.cam_fovy[ids], strict=True)
            ]
            pos, quat = model.cam_pos[ids].copy(), model.cam_quat[ids].copy()
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, turn.flatten())
        turned_quat = np.empty_like(quat)
        for k in range(len(ids)):
            mujoco.mju_mulQuat(turned_quat[k], q, quat[k])
        turned_pos = mouth + (pos - mouth) @ turn.T
        maps = plane_maps(cams, self.cameras.shape, mouth, turn)
        return maps, (turned_pos, turned_quat)

    def close(self) -> None:
        """Free the renderers."""
        self.cameras.close()


__all__ = ["SearchViews"]
