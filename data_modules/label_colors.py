"""Colours for class and instance id maps in pictures."""

from __future__ import annotations

import numpy as np
from matplotlib import colormaps


def class_colors(num_classes: int, void_id: int) -> np.ndarray:
    """[K, 3] uint8, one distinct colour per class id, black for void."""
    cmap = colormaps["tab20"]
    extra = colormaps["Set3"]
    colours = [cmap(i % 20)[:3] if i < 20 else extra((i - 20) % 12)[:3] for i in range(num_classes)]
    out = np.round(np.array(colours) * 255).astype(np.uint8)
    out[void_id] = 0
    return out


def instance_colors(ids: np.ndarray) -> np.ndarray:
    """[..., 3] uint8 colours for instance ids [...]: a fixed colour per id, black for 0."""
    h = (ids.astype(np.int64) * 2654435761) & 0xFFFFFF
    rgb = np.stack([(h >> 16) & 255, (h >> 8) & 255, h & 255], axis=-1).astype(np.float64)
    rgb = 60 + rgb * (195 / 255)  # keep away from black, which means "none"
    return np.where((ids > 0)[..., None], rgb, 0).astype(np.uint8)
