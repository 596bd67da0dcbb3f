"""The 2D teachers alone on the evaluated views: the baseline a 3D field must beat."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from data_modules.scene import Scene
from data_modules.teacher_cache import FeatureCache, MaskCache
from pvlff.inference.panoptic import PanopticPrediction
from pvlff.inference.prompts import Prompts


def teacher_segments(masks: MaskCache, frames: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """Instance ids [V, H, W]: each pixel in the smallest teacher mask that holds it (0: none);
    ids are per frame only, as a 2D teacher knows nothing of other views."""
    segments = np.zeros((len(frames), *image_size), np.int64)
    next_id = 1
    for i, f in enumerate(frames):
        m = masks.frame(int(f))
        order = np.argsort(-m.reshape(len(m), -1).sum(1))  # large first, so the smallest mask wins
        for k in order:
            segments[i][m[k]] = next_id + k
        next_id += len(m)
    return segments


def nearest_cells(feats: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """Teacher features [h, w, C] at every pixel [H, W, C], each pixel reading its nearest cell
    (as the training rays read them)."""
    h, w = image_size
    rows = np.minimum(((np.arange(h) + 0.5) * feats.shape[0] / h).astype(int), feats.shape[0] - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * feats.shape[1] / w).astype(int), feats.shape[1] - 1)
    return np.asarray(feats[rows][:, cols], np.float32)


def teacher_similarity(features: FeatureCache, frames: np.ndarray, image_size: tuple[int, int], prompts: Prompts):
    """Prompt similarities [V, H, W, P] of the teacher's features, each pixel reading its nearest
    teacher cell."""
    return np.stack([prompts.classify(nearest_cells(features.frame(int(f)), image_size))[1] for f in frames])


def teacher_prediction(
    scene: Scene,
    frames: np.ndarray,
    features: FeatureCache | None,
    masks: MaskCache | None,
    prompts: Prompts | None,
    labels: Callable[[np.ndarray | None, np.ndarray | None], PanopticPrediction],
) -> PanopticPrediction:
    """The teachers' semantics and masks on `frames`, labelled by `labels(similarity [V, H, W, P],
    segments [V, H, W])` (the field's own denoising)."""
    segments = teacher_segments(masks, frames, scene.image_size) if masks is not None else None
    usable = features is not None and prompts is not None
    similarity = teacher_similarity(features, frames, scene.image_size, prompts) if usable else None
    return labels(similarity, segments)
