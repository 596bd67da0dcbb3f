"""What a teacher is: a dense feature teacher (optionally with a text side) or an instance
mask teacher. Teachers are built from `conf/teacher/{vl,instance}/*.yaml`."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from scipy import ndimage

from data_modules.scene import Frame, Scene


class NoTextEncoderError(RuntimeError):
    """A semantic (text) query on a teacher that has no text side."""


class FeatureTeacher(ABC):
    """Maps an RGB frame [H, W, 3] to dense features [h, w, C] at the teacher's own resolution."""

    name: str

    @property
    @abstractmethod
    def dim(self) -> int:
        """C, the feature width."""

    @property
    @abstractmethod
    def has_text(self) -> bool:
        """Whether `encode_text` maps prompts into the feature space."""

    def prepare(self, scene: Scene) -> None:  # noqa: B027 - most teachers need nothing of the scene
        """Called once per scene before any frame."""

    @abstractmethod
    def __call__(self, frame: Frame) -> np.ndarray:
        """[h, w, C] float32 features of one frame."""

    def encode_text(self, prompts: list[str]) -> np.ndarray:
        """[P, C] float32 L2-normalised prompt embeddings in the feature space."""
        raise NoTextEncoderError(
            f"teacher {self.name!r} has no text side: semantic (prompt) queries need a vision-language "
            "teacher such as teacher/vl=described_lseg, openclip or lseg"
        )


class TextAlignedTeacher(FeatureTeacher):
    """A feature teacher whose `text` encoder maps prompts into its feature space."""

    text: object  # has encode(prompts) -> [P, C]

    @property
    def has_text(self) -> bool:
        return True

    def encode_text(self, prompts: list[str]) -> np.ndarray:
        return self.text.encode(prompts)


class InstanceTeacher(ABC):
    """Maps an RGB frame to class-agnostic binary masks [M, H, W], overlapping and nested
    allowed, as many as the teacher finds."""

    name: str

    def prepare(self, scene: Scene) -> None:  # noqa: B027
        """Called once per scene before any frame."""

    @abstractmethod
    def __call__(self, frame: Frame) -> np.ndarray:
        """[M, H, W] bool masks of one frame."""


def filter_masks(masks: np.ndarray, min_area: int, max_iou: float) -> np.ndarray:
    """Keep masks larger than `min_area` pixels, dropping any whose IoU with an already kept
    mask exceeds `max_iou`, in the given order; nested masks are kept (they make the hierarchy).

    masks: [M, H, W] bool. Returns [K, H, W] bool, K <= M.
    """
    flat = masks.reshape(len(masks), -1)
    areas = flat.sum(axis=1)
    big = np.flatnonzero(areas > min_area)
    if len(big) == 0:
        return masks[:0]
    f = flat[big].astype(np.float32)
    inter = f @ f.T  # [m, m] pixel counts of pairwise intersections
    union = areas[big][:, None] + areas[big][None, :] - inter
    iou = inter / np.maximum(union, 1)
    kept: list[int] = []
    for i in range(len(big)):
        if not kept or iou[i, kept].max() <= max_iou:
            kept.append(i)
    return masks[big[kept]]


def jitter_mask(mask: np.ndarray, pixels: int, rng: np.random.Generator) -> np.ndarray:
    """A mask [H, W] grown or shrunk by up to `pixels` (never emptied), as a mask teacher's
    boundaries wander."""
    step = int(rng.integers(-pixels, pixels + 1))
    if step == 0:
        return mask
    moved = (ndimage.binary_dilation if step > 0 else ndimage.binary_erosion)(mask, iterations=abs(step))
    return moved if moved.any() else mask


def class_name_embeddings(scene: Scene, text, void_prompt: str, teacher: str) -> np.ndarray:
    """[K, C] the text embeddings of a scene's class names (`void_prompt` for void), which a
    stand-in vision-language teacher builds its features from; a clear error where the scene has
    no ground-truth classes to build them with."""
    if scene.classes is None or scene.semantic is None:
        raise ValueError(
            f"scene {scene.name!r} has no ground-truth classes: the {teacher} needs them; "
            "use a real vision-language teacher (teacher/vl=openclip or lseg) on this scene"
        )
    classes = scene.classes
    return text.encode([void_prompt if i == classes.void_id else n for i, n in enumerate(classes.names)])


def require_ground_truth(scene: Scene, teacher: str, instead: str) -> int:
    """The void id of a scene whose GT instances a simulated teacher reads; a clear error naming
    the real teacher to use `instead` where the scene has none."""
    if scene.semantic is None or scene.instance is None or scene.classes is None:
        raise ValueError(f"scene {scene.name!r} has no ground-truth instances: {teacher}; use {instead} on this scene")
    return scene.classes.void_id


def ground_truth_segments(frame: Frame, void_id: int | None) -> np.ndarray:
    """[H, W] one id per GT (class, instance) segment of a frame, -1 on void (after prepare)."""
    if void_id is None or frame.semantic is None or frame.instance is None:
        raise ValueError(f"frame {frame.frame_id}: this teacher reads the scene's ground truth (prepare it first)")
    segment = frame.semantic.astype(np.int64) * (int(frame.instance.max()) + 1) + frame.instance
    return np.where(frame.semantic != void_id, segment, -1)
