"""Class-agnostic masks from colour, depth and surface normals, reading no ground truth: the mask
teacher for real captures without SAM weights.

A frame is over-segmented into superpixels (Felzenszwalb on colour), then superpixels are merged
along the borders where the surface goes on: no depth jump across the border, and the two sides
flat with each other or meeting convexly (a box's faces), never concavely (an object standing on
the floor or against a wall meets it in a concave edge; Stein et al.'s LCCP). Merging in stages,
from strict to lenient, gives nested masks from parts to objects: `part_angle` joins only the
superpixels of one smooth surface, then the convex and flat junctions up to `object_angle` make
objects. Large regions (walls, floors) come out as masks too, as SAM gives them.
"""

from __future__ import annotations

import numpy as np
from skimage.segmentation import felzenszwalb

from data_modules.camera import backproject, fill_holes, surface_normals
from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher, filter_masks
from pvlff.teachers.multiscale_segments import depth_regions as depth_edge_regions


def region_stats(labels: np.ndarray, values: np.ndarray) -> np.ndarray:
    """[R, C] mean of `values` [H, W, C] over each label 0..R-1 of `labels` [H, W]."""
    flat = labels.ravel()
    count = np.bincount(flat, minlength=labels.max() + 1).astype(np.float64)
    sums = np.stack(
        [np.bincount(flat, values[..., c].ravel(), minlength=len(count)) for c in range(values.shape[-1])], 1
    )
    return sums / np.maximum(count, 1)[:, None]


def borders(labels: np.ndarray, depth: np.ndarray, depth_step: float) -> tuple[np.ndarray, np.ndarray]:
    """The adjacent region pairs [E, 2] (i < j) of a label map and whether each border is depth
    continuous [E] (most of its pixel pairs within `depth_step` x depth of each other)."""
    pairs, steps = [], []
    for a, b, da, db in (
        (labels[:, :-1], labels[:, 1:], depth[:, :-1], depth[:, 1:]),
        (labels[:-1], labels[1:], depth[:-1], depth[1:]),
    ):
        cross = a != b
        pairs.append(np.sort(np.stack([a[cross], b[cross]], 1), axis=1))
        near = np.minimum(da[cross], db[cross])
        steps.append(np.abs(da[cross] - db[cross]) <= depth_step * np.maximum(near, 1e-6))
    pairs, steps = np.concatenate(pairs), np.concatenate(steps)
    unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    continuous = np.bincount(inverse, steps) / np.bincount(inverse) > 0.5
    return unique, continuous


def depth_region_masks(depth: np.ndarray, relative_step: float) -> list[np.ndarray]:
    """One mask per connected region between depth jumps (free-standing objects, whole)."""
    regions = depth_edge_regions(depth, relative_step)
    return [regions == r for r in np.unique(regions) if r > 0]


class UnionFind:
    def __init__(self, n: int):
        self.parent = np.arange(n)

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, i: int, j: int) -> None:
        self.parent[self.find(i)] = self.find(j)

    def labels(self) -> np.ndarray:
        return np.array([self.find(i) for i in range(len(self.parent))])


STAGES = ("superpixels", "parts", "objects")  # the masks of each merging stage, fine to coarse


class RgbdSegmenter(InstanceTeacher):
    def __init__(
        self,
        name: str,
        scales: list[float],
        sigma: float,
        min_size: int,
        depth_step: float,
        depth_regions: float | None,
        part_angle: float,
        object_angle: float,
        convex_tolerance: float,
        min_area: int,
        max_iou: float,
        stages: list[str],
        holes: str,
    ):
        unknown = sorted(set(stages) - set(STAGES))
        if unknown or not stages:
            raise ValueError(f"teacher.instance.stages: {unknown or 'none given'}; choose from {list(STAGES)}")
        self.stages = set(stages)
        self.name, self.scales, self.sigma, self.min_size = name, sorted(scales, reverse=True), sigma, min_size
        self.depth_step, self.depth_regions = depth_step, depth_regions
        if holes not in ("fill", "keep"):
            raise ValueError(f"teacher.instance.holes must be fill or keep, got {holes!r}")
        self.holes = holes
        self.part_angle, self.object_angle = part_angle, object_angle
        self.convex_tolerance, self.min_area, self.max_iou = convex_tolerance, min_area, max_iou
        self._scene: Scene | None = None

    def prepare(self, scene: Scene) -> None:
        if not scene.depth.any():
            raise ValueError(
                f"scene {scene.name!r} has no depth: the RGB-D segmenter needs it; use teacher/instance=multiscale"
            )
        self._scene = scene

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._scene is None:
            raise RuntimeError("RgbdSegmenter.prepare(scene) must be called before the first frame")
        scene = self._scene
        valid = frame.depth > 0
        # a sensor's holes (missing returns, shadows) would cut every border and region they touch:
        # with `holes: fill` the geometry reads the nearest measure there, and the masks leave them out
        depth = fill_holes(frame.depth) if self.holes == "fill" else frame.depth
        measured = depth > 0
        points = backproject(depth, scene.intrinsics, scene.ray_transform, scene.poses[frame.index])
        normals = surface_normals(points, measured, scene.poses[frame.index][:3, 3])
        masks = [] if self.depth_regions is None else depth_region_masks(depth, self.depth_regions)
        for scale in self.scales:  # coarse first, so that near-duplicates keep the larger-scale version
            regions = felzenszwalb(frame.rgb, scale=scale, sigma=self.sigma, min_size=self.min_size)
            masks.extend(self._merged(regions, points, normals, depth))
        masks = [m & valid for m in masks]
        return filter_masks(np.stack(masks), self.min_area, self.max_iou)

    def _merged(self, regions, points, normals, depth) -> list[np.ndarray]:
        """The superpixels [H, W] labels, then their unions along surface-continuing borders:
        smooth surfaces (parts), then their flat and convex junctions (objects)."""
        centre = region_stats(regions, points)  # [R, 3]
        normal = region_stats(regions, normals)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        pairs, continuous = borders(regions, depth, self.depth_step)
        i, j = pairs[:, 0], pairs[:, 1]
        angle = np.degrees(np.arccos(np.clip((normal[i] * normal[j]).sum(1), -1, 1)))
        # convex where each side's normal points away from the other side (LCCP's criterion)
        towards = centre[i] - centre[j]
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-12)
        convex = ((normal[i] - normal[j]) * towards).sum(1) > -self.convex_tolerance
        masks = [regions == r for r in np.unique(regions)] if "superpixels" in self.stages else []
        forest = UnionFind(regions.max() + 1)
        flat = angle < self.part_angle
        for stage, limit, allowed in (("parts", self.part_angle, flat), ("objects", self.object_angle, convex | flat)):
            joined = continuous & (angle < limit) & allowed  # [E] bool: a mask over the pairs
            for a, b in pairs[joined]:
                forest.union(int(a), int(b))
            if stage in self.stages:
                merged = forest.labels()[regions]
                masks.extend(merged == m for m in np.unique(merged))
        return masks
