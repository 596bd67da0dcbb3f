"""A semantic stand-in made of what a room shows: a STAND-IN for a CLIP-family dense teacher
(LSeg, OpenCLIP) on built-in rooms, whose features are text embeddings of the room's own
descriptions (scene.json's objects and parts: "a small red fabric chair", "a white fabric
pillow of the bed"), never of the evaluation prompts.

A cell's feature is what its low-resolution footprint shows:
- content: the descriptions of the parts in the cell (a part's with its object's), area-weighted,
  blurred over the neighbouring cells, with context from further away: an object seen small,
  partly or far away (few pixels in the view) gives way to its surroundings;
- look-alikes: a pixel's colour pulls towards the room's objects of that colour; in error regions
  fixed to the surface (partly per view), more where objects are seen small, the content leans
  towards another object of the room that looks like it (its colour) or reads like it (its
  description), picked per surface cell;
- a modality gap shared by all image features (a direction outside the principal subspace of the
  room's descriptions), which keeps cosines CLIP-low, and structured noise: low-rank, spatially
  smooth, part fixed to the surface and part per view, plus a little independent noise.
Nothing is cut at a GT border: no class or instance id is read, only the rendered colour, the
depth and the part map the renderer made (what each pixel shows), with the room's descriptions.
"""

from __future__ import annotations

import zlib

import numpy as np
from scipy import ndimage
from scipy.special import ndtri

from data_modules.camera import backproject, fill_holes
from data_modules.scene import Frame, Scene
from pvlff.teachers.base import TextAlignedTeacher
from pvlff.teachers.realistic_lseg import mean_colours
from pvlff.teachers.surface_noise import cell_values, noise_spread, smooth_noise
from pvlff.teachers.text import SentenceTextEncoder


class DescribedLSeg(TextAlignedTeacher):
    def __init__(
        self,
        name: str,
        text_encoder: SentenceTextEncoder,
        downscale: int,
        blur_cells: float,
        context_cells: float,
        context_weight: float,
        part_weight: float,
        visible_pixels: float,
        text_share: float,
        gap_rank: int,
        error_share: float,
        small_error_share: float,
        error_scale: float,
        view_share: float,
        error_weight: float,
        confuser_scale: float,
        confusers: int,
        appearance_weight: float,
        appearance_sigma: float,
        noise_rank: int,
        noise_rank_std: float,
        noise_scale: float,
        noise_std: float,
        seed: int,
    ):
        self.name, self.text, self.seed = name, text_encoder, seed
        self.downscale, self.blur_cells = downscale, blur_cells
        self.context_cells, self.context_weight, self.part_weight = context_cells, context_weight, part_weight
        self.visible_pixels, self.text_share, self.gap_rank = visible_pixels, text_share, gap_rank
        self.error_share, self.small_error_share = error_share, small_error_share
        self.error_scale, self.view_share, self.error_weight = error_scale, view_share, error_weight
        self.confuser_scale, self.confusers = confuser_scale, confusers
        self.appearance_weight, self.appearance_sigma = appearance_weight, appearance_sigma
        self.noise_rank, self.noise_rank_std, self.noise_scale = noise_rank, noise_rank_std, noise_scale
        self.noise_std = noise_std
        self.spread = noise_spread(seed)
        self._scene: Scene | None = None

    @property
    def dim(self) -> int:
        return self.text.dim

    def prepare(self, scene: Scene) -> None:
        objects, parts = scene.metadata.get("objects"), scene.metadata.get("parts")
        if scene.part is None or not objects or not parts:
            raise ValueError(
                f"scene {scene.name!r} has no part maps and descriptions (scene.json's metadata.objects and "
                "parts, part/): the described LSeg stand-in builds its features from them; regenerate a built-in "
                "room with pvlff-generate overwrite=true, or use teacher/vl=realistic_lseg, openclip or lseg"
            )
        self._part_object = np.array([p["object"] for p in parts])  # [P]
        self._obj_emb = self.text.encode([o["description"] for o in objects])  # [O, C]
        part_emb = self.text.encode([p["description"] for p in parts])  # [P, C]
        sig = self._obj_emb[self._part_object] + self.part_weight * part_emb
        self._signature = sig / np.linalg.norm(sig, axis=1, keepdims=True)  # [P, C]
        # the modality gap: one unit direction outside the principal subspace of the room's
        # descriptions (a projector, unique whatever basis the SVD returns on this machine)
        rng = np.random.default_rng(self.seed)
        u = np.linalg.svd(np.concatenate([self._obj_emb, part_emb]).T, full_matrices=False)[0]  # [C, O + P]
        top = u[:, : min(self.gap_rank, u.shape[1])]
        gap = (draw := rng.normal(size=self.dim)) - top @ (top.T @ draw)
        self._gap = gap / np.linalg.norm(gap)
        q, _ = np.linalg.qr(rng.normal(size=(self.dim, self.noise_rank)))
        self._noise_axes = q.T  # [r, C] orthonormal
        shown = np.where(scene.part >= 0, self._part_object[np.maximum(scene.part, 0)], -1)  # [N, H, W] objects
        self._obj_colour = mean_colours(shown, scene.rgb, len(objects))  # [O, 3]
        self._room = zlib.crc32(scene.name.encode())
        self._scene = scene

    def __call__(self, frame: Frame) -> np.ndarray:
        if self._scene is None:
            raise RuntimeError("DescribedLSeg.prepare(scene) must be called before the first frame")
        scene = self._scene
        h, w = frame.depth.shape
        size = (max(1, round(h / self.downscale)), max(1, round(w / self.downscale)))
        shows = frame.part >= 0
        part = np.maximum(frame.part, 0)
        obj = np.where(shows, self._part_object[part], -1)  # [H, W] the object each pixel shows

        # content: what the footprint shows, with context where an object is seen small
        content = _cell_mean(np.where(shows[..., None], self._signature[part], 0.0), size)  # [h, w, C]
        content = _blur(content, self.blur_cells)
        seen = np.bincount(obj[shows], minlength=len(self._obj_emb)).astype(np.float64)
        sharp = np.where(shows, (seen / (seen + self.visible_pixels))[np.maximum(obj, 0)], 0.0)  # [H, W]
        clarity = _cell_mean(sharp[..., None], size)
        clarity = _blur(clarity, self.blur_cells)  # [h, w, 1], smooth: no border of any object in it
        context = _blur(content, self.context_cells)
        content = content + self.context_weight * (1.0 - clarity) * context

        # look-alikes: the pixel's colour, and in error regions another object of the room
        rgb = _cell_mean(frame.rgb.astype(np.float64) / 255.0, size)  # [h, w, 3]
        dist = ((rgb[:, :, None] - self._obj_colour) ** 2).sum(-1)  # [h, w, O]
        closeness = np.exp(-(dist - dist.min(-1, keepdims=True)) / (2 * self.appearance_sigma**2))
        closeness /= closeness.sum(-1, keepdims=True)
        scale = np.linalg.norm(content, axis=-1, keepdims=True)
        content = content + self.appearance_weight * scale * (closeness @ self._obj_emb)

        pose = scene.poses[frame.index]
        # the surface a cell shows, where a sensor's depth has holes from the nearest measure
        points = _cell_mean(backproject(fill_holes(frame.depth), scene.intrinsics, scene.ray_transform, pose), size)
        wrong = self._error_field(points, frame.index) < self._threshold(clarity[..., 0])
        confuser = self._confusers(content, dist, points)  # [h, w] an object index
        lean = self.error_weight * scale * self._obj_emb[confuser]
        content = np.where(wrong[..., None], (1 - self.error_weight) * content + lean, content)

        mix = content / np.maximum(np.linalg.norm(content, axis=-1, keepdims=True), 1e-12)
        feats = self.text_share * mix + np.sqrt(1 - self.text_share**2) * self._gap
        feats = feats + self._structured_noise(points, frame.index)
        rng = np.random.default_rng([self.seed, self._room, frame.index])
        return (feats + rng.normal(0.0, self.noise_std, feats.shape)).astype(np.float32)

    def _error_field(self, points: np.ndarray, view: int) -> np.ndarray:
        """[h, w] smooth noise fixed to the surface, `view_share` of it drawn anew per view."""
        field = smooth_noise(points, self.error_scale, self.seed + self._room % 9973)
        if self.view_share > 0:
            field = (1 - self.view_share) * field + self.view_share * _view_noise(points.shape[:2], view, self.seed + 1)
        return field

    def _threshold(self, clarity: np.ndarray) -> np.ndarray:
        """[h, w] the error field's level under which a cell errs: `error_share` of a clearly seen
        surface, up to `small_error_share` where the objects are seen small."""
        share = self.small_error_share + (self.error_share - self.small_error_share) * clarity
        return ndtri(np.clip(share, 1e-6, 0.9)) * self.spread

    def _confusers(self, content: np.ndarray, dist: np.ndarray, points: np.ndarray) -> np.ndarray:
        """[h, w] per cell an object of the room other than what the cell mostly shows: among the
        `confusers` that read most like it and the `confusers` that look most like it, one picked
        per surface cell of `confuser_scale`."""
        reads = content @ self._obj_emb.T  # [h, w, O]
        shown = reads.argmax(-1)
        reads = np.where(np.arange(len(self._obj_emb)) == shown[..., None], -np.inf, reads)
        dist = np.where(np.arange(len(self._obj_emb)) == shown[..., None], np.inf, dist)
        k = min(self.confusers, len(self._obj_emb) - 1)
        candidates = np.concatenate([np.argsort(-reads, -1)[..., :k], np.argsort(dist, -1)[..., :k]], -1)
        pick = (cell_values(points, self.confuser_scale, self.seed + 2) * candidates.shape[-1]).astype(int)
        return np.take_along_axis(candidates, pick[..., None], -1)[..., 0]

    def _structured_noise(self, points: np.ndarray, view: int) -> np.ndarray:
        """[h, w, C] low-rank noise: `noise_rank` smooth fields along fixed axes, each part fixed
        to the surface and part (`view_share`) per view."""
        out = np.zeros((*points.shape[:2], self.dim))
        for k, axis in enumerate(self._noise_axes):
            field = smooth_noise(points, self.noise_scale, self.seed + 31 * (k + 1))
            if self.view_share > 0:
                own = _view_noise(points.shape[:2], view, self.seed + 37 * (k + 1))
                field = (1 - self.view_share) * field + self.view_share * own
            out += (self.noise_rank_std / self.spread) * field[..., None] * axis
        return out


def _cell_mean(x: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """[H, W, K] -> [h, w, K], the mean over each cell of an image `downscale` times larger."""
    h, w = x.shape[:2]
    if h % size[0] or w % size[1]:
        raise ValueError(
            f"a {h}x{w} image does not split into {size[0]}x{size[1]} equal cells: choose another downscale"
        )
    return x.reshape(size[0], h // size[0], size[1], w // size[1], -1).mean((1, 3))


def _blur(x: np.ndarray, cells: float) -> np.ndarray:
    """Gaussian blur of [h, w, K] over its two image axes (edges held)."""
    return ndimage.gaussian_filter(x, (cells, cells, 0), mode="nearest") if cells > 0 else x


def _view_noise(shape: tuple[int, int], view: int, seed: int) -> np.ndarray:
    """[h, w] smooth noise over the image plane of one view (blobs about a sixth of the image)."""
    h, w = shape
    v, u = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    pixels = np.stack([u, v, np.full_like(u, 1000 * view)], -1) / (max(h, w) / 6)
    return smooth_noise(pixels, 1.0, seed)
