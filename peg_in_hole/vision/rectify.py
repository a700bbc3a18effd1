"""Rectifying the search cameras' views onto a measured hole frame.

The search policy learned the views of a level hole. Under a tilted hole its cameras, fixed
in the cell, see the face and the mouth turned, and the policy misreads where the mouth is
(docs/robust-skills.md, "Rectified views"). Once the touch-off has measured the face's plane,
the view a camera would have of the same scene turned level again is known for every point on
that plane: it is the image of the tilted scene from the camera turned with the tilt about the
mouth, and the two images of a plane are related by a homography. :func:`plane_maps` builds
that map per camera: for each pixel of the level view, the ray from the turned camera meets
the measured face at a point, which the real camera sees at a pixel; :func:`rectify` then
reads each mask there (nearest pixel, background outside the view). The mouth and the face
lie on the plane and come out where a level hole would put them; the peg, which stands off
the plane, comes out with the parallax of its height.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

BACKGROUND = 0
"""The class written where the level view looks outside the real camera's frame."""


def plane_maps(
    cameras: list[tuple[NDArray[np.float64], NDArray[np.float64], float]],
    shape: tuple[int, int],
    mouth: NDArray[np.float64],
    turn: NDArray[np.float64],
) -> NDArray[np.int64]:
    """Per camera, the flat source pixel of every pixel of its level view, (n_cameras, H·W),
    −1 where it falls outside the frame.

    ``cameras``: each camera's world position (3,), orientation (3, 3: its axes as columns,
    MuJoCo's ``cam_xmat``; it looks along −z with y up) and vertical field of view (deg);
    ``shape``: (H, W) of its frames, row 0 at the top; ``mouth``: a point of the face (3,);
    ``turn``: the rotation (3, 3) that takes the level hole frame to the measured one (the face's
    normal is ``turn @ e_z``).
    """
    h, w = shape
    rows, cols = np.mgrid[0:h, 0:w]
    normal = turn[:, 2]
    out = np.full((len(cameras), h * w), -1, dtype=np.int64)
    for k, (pos, rot, fovy) in enumerate(cameras):
        f = 0.5 * h / math.tan(math.radians(fovy) / 2)
        ray_cam = np.stack(
            ((cols + 0.5 - w / 2) / f, -(rows + 0.5 - h / 2) / f, -np.ones((h, w))), axis=-1
        ).reshape(-1, 3)
        # the camera turned with the tilt about the mouth sees the tilted scene as the real one
        # would see it level
        turned_pos = mouth + turn @ (pos - mouth)
        rays = ray_cam @ (turn @ rot).T
        along = rays @ normal
        reach = np.divide(
            (mouth - turned_pos) @ normal, along, out=np.full_like(along, -1.0), where=along != 0
        )
        points = turned_pos + reach[:, None] * rays
        seen = (points - pos) @ rot  # in the real camera's axes
        depth = -seen[:, 2]
        ok = (reach > 0) & (depth > 1e-9)
        safe = np.where(ok, depth, 1.0)
        u = np.rint(f * seen[:, 0] / safe + w / 2 - 0.5)
        v = np.rint(-f * seen[:, 1] / safe + h / 2 - 0.5)
        ok &= (u >= 0) & (u < w) & (v >= 0) & (v < h)
        out[k, ok] = (v[ok] * w + u[ok]).astype(np.int64)
    return out


def rectify(masks: NDArray[np.uint8], maps: NDArray[np.int64]) -> NDArray[np.uint8]:
    """``masks`` (n_cameras, H, W) as the level views of :func:`plane_maps` ``maps`` show them."""
    n, h, w = masks.shape
    flat = masks.reshape(n, h * w)
    out = np.full((n, h * w), BACKGROUND, dtype=masks.dtype)
    for k in range(n):
        inside = maps[k] >= 0
        out[k, inside] = flat[k, maps[k, inside]]
    return out.reshape(n, h, w)


def level_masks(
    seen: NDArray[np.uint8], maps: NDArray[np.int64], peg: NDArray[np.bool_], label: int
) -> NDArray[np.uint8]:
    """The masks the policy sees of a tilted hole: ``seen`` (n_cameras, H, W) rectified onto
    the measured face by ``maps``, the peg (class ``label``) where ``peg`` (n_cameras, H, W)
    says the turned cameras see it. The peg stands off the face: where it is comes from its
    known pose, not from the face's homography."""
    out = rectify(seen, maps)
    out[out == label] = BACKGROUND
    out[peg] = label
    return out


__all__ = ["BACKGROUND", "level_masks", "plane_maps", "rectify"]
