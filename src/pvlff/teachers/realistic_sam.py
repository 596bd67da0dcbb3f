"""A realistic SAM stand-in: a STAND-IN for Segment Anything's automatic masks on scenes with
ground truth, made to err as SAM does on real rooms (benchmarks/stand_in_teachers.py calibrates
it against the published behaviour), with errors that ignore GT boundaries:

- per object and view, a granularity: the whole object, its parts (colour regions inside it),
  or both; small objects missed more often;
- masks that leak into a touching neighbour across a low-contrast border, holes, and touching
  objects merged into one mask that replaces their own;
- masks on stuff, textures, shadows and clutter (colour regions of walls, floors and unlabelled
  objects) and spurious fragments that straddle borders;
- boundaries grown or shrunk by a pixel.

Each decision about an object is drawn per (object, camera cell): views taken from nearby repeat
it, as SAM repeats its errors on a similar image; leaks and holes are regions fixed to the
surface. It reads the GT to make its errors and cannot run on a scene without labels.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.segmentation import felzenszwalb

from data_modules.camera import backproject
from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher, filter_masks, jitter_mask, require_ground_truth
from pvlff.teachers.surface_noise import cell_uniform, smooth_noise

# decision streams of an object, each its own draw
MISS, GRANULARITY, LEAK, HOLE, MERGE = range(5)


class RealisticSam(InstanceTeacher):
    def __init__(
        self,
        name: str,
        seed: int,
        camera_cell: float,
        miss_probability: float,
        small_area: int,
        small_miss_probability: float,
        parts_probability: float,
        parts_only_probability: float,
        part_scale: float,
        part_min_area: int,
        leak_probability: float,
        leak_contrast: float,
        leak_pixels: int,
        hole_probability: float,
        hole_scale: float,
        merge_probability: float,
        region_scale: float,
        region_probability: float,
        fragment_probability: float,
        jitter_pixels: int,
        min_area: int,
        max_iou: float,
    ):
        self.name, self.seed, self.camera_cell = name, seed, camera_cell
        self.miss_probability, self.small_area = miss_probability, small_area
        self.small_miss_probability = small_miss_probability
        self.parts_probability, self.parts_only_probability = parts_probability, parts_only_probability
        self.part_scale, self.part_min_area = part_scale, part_min_area
        self.leak_probability, self.leak_contrast, self.leak_pixels = leak_probability, leak_contrast, leak_pixels
        self.hole_probability, self.hole_scale = hole_probability, hole_scale
        self.merge_probability = merge_probability
        self.region_scale, self.region_probability = region_scale, region_probability
        self.fragment_probability = fragment_probability
        self.jitter_pixels, self.min_area, self.max_iou = jitter_pixels, min_area, max_iou
        self._scene: Scene | None = None

    def prepare(self, scene: Scene) -> None:
        self.void_id = require_ground_truth(
            scene, "the realistic SAM stand-in needs them", "the real one (teacher/instance=sam)"
        )
        self._scene = scene

    def _draw(self, key: tuple[int, ...], stream: int, camera: np.ndarray) -> float:
        return camera_cell_draw(self.seed, key, stream, camera, self.camera_cell)

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._scene is None:
            raise RuntimeError("RealisticSam.prepare(scene) must be called before the first frame")
        scene = self._scene
        pose = scene.poses[frame.index]
        camera = pose[:3, 3]
        points = backproject(frame.depth, scene.intrinsics, scene.ray_transform, pose)  # [H, W, 3]
        sem, inst = frame.semantic.astype(np.int64), frame.instance.astype(np.int64)
        key = sem * 65536 + inst  # one id per (class, instance)
        labelled = sem != self.void_id
        objects = {int(k): key == k for k in np.unique(key[labelled])}  # [H, W] each
        colour = {k: frame.rgb[m].mean(0) / 255.0 for k, m in objects.items()}  # RGB in [0, 1]
        regions = felzenszwalb(frame.rgb, scale=self.part_scale, sigma=0.5, min_size=self.part_min_area)
        rng = np.random.default_rng([self.seed, frame.index])

        merged: set[int] = set()  # objects whose own masks a union replaces
        unions: list[np.ndarray] = []
        things = [k for k in objects if scene.classes.thing[k // 65536]]
        for i, a in enumerate(things):
            grown = ndimage.binary_dilation(objects[a], iterations=2)
            for b in things[i + 1 :]:
                if a not in merged and b not in merged and (grown & objects[b]).any():
                    if self._draw((a, b), MERGE, camera) < self.merge_probability:
                        merged |= {a, b}
                        unions.append(objects[a] | objects[b])

        masks: list[np.ndarray] = []
        for k, obj in objects.items():
            if k in merged:
                continue
            area = int(obj.sum())
            miss = self.small_miss_probability if area < self.small_area else self.miss_probability
            if self._draw((k,), MISS, camera) < miss:
                continue
            g = self._draw((k,), GRANULARITY, camera)
            parts = g < self.parts_probability
            whole = not parts or g < self.parts_probability * (1 - self.parts_only_probability)
            if whole:
                masks.append(self._imperfect(k, obj, objects, colour, points, camera))
            if parts:
                masks.extend(p for r in np.unique(regions[obj]) if (p := obj & (regions == r)).sum() < 0.9 * area)
        masks.extend(unions)

        # masks on stuff, textures, shadows and clutter, and fragments straddling borders
        fine = felzenszwalb(frame.rgb, scale=self.region_scale, sigma=0.5, min_size=self.part_min_area)
        stuff = ~labelled | ~scene.classes.thing_mask[sem]
        for r in np.unique(fine):
            region = fine == r
            on_stuff = stuff[region].mean() > 0.9
            chance = self.region_probability if on_stuff else self.fragment_probability
            straddles = len(np.unique(key[region])) > 1
            if (on_stuff or straddles) and rng.random() < chance:
                masks.append(region)
        masks = [jitter_mask(m, self.jitter_pixels, rng) for m in masks]
        if not masks:
            return np.zeros((0, *sem.shape), bool)
        return filter_masks(np.stack(masks), self.min_area, self.max_iou)

    def _imperfect(self, k, obj, objects, colour, points, camera) -> np.ndarray:
        """An object's whole mask with its leaks into low-contrast neighbours and its holes, both
        in regions fixed to the surface."""
        mask = obj.copy()
        if self._draw((k,), LEAK, camera) < self.leak_probability:
            band = ndimage.binary_dilation(obj, iterations=self.leak_pixels) & ~obj
            for n, other in objects.items():
                if n != k and (band & other).any() and np.abs(colour[n] - colour[k]).max() < self.leak_contrast:
                    mask |= band & other
        if self._draw((k,), HOLE, camera) < self.hole_probability:
            hole = smooth_noise(points, self.hole_scale, self.seed + k % 9973) < -0.6
            if (obj & ~hole).sum() > 0.5 * obj.sum():
                mask &= ~(hole & obj)
        return mask


def camera_cell_draw(seed: int, key: tuple[int, ...], stream: int, camera: np.ndarray, cell_size: float) -> float:
    """A uniform draw for an object (or pair) `key` and decision `stream`, the same for every view
    whose camera centre [3] lies in one cube of side `cell_size` (metres)."""
    cell = np.floor(camera / cell_size).astype(np.int64)
    mixed = np.array([cell[0] * 1_000_003 + key[0], cell[1] * 1_000_033 + key[-1], cell[2] * 7919 + stream])
    return float(cell_uniform(mixed, seed + 97 * len(key)))
