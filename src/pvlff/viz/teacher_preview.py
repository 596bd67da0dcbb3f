"""A PNG per teacher cache entry: a few frames with what the teacher made of them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from data_modules.label_colors import class_colors
from data_modules.scene import Scene
from pvlff.teachers.base import FeatureTeacher
from pvlff.viz.features import mask_overlay, pca_basis, pca_rgb
from pvlff.viz.figure import Picture, picture_grid, save_figure


def upsample(features: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Bilinear resize of features [h, w, C] to [H, W, C] float32."""
    x = torch.from_numpy(np.asarray(features, dtype=np.float32)).permute(2, 0, 1)[None]
    return F.interpolate(x, size=size, mode="bilinear", align_corners=False)[0].permute(1, 2, 0).numpy()


def _panels_features(scene: Scene, outputs: dict[int, np.ndarray], teacher: FeatureTeacher):
    basis = pca_basis(np.stack(list(outputs.values())), max_samples=20000, seed=0)
    labelled = teacher.has_text and scene.classes is not None
    if labelled:
        names = [n for i, n in enumerate(scene.classes.names) if i != scene.classes.void_id]
        ids = np.array([i for i in range(len(scene.classes)) if i != scene.classes.void_id])
        prompts = teacher.encode_text(names)
        palette = class_colors(len(scene.classes), scene.classes.void_id)
    for index, feats in outputs.items():
        row = [
            Picture(scene.rgb[index], f"frame {scene.frame_ids[index]}"),
            Picture(pca_rgb(feats, basis), f"PCA of {feats.shape}"),
        ]
        if labelled:
            up = upsample(feats, scene.image_size)
            pred = ids[(up @ prompts.T).argmax(-1)]
            row.append(Picture(palette[pred], "argmax over class prompts"))
            if scene.semantic is not None:
                row.append(Picture(palette[scene.semantic[index]], "ground truth"))
        yield row


def _panels_masks(scene: Scene, outputs: dict[int, np.ndarray]):
    for index, masks in outputs.items():
        depth = masks.sum(0)
        yield [
            Picture(scene.rgb[index], f"frame {scene.frame_ids[index]}"),
            Picture(mask_overlay(scene.rgb[index], masks, alpha=0.7), f"{len(masks)} masks"),
            Picture(depth, "masks per pixel (nesting)", cmap="viridis", colorbar=True),
        ]


def write_teacher_preview(scene: Scene, kind: str, outputs: dict[int, np.ndarray], teacher, path: Path) -> None:
    """`outputs`: frame index -> the teacher's output for it ([h, w, C] features or [M, H, W] masks)."""
    rows = list(_panels_features(scene, outputs, teacher) if kind == "features" else _panels_masks(scene, outputs))
    fig = picture_grid(rows, f"{scene.name}: teacher {teacher.name} ({kind})", cell=(3.0, 2.4))
    save_figure(fig, path, dpi=100)
