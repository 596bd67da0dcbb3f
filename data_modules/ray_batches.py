"""Ray batches for training: per step a few images; per image, groups of (anchor, positive,
negatives) pixels drawn from its class-agnostic masks, with their colour, depth and teacher
features.

A group picks one mask of the image (with probability proportional to its area as published, or
uniformly), an anchor and a positive inside it and `group_size - 2` negatives outside it (and,
optionally, outside every mask that contains it). Masks may overlap and nest, and
there may be any number of them. A frame with no masks gives plain random pixels (it still
teaches colour, depth and semantics); invalid depth (0 or NaN) is kept and skipped by the
depth loss.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass

import numpy as np
import torch
from lightning import LightningDataModule
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from data_modules.scene import Scene
from data_modules.teacher_cache import CacheError, FeatureCache, MaskCache, pack_masks, unpack_masks


@dataclass(frozen=True)
class RaySettings:
    images_per_step: int
    groups_per_image: int
    group_size: int  # anchor + positive + negatives
    mask_choice: str  # area: a mask's chance follows its area (published); uniform: every mask alike
    negatives: str  # outside: outside the chosen mask (published); outside_containing: also outside
    #                 every mask that contains it, so that nested masks never ask to push a part
    #                 away from the object it belongs to
    containment: float  # a mask contains another that lies this much (share of its pixels) inside it

    def __post_init__(self):
        least = {"images_per_step": 1, "groups_per_image": 1, "group_size": 3}  # a group: anchor, positive, a negative
        for key, low in least.items():
            if getattr(self, key) < low:
                raise ValueError(f"data.rays.{key} must be at least {low}, got {getattr(self, key)}")
        if self.mask_choice not in ("area", "uniform"):
            raise ValueError(f"data.rays.mask_choice must be area or uniform, got {self.mask_choice!r}")
        if self.negatives not in ("outside", "outside_containing"):
            raise ValueError(f"data.rays.negatives must be outside or outside_containing, got {self.negatives!r}")


def _check_cache(cache: FeatureCache | MaskCache, scene: Scene, fingerprint: str) -> None:
    if cache.meta.get("scene_fingerprint") != fingerprint or cache.frames != list(scene.frame_ids):
        raise CacheError(
            f"{cache.path}: computed for another scene (or another version of {scene.name!r}); "
            f"run pvlff-precompute on this scene"
        )


class RayBatchSampler:
    """Draws training batches from the training frames of a scene."""

    def __init__(
        self,
        scene: Scene,
        features: FeatureCache | None,
        masks: MaskCache | None,
        settings: RaySettings,
        frames: np.ndarray,
        fingerprint: str,  # scene_fingerprint(scene), computed once by the caller
    ):
        for cache in (features, masks):
            if cache is not None:
                _check_cache(cache, scene, fingerprint)
        if masks is not None and tuple(masks.image_size) != scene.image_size:
            raise CacheError(
                f"{masks.path}: masks are {tuple(masks.image_size)}, the scene's images {scene.image_size}"
            )
        if settings.group_size < 3:
            raise ValueError("group_size must hold an anchor, a positive and at least one negative")
        self.scene, self.features, self.masks, self.settings = scene, features, masks, settings
        self.frames = np.asarray(frames)
        counts = masks.meta["masks_per_frame"] if masks is not None else [0] * scene.num_frames
        if masks is not None and not any(counts[int(f)] for f in frames):
            raise CacheError(
                f"{masks.path}: no training frame has a mask, so the instance field has nothing to learn "
                f"from; choose another teacher/instance, or train without it (model.instance_feature=false)"
            )
        self.mask_offsets = np.concatenate([[0], np.cumsum(counts)])  # global mask id = offset[frame] + index
        self._exclusion_cache: dict[int, np.ndarray] = {}

    def share(self, world_size: int) -> RayBatchSampler:
        """The sampler of one of `world_size` ranks: each draws its own images, so that together
        they draw one step's images_per_step."""
        if self.settings.images_per_step % world_size:
            raise ValueError(
                f"data.rays.images_per_step={self.settings.images_per_step} does not split over {world_size} ranks"
            )
        shared = copy.copy(self)
        shared.settings = dataclasses.replace(
            self.settings, images_per_step=self.settings.images_per_step // world_size
        )
        return shared

    @property
    def num_masks(self) -> int:
        return int(self.mask_offsets[-1])

    def _teacher_at(self, frame: int, pix: np.ndarray) -> np.ndarray:
        """Nearest teacher feature [n, C] of pixels pix [n, 2] (row, col) at image resolution."""
        (fh, fw, _), (h, w) = self.features.shape, self.scene.image_size
        rows = np.minimum((pix[:, 0] + 0.5) * fh / h, fh - 1).astype(int)
        cols = np.minimum((pix[:, 1] + 0.5) * fw / w, fw - 1).astype(int)
        return self.features.cells(frame, rows, cols)

    def _exclusions(self, frame: int) -> np.ndarray:
        """[M, ceil(H*W / 8)] packed bits: each mask of a frame together with every mask that
        contains it (the pixels its negatives avoid with outside_containing); made once per frame."""
        if frame not in self._exclusion_cache:
            masks = self.masks.frame(frame).reshape(len(self.masks.packed(frame)), -1)
            f = masks.astype(np.float32)
            contains = (f @ f.T) >= self.settings.containment * f.sum(1)[:, None]  # [i, j]: i lies in j
            self._exclusion_cache[frame] = pack_masks((contains.astype(np.float32) @ f) > 0)
        return self._exclusion_cache[frame]

    @staticmethod
    def _inside_outside(mask: np.ndarray, excluded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat pixel indices inside a mask [H*W] and outside its excluded pixels [H*W] (outside
        the mask alone where the containing masks cover the image)."""
        outside = np.flatnonzero(~excluded)
        return np.flatnonzero(mask), outside if len(outside) else np.flatnonzero(~mask)

    def _groups(self, frame: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Pixels [G, group_size, 2] and global mask ids [G] of one image's groups."""
        s = self.settings
        h, w = self.scene.image_size
        areas = self.masks.areas(frame) if self.masks is not None else np.zeros(0, np.int64)
        usable = np.flatnonzero((areas >= 2) & (areas < h * w))  # room for a positive and a negative
        if len(usable) == 0:
            pix = rng.integers(0, h * w, (s.groups_per_image, s.group_size))
            return np.stack(np.divmod(pix, w), -1), np.full(s.groups_per_image, -1)
        weights = areas[usable] / areas[usable].sum() if s.mask_choice == "area" else None
        chosen = rng.choice(usable, s.groups_per_image, p=weights)
        picked, which = np.unique(chosen, return_inverse=True)  # unpack only the chosen masks
        flat = self.masks.some(frame, picked).reshape(len(picked), h * w)
        excluded = flat
        if s.negatives == "outside_containing":
            excluded = unpack_masks(self._exclusions(frame)[picked], (h, w)).reshape(len(picked), h * w)
        pixels = np.empty((s.groups_per_image, s.group_size), dtype=np.int64)
        places = [self._inside_outside(flat[m], excluded[m]) for m in range(len(picked))]  # once a mask
        for g, m in enumerate(which):
            inside, outside = places[m]
            pixels[g, :2] = rng.choice(inside, 2, replace=len(inside) < 2)
            pixels[g, 2:] = rng.choice(outside, s.group_size - 2, replace=len(outside) < s.group_size - 2)
        return np.stack(np.divmod(pixels, w), -1), self.mask_offsets[frame] + chosen

    def sample(self, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """One step's batch; R = images_per_step * groups_per_image * group_size rays, ordered
        group by group (ray g * group_size is group g's anchor, the next its positive)."""
        s = self.settings
        frames = rng.choice(self.frames, s.images_per_step, replace=len(self.frames) < s.images_per_step)
        parts: dict[str, list] = {k: [] for k in ("frame", "pix", "mask_id")}
        for f in frames:
            pix, ids = self._groups(int(f), rng)
            parts["frame"].append(np.full(pix.shape[:2], f))
            parts["pix"].append(pix)
            parts["mask_id"].append(ids)
        frame = np.concatenate(parts["frame"]).reshape(-1)
        pix = np.concatenate(parts["pix"]).reshape(-1, 2)
        sc = self.scene
        batch = {
            "frame": torch.from_numpy(frame),
            "uv": torch.from_numpy(pix[:, ::-1] + 0.5).float(),  # (u, v) of pixel centres
            "rgb": torch.from_numpy(sc.rgb[frame, pix[:, 0], pix[:, 1]] / 255.0).float(),
            "depth": torch.from_numpy(sc.depth[frame, pix[:, 0], pix[:, 1]]).float(),
            "mask_id": torch.from_numpy(np.concatenate(parts["mask_id"])),
        }
        if self.features is not None:
            feats = [self._teacher_at(int(f), pix[frame == f]) for f in np.unique(frame)]
            order = np.concatenate([np.flatnonzero(frame == f) for f in np.unique(frame)])
            teacher = np.empty((len(frame), self.features.shape[2]), np.float32)
            teacher[order] = np.concatenate(feats)
            batch["teacher"] = torch.from_numpy(teacher)
        return batch


class _Stream(IterableDataset):
    """The batches of steps `start`, `start` + 1, ...: step k's comes from its own generator of
    (seed, rank, k), so a run resumed at step k sees what the uninterrupted run saw, with any
    number of workers (worker i of W makes steps start + i, start + i + W, ..., in the order the
    DataLoader takes them)."""

    def __init__(self, sampler: RayBatchSampler, seed: int, rank: int, start: int):
        self.sampler, self.seed, self.rank, self.start = sampler, seed, rank, start

    def __iter__(self):
        info = get_worker_info()
        step, stride = (self.start + info.id, info.num_workers) if info else (self.start, 1)
        while True:
            yield self.sampler.sample(np.random.default_rng([self.seed, self.rank, step]))
            step += stride


class RayDataModule(LightningDataModule):
    """Streams ray batches (one per step) from a scene's training frames and its teacher caches;
    under DDP every rank streams its share of each step's rays, from random streams of its own."""

    def __init__(self, sampler: RayBatchSampler, num_workers: int, seed: int):
        super().__init__()
        self.sampler, self.num_workers, self.seed = sampler, num_workers, seed

    def train_dataloader(self) -> DataLoader:
        return DataLoader(
            _Stream(
                self.sampler.share(self.trainer.world_size),
                self.seed,
                self.trainer.global_rank,
                self.trainer.global_step,  # restored already where training resumes from a checkpoint
            ),
            batch_size=None,
            num_workers=self.num_workers,
            persistent_workers=self.num_workers > 0,
            # its own generator: starting an iterator draws from it, and one drawn from torch's
            # would shift the samples along the rays of a resumed run
            generator=torch.Generator().manual_seed(self.seed),
        )
