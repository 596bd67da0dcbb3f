"""LSeg features computed by LSeg's own code, imported from the layout the published PVLFF code
wrote: an HDF5 file with a dataset (default `features/lseg`) of shape [N, h, w, 512] float16,
one row per frame in scene order. Prompts go through CLIP ViT-B/32's text tower, LSeg's text side."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from data_modules.scene import Frame, Scene
from pvlff.teachers.base import TextAlignedTeacher
from pvlff.teachers.openclip_features import ClipTextEncoder, load_clip


class LSegFeatureFile(TextAlignedTeacher):
    def __init__(
        self,
        name: str,
        path: str,
        dataset: str,
        text_arch: str,
        text_checkpoint: str | None,
        quick_gelu: bool,
        prompt_template: str,
        device: str,
    ):
        self.name = name
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"{self.path}: LSeg feature file not found (expected features.hdf written by LSeg)")
        with h5py.File(self.path, "r") as f:
            if dataset not in f:
                raise ValueError(f"{self.path}: no dataset {dataset!r}; it has {list(_datasets(f))}")
            shape = f[dataset].shape
        if len(shape) != 4:
            raise ValueError(f"{self.path}: dataset {dataset!r} is {shape}, expected [N, h, w, C]")
        self.dataset, self.shape = dataset, shape
        model, tokenizer = load_clip(text_arch, text_checkpoint, quick_gelu, device)
        self.text = ClipTextEncoder(model, tokenizer, prompt_template, device)
        if self.text.dim != shape[3]:
            raise ValueError(
                f"{self.path}: features are {shape[3]}-d but the {text_arch} text tower is {self.text.dim}-d"
            )
        self._file: h5py.File | None = None

    @property
    def dim(self) -> int:
        return self.shape[3]

    def prepare(self, scene: Scene) -> None:
        if self.shape[0] != scene.num_frames:
            raise ValueError(
                f"{self.path}: {self.shape[0]} frames of features but scene {scene.name!r} has {scene.num_frames} "
                "(one row per frame, in the scene's frame order, is expected)"
            )

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._file is None:
            self._file = h5py.File(self.path, "r")
        return np.asarray(self._file[self.dataset][frame.index], dtype=np.float32)


def _datasets(group: h5py.Group):
    for item in group.values():
        if isinstance(item, h5py.Dataset):
            yield item.name
        else:
            yield from _datasets(item)
