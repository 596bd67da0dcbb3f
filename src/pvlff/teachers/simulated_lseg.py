"""A simulated LSeg: a STAND-IN for a real vision-language model, for scenes with ground-truth
classes, used only where no real model can be loaded (the built-in scenes, offline tests).

Each pixel's feature is the text embedding of its ground-truth class name, degraded the way
LSeg's features are: confused per instance with semantically close classes, computed at a
quarter of the resolution (blurred boundaries), and noisy. Its text side is the same encoder,
so any prompt ("couch", "a place to sleep") is answered by embedding similarity.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from data_modules.scene import Frame, Scene
from pvlff.teachers.base import TextAlignedTeacher, class_name_embeddings
from pvlff.teachers.text import SentenceTextEncoder


class SimulatedLSeg(TextAlignedTeacher):
    def __init__(
        self,
        name: str,
        text_encoder: SentenceTextEncoder,
        downscale: int,
        confusion_rate: float,
        confusion_top_k: int,
        noise_std: float,
        void_prompt: str,
        seed: int,
    ):
        self.name = name
        self.text = text_encoder
        self.downscale = downscale
        self.confusion_rate = confusion_rate
        self.confusion_top_k = confusion_top_k
        self.noise_std = noise_std
        self.void_prompt = void_prompt
        self.seed = seed
        self._class_emb: np.ndarray | None = None  # [K, C]
        self._close: np.ndarray | None = None  # [K, top_k] most similar other classes

    @property
    def dim(self) -> int:
        return self.text.dim

    def prepare(self, scene: Scene) -> None:
        self._class_emb = class_name_embeddings(scene, self.text, self.void_prompt, "simulated LSeg")
        sim = self._class_emb @ self._class_emb.T
        np.fill_diagonal(sim, -np.inf)
        sim[:, scene.classes.void_id] = -np.inf  # a real model always names something
        self._close = np.argsort(-sim, axis=1)[:, : self.confusion_top_k]

    def _confused_labels(self, frame: Frame) -> np.ndarray:
        """[H, W] class ids after per-instance confusions (the same frame always gets the same ones)."""
        rng = np.random.default_rng([self.seed, frame.index])
        labels = frame.semantic.copy()
        for inst in np.unique(frame.instance):
            if inst == 0:
                continue
            region = frame.instance == inst
            if rng.random() < self.confusion_rate:
                true = int(np.bincount(frame.semantic[region]).argmax())
                labels[region] = self._close[true, rng.integers(self.confusion_top_k)]
        return labels

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._class_emb is None:
            raise RuntimeError("SimulatedLSeg.prepare(scene) must be called before the first frame")
        emb = torch.from_numpy(self._class_emb[self._confused_labels(frame)])  # [H, W, C]
        h, w = frame.rgb.shape[:2]
        size = (max(1, round(h / self.downscale)), max(1, round(w / self.downscale)))
        low = F.interpolate(emb.permute(2, 0, 1)[None], size=size, mode="area")[0].permute(1, 2, 0).numpy()
        rng = np.random.default_rng([self.seed, frame.index, 1])
        return (low + rng.normal(0.0, self.noise_std, low.shape)).astype(np.float32)
