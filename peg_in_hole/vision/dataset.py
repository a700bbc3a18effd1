"""Auto-labelled segmentation data: random search states rendered with their exact labels.

Each sample is the two camera views of one search state (the peg pressed onto the top face at
a random offset inside the search range, or dropped into the mouth), rendered with randomized
lighting, object colours and a small camera jitter, together with the per-pixel classes from
the segmentation render of the same state (:mod:`peg_in_hole.vision.render`).

A dataset folder holds ``data.npz`` (``rgb`` (N, n_cam, H, W, 3) uint8, ``labels``
(N, n_cam, H, W) uint8, ``offset_mm`` (N, 3) the tip's true offset from the mouth) and
``manifest.json`` (config, seed, counts, git revision, versions). Both are written to a
temporary file and renamed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from peg_in_hole.config import as_dict
from peg_in_hole.io import atomic_path, write_json
from peg_in_hole.provenance import provenance


@dataclass(frozen=True)
class RandomizationConfig:
    """How much each rendered sample differs from the nominal scene."""

    light_intensity: tuple[float, float] = (0.35, 1.0)
    """Range of the scene light's diffuse intensity (grey level, 0–1)."""
    ambient: tuple[float, float] = (0.05, 0.35)
    """Range of the headlight's ambient level."""
    light_tilt_deg: float = 35.0
    """Largest tilt of the scene light's direction from straight down, degrees."""
    colour_jitter: float = 0.25
    """Largest change of each RGB channel of every object's colour (0–1 scale)."""
    camera_shift_mm: float = 3.0
    """Standard deviation of each camera's position jitter, mm."""
    camera_turn_deg: float = 1.0
    """Standard deviation of each camera's orientation jitter about each axis, degrees."""
    near_mouth: float = 0.2
    """Fraction of samples started within ``mouth_mm`` of the hole (dropped into the mouth)."""
    mouth_mm: float = 1.5
    """Offset range of the near-mouth samples, mm."""
    lift_mm: float = 4.0
    """Largest start gap above the face of a sample (a lifted peg), mm; the rest are pressed on."""
    lifted: float = 0.2
    """Fraction of samples with the peg lifted off the face instead of pressed on."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("light_intensity", "ambient"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi <= 1):
                raise ValueError(
                    f"randomization.{name} must be 0 <= low <= high <= 1, got {(lo, hi)!r}"
                )
        for name in ("near_mouth", "lifted"):
            v = getattr(self, name)
            if not (0 <= v <= 1):
                raise ValueError(f"randomization.{name} must be in [0, 1], got {v!r}")
        for name in (
            "light_tilt_deg",
            "colour_jitter",
            "camera_shift_mm",
            "camera_turn_deg",
            "mouth_mm",
            "lift_mm",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"randomization.{name} must be a finite number >= 0, got {v!r}")


class SceneRandomizer:
    """Draws a look for a model and puts the nominal one back; edits the model in place."""

    def __init__(self, model: mujoco.MjModel, config: RandomizationConfig) -> None:
        config.validate()
        self.model, self.config = model, config
        self._saved = {
            "geom_rgba": model.geom_rgba.copy(),
            "light_diffuse": model.light_diffuse.copy(),
            "light_dir": model.light_dir.copy(),
            "cam_pos": model.cam_pos.copy(),
            "cam_quat": model.cam_quat.copy(),
            "ambient": model.vis.headlight.ambient.copy(),
        }

    def restore(self) -> None:
        """The nominal look."""
        m, s = self.model, self._saved
        m.geom_rgba[:] = s["geom_rgba"]
        m.light_diffuse[:] = s["light_diffuse"]
        m.light_dir[:] = s["light_dir"]
        m.cam_pos[:] = s["cam_pos"]
        m.cam_quat[:] = s["cam_quat"]
        m.vis.headlight.ambient[:] = s["ambient"]

    def draw(self, rng: np.random.Generator) -> None:
        """A random look: light, colours (one draw per body, so an object stays one colour),
        camera poses."""
        self.restore()
        m, c, s = self.model, self.config, self._saved
        m.light_diffuse[:] = rng.uniform(*c.light_intensity, size=(m.nlight, 1))
        tilt = math.radians(c.light_tilt_deg) * math.sqrt(rng.uniform())
        azimuth = rng.uniform(0, 2 * math.pi)
        m.light_dir[:] = [
            math.sin(tilt) * math.cos(azimuth),
            math.sin(tilt) * math.sin(azimuth),
            -math.cos(tilt),
        ]
        m.vis.headlight.ambient[:] = rng.uniform(*c.ambient)
        shift = {
            body: rng.uniform(-c.colour_jitter, c.colour_jitter, 3)
            for body in set(m.geom_bodyid.tolist())
        }
        for g in range(m.ngeom):
            m.geom_rgba[g, :3] = np.clip(
                s["geom_rgba"][g, :3] + shift[int(m.geom_bodyid[g])], 0.02, 0.98
            )
        m.cam_pos[:] = s["cam_pos"] + rng.normal(0, c.camera_shift_mm * 1e-3, s["cam_pos"].shape)
        for k in range(m.ncam):
            turn = rng.normal(0, math.radians(c.camera_turn_deg), 3)
            dq = np.zeros(4)
            mujoco.mju_axisAngle2Quat(
                dq, turn / (np.linalg.norm(turn) + 1e-12), float(np.linalg.norm(turn))
            )
            out = np.zeros(4)
            mujoco.mju_mulQuat(out, s["cam_quat"][k], dq)
            m.cam_quat[k] = out


def sample_states(env: Any, rng: np.random.Generator, config: RandomizationConfig) -> np.ndarray:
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
    n: int,
    out: str | Path,
    seed: int = 0,
    config: RandomizationConfig | None = None,
    env_overrides: dict[str, Any] | None = None,
    progress: bool = True,
) -> Path:
    """Render ``n`` auto-labelled samples into ``out`` (data.npz, manifest.json)."""
    from tqdm import tqdm

    from peg_in_hole.envs.search import SearchEnv
    from peg_in_hole.vision.render import CLASSES, SegmentedCameras

    if not isinstance(n, int) or n < 1:
        raise ValueError(f"--n must be an integer >= 1, got {n!r}")
    config = RandomizationConfig() if config is None else config
    env = SearchEnv(**{"task.observation": "force-position", **(env_overrides or {})})
    cams = SegmentedCameras(env.model)
    look = SceneRandomizer(env.model, config)
    rng = np.random.default_rng(seed)
    h, w = cams.shape
    rgb = np.empty((n, len(cams.cameras), h, w, 3), dtype=np.uint8)
    labels = np.empty((n, len(cams.cameras), h, w), dtype=np.uint8)
    offsets = np.empty((n, 3))
    for i in tqdm(range(n), desc="render", unit="sample", disable=not progress):
        offsets[i] = sample_states(env, rng, config)
        look.draw(rng)
        rgb[i] = cams.rgb(env.data)
        labels[i] = cams.labels(env.data)
    look.restore()
    cams.close()
    env.close()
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
