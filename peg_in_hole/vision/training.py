"""Training and scoring the U-Net on auto-labelled renders.

Scores follow the paper's Table (§4.1): pixel accuracy over all pixels, and per class IoU,
precision, recall, F1 and Dice from the confusion matrix of the held-out frames (for one class
F1 and Dice are the same number; both are printed because the paper prints both).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from peg_in_hole.provenance import provenance
from peg_in_hole.vision.dataset import load_dataset
from peg_in_hole.vision.render import CLASSES
from peg_in_hole.vision.unet import UNet, UNetConfig, load_weights, save_weights, to_input

PAPER_SCORES = {
    "accuracy": 0.9946,
    "iou": 0.9063,
    "precision": 0.9371,
    "f1": 0.9509,
    "dice": 0.9509,
}
"""The paper's U-Net scores (§4.1)."""


@dataclass(frozen=True)
class VisionTrainConfig:
    """One U-Net training run."""

    epochs: int = 25
    """Passes over the training frames."""
    batch: int = 32
    """Frames per step."""
    lr: float = 3e-3
    """Adam learning rate (cosine-decayed to zero)."""
    width: int = 8
    """U-Net channels of the first level (8 keeps two 64-pixel frames within the perception
    budget on one core: benchmarks/search_step.py)."""
    depth: int = 3
    """U-Net levels."""
    val_fraction: float = 0.1
    """Share of the samples held out for validation (chosen by the seed)."""
    seed: int = 0
    """Seed of the split, the initial weights and the batch order."""
    threads: int = 0
    """Torch threads; 0 keeps the default."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        for name in ("epochs", "batch", "width", "depth"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        if not (0 < self.val_fraction < 1):
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction!r}")


def confusion(truth: np.ndarray, predicted: np.ndarray, classes: int = len(CLASSES)) -> np.ndarray:
    """(classes, classes) pixel counts, row = true class, column = predicted class."""
    idx = truth.astype(np.int64).ravel() * classes + predicted.astype(np.int64).ravel()
    return np.bincount(idx, minlength=classes * classes).reshape(classes, classes)


def scores(matrix: np.ndarray) -> dict[str, Any]:
    """Pixel accuracy and per-class IoU, precision, recall, F1, Dice; means over peg and hole."""
    tp = np.diag(matrix).astype(float)
    fp = matrix.sum(axis=0) - tp
    fn = matrix.sum(axis=1) - tp

    absent = (tp + fp + fn) == 0  # a class in neither truth nor prediction scores perfectly

    def ratio(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        out: np.ndarray = np.divide(a, b, out=np.zeros_like(a), where=b > 0)
        out[absent] = 1.0
        return out

    per = {
        "iou": ratio(tp, tp + fp + fn),
        "precision": ratio(tp, tp + fp),
        "recall": ratio(tp, tp + fn),
        "f1": ratio(2 * tp, 2 * tp + fp + fn),
    }
    per["dice"] = per["f1"]
    objects = [CLASSES.index("peg"), CLASSES.index("hole")]
    return {
        "accuracy": float(tp.sum() / matrix.sum()),
        "per_class": {c: {k: float(v[i]) for k, v in per.items()} for i, c in enumerate(CLASSES)},
        **{k: float(np.mean(v[objects])) for k, v in per.items()},
    }


def _split(n: int, cfg: VisionTrainConfig) -> tuple[np.ndarray, np.ndarray]:
    order = np.random.default_rng(cfg.seed).permutation(n)
    n_val = max(1, round(cfg.val_fraction * n))
    return order[n_val:], order[:n_val]


def predict(net: Any, rgb: np.ndarray, batch: int = 256) -> np.ndarray:
    """Classes of frames (..., H, W, 3) uint8 → (..., H, W) uint8, in batches."""
    frames = rgb.reshape(-1, *rgb.shape[-3:])
    out = np.empty(frames.shape[:-1], dtype=np.uint8)
    net.eval()
    with torch.inference_mode():
        for i in range(0, len(frames), batch):
            out[i : i + batch] = net(to_input(frames[i : i + batch])).argmax(1).numpy()
    return out.reshape(rgb.shape[:-1])


def train_unet(
    data: str | Path, out: str | Path, cfg: VisionTrainConfig | None = None, progress: bool = True
) -> dict[str, Any]:
    """Train on a dataset folder; write ``out`` (weights with their config, data and scores)."""
    cfg = VisionTrainConfig() if cfg is None else cfg
    cfg.validate()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rgb, labels = load_dataset(data)
    train_idx, val_idx = _split(len(rgb), cfg)
    x = rgb[train_idx].reshape(-1, *rgb.shape[-3:])  # every camera view is one frame
    y = labels[train_idx].reshape(-1, *labels.shape[-2:])
    net = UNet(UNetConfig(width=cfg.width, depth=cfg.depth))
    steps_per_epoch = math.ceil(len(x) / cfg.batch)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.epochs * steps_per_epoch
    )
    # Class weights against the imbalance (the peg covers a few % of the pixels).
    share = np.bincount(y.ravel(), minlength=len(CLASSES)) / y.size
    weight = torch.tensor((1.0 / np.maximum(share, 1e-3)) ** 0.5, dtype=torch.float32)
    loss_fn = torch.nn.CrossEntropyLoss(weight=weight / weight.mean())
    rng = np.random.default_rng(cfg.seed)
    start = time.perf_counter()
    history = []
    bar = tqdm(range(cfg.epochs), desc="train unet", unit="epoch", disable=not progress)
    for epoch in bar:
        net.train()
        order = rng.permutation(len(x))
        total = 0.0
        for i in range(0, len(x), cfg.batch):
            b = order[i : i + cfg.batch]
            frames = x[b]
            if rng.uniform() < 0.5:  # mirror augmentation: the scene is left-right symmetric
                frames, target = frames[:, :, ::-1], y[b][:, :, ::-1]
            else:
                target = y[b]
            scores_t = net(to_input(frames))
            loss = loss_fn(scores_t, torch.from_numpy(np.ascontiguousarray(target)).long())
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(b)
        val = scores(confusion(labels[val_idx], predict(net, rgb[val_idx])))
        history.append({"epoch": epoch + 1, "loss": total / len(x), "val_iou": val["iou"]})
        bar.set_postfix(loss=f"{total / len(x):.4f}", val_iou=f"{val['iou']:.4f}")
    wall = time.perf_counter() - start
    result = {
        "config": asdict(cfg),
        "data": str(data),
        "train_samples": len(train_idx),
        "val_samples": len(val_idx),
        "validation": val,
        "history": history,
        "wall_time_s": wall,
        **provenance(),
    }
    save_weights(net, out, result)
    return result


def evaluate_unet(weights: str | Path | None, data: str | Path, batch: int = 256) -> dict[str, Any]:
    """Scores of a weights file (default: shipped) on every sample of a dataset folder."""
    net, _ = load_weights(weights)
    rgb, labels = load_dataset(data)
    return {
        "samples": len(rgb),
        "frames": int(np.prod(rgb.shape[:2])),
        **scores(confusion(labels, predict(net, rgb, batch))),
    }


def format_scores(result: dict[str, Any]) -> str:
    """Our scores beside the paper's, as a Markdown table (%, means over peg and hole)."""
    lines = ["| metric | ours | paper | peg | hole |", "|---|---|---|---|---|"]
    for key in ("accuracy", "iou", "precision", "f1", "dice"):
        ours = 100 * result[key]
        peg = "–" if key == "accuracy" else f"{100 * result['per_class']['peg'][key]:.2f}"
        hole = "–" if key == "accuracy" else f"{100 * result['per_class']['hole'][key]:.2f}"
        lines.append(f"| {key} | {ours:.2f} | {100 * PAPER_SCORES[key]:.2f} | {peg} | {hole} |")
    return "\n".join(lines)
