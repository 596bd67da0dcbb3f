"""Pictures of features and masks: PCA colourings and mask overlays."""

from __future__ import annotations

import numpy as np

from data_modules.label_colors import instance_colors


def pca_basis(features: np.ndarray, max_samples: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit a 3-component PCA on features [..., C]: mean [C], components [C, 3] and the
    1st/99th percentiles [2, 3] of the projections, for `pca_rgb`."""
    flat = features.reshape(-1, features.shape[-1]).astype(np.float64)
    rng = np.random.default_rng(seed)
    sample = flat[rng.choice(len(flat), min(max_samples, len(flat)), replace=False)]
    mean = sample.mean(0)
    _, _, vt = np.linalg.svd(sample - mean, full_matrices=False)
    comps = vt[:3].T
    proj = (sample - mean) @ comps
    return mean, comps, np.percentile(proj, [1, 99], axis=0)


def pca_rgb(features: np.ndarray, basis: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """[..., 3] uint8 colouring of features [..., C] by a basis from `pca_basis`."""
    mean, comps, (lo, hi) = basis
    proj = (features.astype(np.float64) - mean) @ comps
    return np.round(np.clip((proj - lo) / np.maximum(hi - lo, 1e-8), 0, 1) * 255).astype(np.uint8)


def mask_overlay(rgb: np.ndarray, masks: np.ndarray, alpha: float) -> np.ndarray:
    """[H, W, 3] uint8: each mask [M, H, W] painted in its own colour over `rgb`, larger masks
    first so the finest segments show on top."""
    order = np.argsort(-masks.reshape(len(masks), -1).sum(1))
    paint = np.zeros_like(rgb)
    covered = np.zeros(rgb.shape[:2], bool)
    colours = instance_colors(np.arange(1, len(masks) + 1))
    for rank, m in enumerate(order):
        paint[masks[m]] = colours[rank]
        covered |= masks[m]
    out = rgb.astype(np.float64)
    out[covered] = (1 - alpha) * out[covered] + alpha * paint[covered]
    return out.round().astype(np.uint8)
