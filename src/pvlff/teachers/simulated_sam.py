"""A simulated SAM: a STAND-IN for Segment Anything's automatic masks, for scenes with ground
truth. It is built from the scene's objects (its GT (class, instance) segments) and their parts
(colour regions inside each object, where the procedural furniture changes material), and made
as imperfect as SAM is on real rooms: whole objects and their parts, nested; a granularity that
changes from view to view; jittered boundaries; missed objects; touching objects merged; masks of
at most `min_area` pixels dropped. It is not a model of any image: it cannot run on a scene
without labels, and its masks are only as good as the knobs say.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.segmentation import felzenszwalb

from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher, filter_masks, ground_truth_segments, jitter_mask, require_ground_truth


class SimulatedSam(InstanceTeacher):
    def __init__(
        self,
        name: str,
        seed: int,
        part_scale: float,
        part_min_area: int,
        parts_probability: float,
        miss_probability: float,
        merge_probability: float,
        jitter_pixels: int,
        min_area: int,
        max_iou: float,
    ):
        self.name, self.seed = name, seed
        self.part_scale, self.part_min_area, self.parts_probability = part_scale, part_min_area, parts_probability
        self.miss_probability, self.merge_probability = miss_probability, merge_probability
        self.jitter_pixels, self.min_area, self.max_iou = jitter_pixels, min_area, max_iou
        self.void_id: int | None = None

    def prepare(self, scene: Scene) -> None:
        self.void_id = require_ground_truth(
            scene, "the simulated SAM needs them", "the real one (teacher/instance=sam)"
        )

    def __call__(self, frame: Frame) -> np.ndarray:
        segment = ground_truth_segments(frame, self.void_id)
        rng = np.random.default_rng([self.seed, frame.index])  # the same masks for a frame on every run
        objects = [segment == s for s in np.unique(segment[segment >= 0])]  # [H, W] each
        masks = [jitter_mask(m, self.jitter_pixels, rng) for m in objects if rng.random() >= self.miss_probability]
        for i, a in enumerate(objects):  # touching objects, now and then seen as one
            touching = [b for b in objects[i + 1 :] if (ndimage.binary_dilation(a) & b).any()]
            for b in touching:
                if rng.random() < self.merge_probability:
                    masks.append(a | b)
        if rng.random() < self.parts_probability:  # this view also shows parts
            regions = felzenszwalb(frame.rgb, scale=self.part_scale, sigma=0.5, min_size=self.part_min_area)
            for obj in objects:
                for r in np.unique(regions[obj]):
                    part = obj & (regions == r)
                    if part.sum() < 0.9 * obj.sum():  # a part, not the object again
                        masks.append(part)
        if not masks:
            return np.zeros((0, *frame.semantic.shape), bool)
        return filter_masks(np.stack(masks), self.min_area, self.max_iou)
