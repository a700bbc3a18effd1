"""Auto-labelled segmentation data: random search states rendered with their exact labels.

Each sample is the two camera views of one search state (the peg pressed onto the top face at
a random offset inside the search range, or dropped into the mouth), rendered with randomized
lighting, object colours and a small camera jitter
(:class:`peg_in_hole.sim.randomize.SceneRandomizer`), together with the per-pixel classes from
the segmentation render of the same state (:mod:`peg_in_hole.vision.render`).

A dataset folder holds ``data.npz`` (``rgb`` (N, n_cam, H, W, 3) uint8, ``labels``
(N, n_cam, H, W) uint8, ``offset_mm`` (N, 3) the tip's true offset from the mouth) and
``manifest.json`` (config, seed, counts, git revision, versions). Both are written to a
temporary file and renamed.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from peg_in_hole.config import as_dict
from peg_in_hole.io import atomic_path, write_json
from peg_in_hole.provenance import provenance
from peg_in_hole.sim.randomize import SceneRandomizer, VisualRandomizationConfig
from peg_in_hole.vision.realism import CameraRealism, CameraRealismConfig
from peg_in_hole.vision.render import CLASSES, SegmentedCameras


def sample_states(
    env: Any, rng: np.random.Generator, config: VisualRandomizationConfig
) -> np.ndarray:
    """Put ``env`` (a SearchEnv) into one random search state; return the tip's offset, mm (3,)."""
    t = env.task
    if rng.uniform() < config.near_mouth:
        offset = rng.uniform(-config.mouth_mm, config.mouth_mm, 2)
    else:
        offset = rng.uniform([-t.range_x_mm, -t.range_y_mm], [t.range_x_mm, t.range_y_mm])
    env.reset(seed=int(rng.integers(2**31)), options={"offset_mm": tuple(offset)})
    if rng.uniform() < config.lifted:  # a lifted peg: the arm straight to a pose above the face
        lift = rng.uniform(0.5, config.lift_mm) * 1e-3
        start = env.mouth + env.hole_rot @ np.array([offset[0] * 1e-3, offset[1] * 1e-3, lift])
        env.controller.reset(env.home(start, seed=env.data.qpos[:6].copy()), start)
    out: np.ndarray = env.offset_mm()
    return out


def make_dataset(
    env: Any,
    n: int,
    out: str | Path,
    seed: int = 0,
    config: VisualRandomizationConfig | None = None,
    env_overrides: dict[str, Any] | None = None,
    progress: bool = True,
    realism: CameraRealismConfig | None = None,
) -> Path:
    """Render ``n`` auto-labelled samples of ``env`` into ``out`` (data.npz, manifest.json).

    ``env`` is a search env built by the caller (``SearchEnv(**{"task.observation":
    "force-position", **env_overrides})`` makes the CLI's); it is reset and stepped here, its
    model's look is put back afterwards, and the caller closes it. ``env_overrides`` are the
    dotted keys it was built with, recorded in the manifest. ``realism``: each sample also
    seen by an imperfect camera (:mod:`peg_in_hole.vision.realism`; its labels stay exact).
    """
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"--n must be an integer >= 1, got {n!r}")
    config = VisualRandomizationConfig() if config is None else config
    cams = SegmentedCameras(env.model)
    look = SceneRandomizer(env.model, config)
    rng = np.random.default_rng(seed)
    h, w = cams.shape
    rgb = np.empty((n, len(cams.cameras), h, w, 3), dtype=np.uint8)
    labels = np.empty((n, len(cams.cameras), h, w), dtype=np.uint8)
    offsets = np.empty((n, 3))
    camera = None
    if realism is not None and realism.active():
        # the look already jitters the camera poses, more than a mounting error would
        image_only = replace(realism, camera_shift_mm=0.0, camera_turn_deg=0.0)
        camera = CameraRealism(env.model, image_only)
    for i in tqdm(range(n), desc="render", unit="sample", disable=not progress):
        offsets[i] = sample_states(env, rng, config)
        look.draw(rng)
        if camera is not None:
            camera.draw(rng)
        rgb[i] = cams.rgb(env.data)
        labels[i] = cams.labels(env.data)
        if camera is not None:
            rgb[i] = camera.apply(rgb[i])
    look.restore()
    cams.close()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    with atomic_path(folder / "data.npz") as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, rgb=rgb, labels=labels, offset_mm=offsets)
    counts = np.bincount(labels.ravel(), minlength=len(CLASSES))
    write_json(
        folder / "manifest.json",
        {
            "n": n,
            "seed": seed,
            "image": [h, w],
            "cameras": list(cams.cameras),
            "classes": list(CLASSES),
            "pixel_share": {
                c: float(k / counts.sum()) for c, k in zip(CLASSES, counts, strict=True)
            },
            "randomization": as_dict(config),
            "camera_realism": None if camera is None or realism is None else as_dict(realism),
            "env_overrides": env_overrides or {},
            **provenance(),
        },
    )
    return folder


def load_dataset(folder: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``rgb`` (N, n_cam, H, W, 3) and ``labels`` (N, n_cam, H, W) of a dataset folder."""
    path = Path(folder) / "data.npz"
    if not path.is_file():
        raise ValueError(f"{folder} holds no data.npz (make one with `peg-in-hole vision dataset`)")
    with np.load(path) as z:
        return z["rgb"], z["labels"]
