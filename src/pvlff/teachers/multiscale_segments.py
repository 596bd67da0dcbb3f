"""Class-agnostic masks from a classical multi-scale segmenter: an offline stand-in for SAM.

Felzenszwalb's graph segmentation at several scales gives over-segmented, nested-ish colour
regions (parts, texture patches, whole surfaces); connected regions between depth edges give
object-level masks. Like SAM's masks they overlap, nest, and change from view to view.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.segmentation import felzenszwalb

from data_modules.scene import Frame
from pvlff.teachers.base import InstanceTeacher, filter_masks


def _label_masks(labels: np.ndarray) -> np.ndarray:
    """[L, H, W] bool, one mask per label of a label map [H, W]."""
    ids = np.unique(labels)
    return labels[None] == ids[:, None, None]


def depth_regions(depth: np.ndarray, relative_step: float) -> np.ndarray:
    """[H, W] labels of the regions left when pixels next to a depth jump of more than
    `relative_step` x depth are removed (label 0 = edge or invalid)."""
    valid = depth > 0
    dx = np.abs(np.diff(depth, axis=1))
    dy = np.abs(np.diff(depth, axis=0))
    edge = np.zeros_like(valid)
    edge[:, 1:] |= dx > relative_step * depth[:, 1:]
    edge[:, :-1] |= dx > relative_step * depth[:, :-1]
    edge[1:] |= dy > relative_step * depth[1:]
    edge[:-1] |= dy > relative_step * depth[:-1]
    labels, _ = ndimage.label(valid & ~edge)
    return labels


class MultiScaleSegmenter(InstanceTeacher):
    def __init__(
        self,
        name: str,
        scales: list[float],
        sigma: float,
        min_size: int,
        depth_step: float | None,
        min_area: int,
        max_iou: float,
    ):
        self.name = name
        self.scales = scales
        self.sigma = sigma
        self.min_size = min_size
        self.depth_step = depth_step
        self.min_area = min_area
        self.max_iou = max_iou

    def __call__(self, frame: Frame) -> np.ndarray:
        # coarse first, so that near-duplicates keep the larger-scale version
        groups = [
            _label_masks(felzenszwalb(frame.rgb, scale=s, sigma=self.sigma, min_size=self.min_size))
            for s in sorted(self.scales, reverse=True)
        ]
        if self.depth_step is not None:
            regions = depth_regions(frame.depth, self.depth_step)
            groups.insert(0, _label_masks(regions)[1:] if regions.max() > 0 else _label_masks(regions)[:0])
        return filter_masks(np.concatenate(groups), self.min_area, self.max_iou)
