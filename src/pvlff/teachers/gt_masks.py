"""DIAGNOSIS ONLY: the ground truth as the mask teacher, one mask per (class, instance) segment of
each frame. It is the ceiling of what the instance field and the clustering can make of perfect
masks; it is not a teacher a real scene has, and it refuses scenes without GT instances."""

from __future__ import annotations

import numpy as np

from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher


class GroundTruthMasks(InstanceTeacher):
    def __init__(self, name: str, min_area: int):
        self.name, self.min_area = name, min_area
        self.void_id: int | None = None

    def prepare(self, scene: Scene) -> None:
        if scene.semantic is None or scene.instance is None or scene.classes is None:
            raise ValueError(
                f"scene {scene.name!r} has no ground-truth instances: teacher/instance=gt_masks is a "
                "diagnosis of scenes with labels; use a real mask teacher (teacher/instance=sam) here"
            )
        self.void_id = scene.classes.void_id

    def __call__(self, frame: Frame) -> np.ndarray:
        if self.void_id is None or frame.semantic is None or frame.instance is None:
            raise ValueError(f"frame {frame.frame_id}: gt_masks needs the scene's ground truth (prepare first)")
        labelled = frame.semantic != self.void_id
        segment = frame.semantic.astype(np.int64) * (int(frame.instance.max()) + 1) + frame.instance
        ids, counts = np.unique(segment[labelled], return_counts=True)
        ids = ids[counts > self.min_area]
        return (segment[None] == ids[:, None, None]) & labelled[None]
