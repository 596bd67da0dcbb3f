"""A realistic LSeg stand-in: a STAND-IN for a CLIP-family dense teacher (LSeg, OpenCLIP) on
scenes with ground-truth classes, made to err as such models do (benchmarks/stand_in_teachers.py
calibrates it against the published figures):

- CLIP-like similarities: a feature is mostly a direction no prompt shares (the image side of a
  CLIP space), so its cosine with the right prompt sits near `right_cosine` (0.2-0.35) and leads
  the nearest wrong prompt by a few hundredths;
- errors in regions fixed to the surface (`surface_noise`): a region is named as a text-similar
  or a similar-coloured class in every view that sees it, mostly; `view_share` of the error field
  changes from view to view;
- systematic per class in a room: each class's error share is drawn per room (`class_spread`),
  with `weak_classes` (the paper's lamp and door) weaker still;
- appearance: a pixel's feature leans towards the classes whose colour it has;
- low resolution: computed at 1/`downscale`, pooled and blurred, so borders mix their classes.

Its text side is the same sentence encoder as the features', so any phrase is answered by
embedding similarity. It reads the GT to make its errors, never to hand out the answer: a pixel
gets the truth only through features a real model could have (a blurred, confusable mixture).
"""

from __future__ import annotations

import zlib

import numpy as np
from scipy import ndimage
from scipy.special import ndtri

from data_modules.camera import backproject
from data_modules.scene import Frame, Scene
from pvlff.teachers.base import TextAlignedTeacher, class_name_embeddings
from pvlff.teachers.surface_noise import cell_values, noise_spread, smooth_noise
from pvlff.teachers.text import SentenceTextEncoder


class RealisticLSeg(TextAlignedTeacher):
    def __init__(
        self,
        name: str,
        text_encoder: SentenceTextEncoder,
        downscale: int,
        blur_cells: float,
        right_cosine: float,
        error_share: float,
        class_spread: float,
        weak_classes: list[str],
        weak_factor: float,
        error_scale: float,
        confuser_scale: float,
        confusers: int,
        view_share: float,
        appearance_weight: float,
        appearance_sigma: float,
        noise_std: float,
        void_prompt: str,
        seed: int,
    ):
        self.name, self.text, self.seed = name, text_encoder, seed
        self.downscale, self.blur_cells, self.right_cosine = downscale, blur_cells, right_cosine
        self.error_share, self.class_spread = error_share, class_spread
        self.weak_classes, self.weak_factor = list(weak_classes), weak_factor
        self.error_scale, self.confuser_scale, self.confusers = error_scale, confuser_scale, confusers
        self.view_share = view_share
        self.appearance_weight, self.appearance_sigma = appearance_weight, appearance_sigma
        self.noise_std, self.void_prompt = noise_std, void_prompt
        self.spread = noise_spread(seed)
        self._scene: Scene | None = None

    @property
    def dim(self) -> int:
        return self.text.dim

    def prepare(self, scene: Scene) -> None:
        self._emb = class_name_embeddings(scene, self.text, self.void_prompt, "realistic LSeg stand-in")  # [K, C]
        classes = scene.classes
        k = len(self._emb)
        room = np.random.default_rng([self.seed, zlib.crc32(scene.name.encode())])
        # a direction no prompt shares: what keeps every cosine CLIP-low
        q, _ = np.linalg.qr(np.concatenate([self._emb.T, room.normal(size=(self.dim, 1))], axis=1))
        self._image_side = q[:, -1]  # [C] unit, orthogonal to every class embedding
        self._colour = class_colours(scene, k)  # [K, 3] mean colour of each class in this room
        self._confusers = confusable_classes(self._emb, self._colour, classes.void_id, self.confusers)
        share = self.error_share * np.exp(self.class_spread * room.normal(size=k))  # per class, this room
        share[[classes.names.index(c) for c in self.weak_classes if c in classes.names]] *= self.weak_factor
        self._threshold = ndtri(np.clip(share, 1e-6, 0.9)) * self.spread  # noise below it: an error
        self._scene = scene

    def shown_classes(self, frame: Frame, points: np.ndarray) -> np.ndarray:
        """[H, W] the class each pixel's feature is made of: its GT class, or in an error region
        (fixed to the surface at `points` [H, W, 3], partly per view) a confusable class."""
        truth = frame.semantic.astype(np.int64)
        h, w = truth.shape
        field = smooth_noise(points, self.error_scale, self.seed)
        if self.view_share > 0:
            v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
            pixels = np.stack([u, v, np.full_like(u, 1000 * frame.index)], -1) / (max(h, w) / 6)
            field = (1 - self.view_share) * field + self.view_share * smooth_noise(pixels, 1.0, self.seed + 1)
        wrong = field < self._threshold[truth]
        pick = (cell_values(points, self.confuser_scale, self.seed + 2) * self._confusers.shape[1]).astype(int)
        return np.where(wrong, self._confusers[truth, pick], truth)

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._scene is None:
            raise RuntimeError("RealisticLSeg.prepare(scene) must be called before the first frame")
        scene = self._scene
        pose = scene.poses[frame.index]
        points = backproject(frame.depth, scene.intrinsics, scene.ray_transform, pose)  # [H, W, 3]
        k = len(self._emb)
        weights = np.eye(k)[self.shown_classes(frame, points)]  # [H, W, K]
        rgb = frame.rgb.astype(np.float64) / 255.0
        closeness = np.exp(-((rgb[:, :, None] - self._colour) ** 2).sum(-1) / (2 * self.appearance_sigma**2))
        weights += self.appearance_weight * closeness / np.maximum(closeness.sum(-1, keepdims=True), 1e-12)
        h, w = frame.depth.shape
        size = (max(1, round(h / self.downscale)), max(1, round(w / self.downscale)))
        low = area_pool(weights, size)  # [h, w, K]: classes mix across borders
        if self.blur_cells > 0:
            low = ndimage.gaussian_filter(low, (self.blur_cells, self.blur_cells, 0), mode="nearest")
        text = low @ self._emb  # [h, w, C]
        text /= np.maximum(np.linalg.norm(text, axis=-1, keepdims=True), 1e-12)
        side = np.sqrt(1 - self.right_cosine**2)
        feats = self.right_cosine * text + side * self._image_side
        rng = np.random.default_rng([self.seed, frame.index])
        return (feats + rng.normal(0.0, self.noise_std, feats.shape)).astype(np.float32)


def class_colours(scene: Scene, num_classes: int) -> np.ndarray:
    """[K, 3] the mean colour in [0, 1] of each class over a scene's frames."""
    return mean_colours(scene.semantic, scene.rgb, num_classes)


def mean_colours(labels: np.ndarray, rgb: np.ndarray, count: int, stride: int = 4) -> np.ndarray:
    """[L, 3] the mean colour in [0, 1] of each label 0..L-1 of `labels` [N, H, W] (negative: none)
    in the frames `rgb` [N, H, W, 3], over every `stride`-th pixel; a label never seen takes grey."""
    flat = labels[:, ::stride, ::stride].reshape(-1).astype(np.int64)
    seen = flat >= 0
    flat, pixels = flat[seen], rgb[:, ::stride, ::stride].reshape(-1, 3)[seen].astype(np.float64) / 255.0
    n = np.bincount(flat, minlength=count)[:count]
    sums = np.stack([np.bincount(flat, pixels[:, c], minlength=count)[:count] for c in range(3)], -1)
    return np.where(n[:, None] > 0, sums / np.maximum(n, 1)[:, None], 0.5)


def confusable_classes(emb: np.ndarray, colour: np.ndarray, void_id: int, n: int) -> np.ndarray:
    """[K, 2n] per class the n most text-similar and the n most similar-coloured other classes
    (never void: a real model always names something)."""
    text = emb @ emb.T
    dist = ((colour[:, None] - colour[None]) ** 2).sum(-1)
    np.fill_diagonal(text, -np.inf)
    np.fill_diagonal(dist, np.inf)
    text[:, void_id], dist[:, void_id] = -np.inf, np.inf
    return np.concatenate([np.argsort(-text, 1)[:, :n], np.argsort(dist, 1)[:, :n]], axis=1)


def area_pool(x: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """[H, W, K] -> [h, w, K] by the mean of each cell's pixels (cells of unequal size allowed)."""
    h, w = x.shape[:2]
    rows = np.minimum((np.arange(h) * size[0]) // h, size[0] - 1)
    cols = np.minimum((np.arange(w) * size[1]) // w, size[1] - 1)
    cell = (rows[:, None] * size[1] + cols[None]).reshape(-1)
    flat = x.reshape(h * w, -1)
    count = np.bincount(cell, minlength=size[0] * size[1])
    sums = np.stack([np.bincount(cell, flat[:, c], minlength=size[0] * size[1]) for c in range(flat.shape[1])], -1)
    return (sums / np.maximum(count, 1)[:, None]).reshape(*size, -1)
