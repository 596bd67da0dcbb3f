"""DIAGNOSIS ONLY: the ground truth as the mask teacher, one mask per (class, instance) segment of
each frame. It is the ceiling of what the instance field and the clustering can make of perfect
masks; it is not a teacher a real scene has, and it refuses scenes without GT instances."""

from __future__ import annotations

import numpy as np

from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher, ground_truth_segments, require_ground_truth


class GroundTruthMasks(InstanceTeacher):
    def __init__(self, name: str, min_area: int):
        self.name, self.min_area = name, min_area
        self.void_id: int | None = None

    def prepare(self, scene: Scene) -> None:
        self.void_id = require_ground_truth(
            scene, "teacher/instance=gt_masks is a diagnosis of scenes with labels", "a real mask teacher (sam)"
        )

    def __call__(self, frame: Frame) -> np.ndarray:
        segment = ground_truth_segments(frame, self.void_id)
        ids, counts = np.unique(segment[segment >= 0], return_counts=True)
        ids = ids[counts > self.min_area]
        return segment[None] == ids[:, None, None]
