"""A SAM stand-in cut by the image: a STAND-IN for Segment Anything's automatic masks on built-in
rooms. It finds the objects SAM finds (what the renderer's part map says each pixel shows), but
every outline follows the view itself: a mask is a union of the view's superpixels (colour and
depth, Felzenszwalb), so

- an object's mask takes each superpixel mostly on it, and so loses or gains what the image
  blurs across its border, wherever that border is;
- leaks follow colour: a mask spreads into touching superpixels of nearly its own colour with no
  depth jump between them, into whatever lies there;
- parts follow the object's own parts, and sub-parts its texture (finer superpixels in a part);
- per object and view, one of SAM's granularities (whole; whole and parts; parts alone; whole,
  parts and sub-parts), an object merged with a touching one, or none (small objects missed more);
- masks on textures of stuff and clutter, as SAM's automatic generator gives them.

Decisions about an object repeat in views from nearby (one draw per object and camera cell), as
SAM repeats itself on a similar image. No class or instance id is read.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
from scipy import ndimage
from skimage.segmentation import felzenszwalb

from data_modules.camera import fill_holes
from data_modules.scene import Frame, Scene
from pvlff.teachers.base import InstanceTeacher, filter_masks
from pvlff.teachers.realistic_lseg import mean_colours
from pvlff.teachers.realistic_sam import camera_cell_draw

# decision streams of an object, each its own draw
MISS, GRANULARITY, LEAK, MERGE = range(4)


class ImageSam(InstanceTeacher):
    def __init__(
        self,
        name: str,
        seed: int,
        camera_cell: float,
        segment_scale: float,
        subpart_scale: float,
        sigma: float,
        min_size: int,
        depth_weight: float,
        take_share: float,
        miss_probability: float,
        small_area: int,
        small_miss_probability: float,
        granularity: list[float],
        leak_probability: float,
        leak_contrast: float,
        depth_step: float,
        merge_probability: float,
        texture_probability: float,
        min_area: int,
        max_iou: float,
    ):
        if len(granularity) != 4 or abs(sum(granularity) - 1) > 1e-6:
            raise ValueError(
                f"granularity: four shares summing to 1 (whole, +parts, parts, +sub-parts), got {granularity}"
            )
        self.name, self.seed, self.camera_cell = name, seed, camera_cell
        self.segment_scale, self.subpart_scale, self.sigma, self.min_size = (
            segment_scale,
            subpart_scale,
            sigma,
            min_size,
        )
        self.depth_weight, self.take_share = depth_weight, take_share
        self.miss_probability, self.small_area = miss_probability, small_area
        self.small_miss_probability = small_miss_probability
        self.granularity = np.cumsum(granularity)
        self.leak_probability, self.leak_contrast, self.depth_step = leak_probability, leak_contrast, depth_step
        self.merge_probability, self.texture_probability = merge_probability, texture_probability
        self.min_area, self.max_iou = min_area, max_iou
        self._scene: Scene | None = None

    def prepare(self, scene: Scene) -> None:
        parts = scene.metadata.get("parts")
        if scene.part is None or not parts:
            raise ValueError(
                f"scene {scene.name!r} has no part maps (part/, scene.json's metadata.parts): the image-cut SAM "
                "stand-in finds objects through them; regenerate a built-in room with pvlff-generate overwrite=true, "
                "or use teacher/instance=realistic_sam, rgbd or sam"
            )
        self._part_object = np.array([p["object"] for p in parts])
        self._scene = scene

    def superpixels(self, frame: Frame, scale: float) -> np.ndarray:
        """[H, W] superpixel ids of a view: Felzenszwalb on its colour and log depth (a relative
        jump of 1 / depth_weight weighs as a full colour step)."""
        depth = np.log(np.maximum(frame.depth, 1e-3)) * self.depth_weight
        image = np.concatenate([frame.rgb.astype(np.float64) / 255.0, depth[..., None]], -1)  # [H, W, 4]
        with warnings.catch_warnings():  # four channels are meant: colour and depth
            warnings.filterwarnings("ignore", message="Got image with third dimension")
            return felzenszwalb(image, scale=scale, sigma=self.sigma, min_size=self.min_size, channel_axis=-1)

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._scene is None:
            raise RuntimeError("ImageSam.prepare(scene) must be called before the first frame")
        camera = self._scene.poses[frame.index][:3, 3]
        # SAM reads no depth: the stand-in's depth channel stands for the edges the image shows, so
        # a sensor's holes take the nearest measure instead of cutting superpixels of their own
        frame = dataclasses.replace(frame, depth=fill_holes(frame.depth))
        segments = self.superpixels(frame, self.segment_scale)
        fine = self.superpixels(frame, self.subpart_scale)
        view = _Superpixels(segments, frame)
        shows = frame.part >= 0
        obj = np.where(shows, self._part_object[np.maximum(frame.part, 0)], -1)
        ids = [int(o) for o in np.unique(obj[shows])]

        masks: list[np.ndarray] = []
        taken: dict[int, np.ndarray] = {}  # object -> its whole mask's superpixels
        for o in ids:
            on = obj == o
            whole = view.snap(on, self.take_share)
            miss = self.small_miss_probability if on.sum() < self.small_area else self.miss_probability
            if not whole.any() or self._draw(o, MISS, camera) < miss:
                continue
            taken[o] = whole
            g = self._draw(o, GRANULARITY, camera)
            level = int(np.searchsorted(self.granularity, g, side="right"))  # 0 whole .. 3 + sub-parts
            if level != 2:
                leak = self._draw(o, LEAK, camera) < self.leak_probability
                masks.append(view.leak(whole, self.leak_contrast, self.depth_step) if leak else view.mask(whole))
            if level >= 1:
                whole_area = view.area[whole].sum()
                for p in np.unique(frame.part[on]):
                    part = view.mask(view.snap(frame.part == p, self.take_share))
                    if part.any() and part.sum() < 0.9 * whole_area:
                        masks.append(part)
                        if level == 3:
                            masks.extend(
                                fine == s for s in np.unique(fine[part]) if (fine == s).sum() < 0.9 * part.sum()
                            )
        found = sorted(taken)
        pixels = {o: view.mask(taken[o]) for o in found}
        grown = {o: ndimage.binary_dilation(pixels[o], iterations=2) for o in found}
        for i, a in enumerate(found):  # touching objects also given as one mask
            for b in found[i + 1 :]:
                if (grown[a] & pixels[b]).any() and self._draw(a * 65536 + b, MERGE, camera) < self.merge_probability:
                    masks.append(pixels[a] | pixels[b])
        rng = np.random.default_rng([self.seed, frame.index])
        for s in np.unique(fine):  # texture regions, wherever they lie
            if rng.random() < self.texture_probability:
                masks.append(fine == s)
        if not masks:
            return np.zeros((0, *frame.depth.shape), bool)
        return filter_masks(np.stack(masks), self.min_area, self.max_iou)

    def _draw(self, key: int, stream: int, camera: np.ndarray) -> float:
        return camera_cell_draw(self.seed, (key,), stream, camera, self.camera_cell)


class _Superpixels:
    """One view's superpixels, their mean colours, depths and adjacency; masks as sets of them."""

    def __init__(self, segments: np.ndarray, frame: Frame):
        self.segments = np.unique(segments, return_inverse=True)[1].reshape(segments.shape)
        n = int(self.segments.max()) + 1
        flat = self.segments.ravel()
        self.area = np.bincount(flat, minlength=n)
        self.colour = mean_colours(self.segments[None], frame.rgb[None], n, stride=1)  # [S, 3] in [0, 1]
        self.depth = np.bincount(flat, frame.depth.ravel().astype(np.float64), minlength=n) / self.area
        pairs = np.concatenate(
            [
                np.stack([self.segments[:, :-1].ravel(), self.segments[:, 1:].ravel()], 1),
                np.stack([self.segments[:-1].ravel(), self.segments[1:].ravel()], 1),
            ]
        )
        pairs = pairs[pairs[:, 0] != pairs[:, 1]]
        self.touch = np.zeros((n, n), bool)
        self.touch[pairs[:, 0], pairs[:, 1]] = self.touch[pairs[:, 1], pairs[:, 0]] = True

    def snap(self, region: np.ndarray, share: float) -> np.ndarray:
        """[S] bool: the superpixels lying at least `share` on `region` [H, W]."""
        on = np.bincount(self.segments[region], minlength=len(self.area))
        return on >= share * self.area

    def mask(self, chosen: np.ndarray) -> np.ndarray:
        """[H, W] the pixels of the chosen superpixels [S]."""
        return chosen[self.segments]

    def leak(self, chosen: np.ndarray, contrast: float, depth_step: float) -> np.ndarray:
        """[H, W] the chosen superpixels and every touching one of nearly their colour (largest
        channel difference under `contrast`) with no relative depth jump over `depth_step`."""
        inside = np.flatnonzero(chosen)  # [I] against every superpixel [S]: [I, S]
        near = self.touch[inside] & ~chosen
        alike = np.abs(self.colour[None] - self.colour[inside, None]).max(-1) < contrast
        level = np.abs(self.depth[None] - self.depth[inside, None]) < depth_step * self.depth[inside, None]
        return self.mask(chosen | (near & alike & level).any(0))
