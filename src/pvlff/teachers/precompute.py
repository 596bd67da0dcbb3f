"""Running the configured 2D teachers over every frame of a scene and caching their outputs
(see data_modules.teacher_cache)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig
from tqdm import tqdm

from data_modules.atomic import atomic_file
from data_modules.frame_store import open_scene
from data_modules.scene import Scene
from data_modules.semantic_code import CODE_FILE, fit_code, load_code, save_code
from data_modules.teacher_cache import (
    CacheError,
    entry_lock,
    open_writer,
    pack_masks,
    scene_fingerprint,
    teacher_entry,
    teacher_roles,
    unpack_masks,
)
from pvlff.viz.teacher_preview import write_teacher_preview

log = logging.getLogger(__name__)

ROLES = {"vl": "features", "instance": "masks"}  # teacher config group -> cache kind


def _checked(kind: str, output: np.ndarray, teacher, scene: Scene, index: int) -> np.ndarray:
    where = f"teacher {teacher.name!r} on frame {scene.frame_ids[index]} of {scene.name!r}"
    if kind == "features":
        if output.ndim != 3 or output.shape[2] != teacher.dim or not np.isfinite(output).all():
            raise ValueError(f"{where}: expected finite features [h, w, {teacher.dim}], got {output.shape}")
        return output.astype(np.float16)
    if output.ndim != 3 or output.shape[1:] != scene.image_size or output.dtype != bool:
        h, w = scene.image_size
        raise ValueError(f"{where}: expected bool masks [M, {h}, {w}], got {output.dtype} {output.shape}")
    return pack_masks(output)


def run_teacher(
    kind: str,
    teacher_cfg: DictConfig,
    scene: Scene,
    fingerprint: str,
    cache_root: Path,
    progress: bool,
    previews: int,
    stored_code_dim: int | None = None,
) -> Path:
    """Compute the frames a teacher's entry lacks, then finish the entry with its picture (`previews`
    frames shown); a features entry with `stored_code_dim` k keeps k codes a pixel. One process at
    a time (others wait, then reuse the entry)."""
    path, identity = teacher_entry(Path(cache_root), scene, teacher_cfg, fingerprint, stored_code_dim)
    with entry_lock(path):
        return _fill_entry(kind, teacher_cfg, scene, path, identity, progress, previews)


def _fill_entry(
    kind: str, teacher_cfg: DictConfig, scene: Scene, path: Path, identity: dict, progress: bool, previews: int
) -> Path:
    writer = open_writer(path, {"kind": kind, **identity})
    if writer is None:
        log.info("%s: up to date (%s)", teacher_cfg.name, path)
        return path
    todo = writer.missing("frames")  # the teacher's own frames (an entry of codes encodes them after)
    if len(todo) < scene.num_frames:
        log.info(
            "%s: resuming, %d of %d frames already done",
            teacher_cfg.name,
            scene.num_frames - len(todo),
            scene.num_frames,
        )
    teacher = instantiate(teacher_cfg)
    k = writer.stored_code_dim
    if k is not None and not 0 < k <= teacher.dim:  # before the teacher runs, not after every frame
        raise ValueError(f"vl_cache_code_dim={k}: must lie in 1..{teacher.dim}, the teacher's width (or null)")
    teacher.prepare(scene)
    start = time.perf_counter()
    for i in tqdm(todo, desc=f"{teacher.name} ({kind})", unit="frame", disable=not progress):
        writer.write(i, _checked(kind, teacher(scene.frame(i)), teacher, scene, i), "frames")
    seconds = time.perf_counter() - start

    first = writer.read(0, "frames")
    if kind == "features":
        odd = [scene.frame_ids[i] for i in range(scene.num_frames) if writer.read(i, "frames").shape != first.shape]
        if odd:
            raise ValueError(
                f"teacher {teacher.name!r} gave features of differing sizes on {scene.name!r}: frames {odd[:5]} "
                f"differ from {first.shape} of frame {scene.frame_ids[0]} (frames of differing sizes?)"
            )
        extra = {"shape": list(first.shape), "dtype": "float16", "has_text": teacher.has_text}
    else:
        counts = [len(writer.read(i)) for i in range(scene.num_frames)]
        extra = {"image_size": list(scene.image_size), "masks_per_frame": counts}
    shown = np.linspace(0, scene.num_frames - 1, min(previews, scene.num_frames)).round().astype(int)
    outputs = {int(i): _unpacked(kind, writer.read(i, "frames"), scene) for i in shown}
    with atomic_file(writer.partial / "preview.png") as tmp:
        write_teacher_preview(scene, kind, outputs, teacher, tmp)
    if writer.stored_code_dim:
        _encode(writer, scene.num_frames, first.shape[2])
    path = writer.finish({**extra, "seconds_per_frame": seconds / max(len(todo), 1)})
    log.info("%s: wrote %s (%.3f s per frame)", teacher.name, path, seconds / max(len(todo), 1))
    return path


def _encode(writer, num_frames: int, width: int) -> None:
    """Fit the semantic code to the teacher's frames (once) and write each frame's codes."""
    code_path = writer.partial / CODE_FILE
    if not code_path.is_file():
        save_code(code_path, fit_code((writer.read(i, "frames") for i in range(num_frames)), width))
    code, k = load_code(code_path, width), writer.stored_code_dim
    for i in writer.missing():
        writer.write(i, code.encode(writer.read(i, "frames"), k).astype(np.float16))
    log.info("%s: stored as %d codes a pixel (%.1f%% of the variance)", writer.path.name, k, 100 * code.explained(k))


def _unpacked(kind: str, stored: np.ndarray, scene: Scene) -> np.ndarray:
    if kind == "features":
        return np.asarray(stored, dtype=np.float32)
    return unpack_masks(stored, scene.image_size)


def precompute(cfg: DictConfig) -> dict[str, Path]:
    """Run every configured teacher (`teacher.vl`, `teacher.instance`) over the scene of
    `cfg.data`; returns the cache entry of each."""
    scene = open_scene(cfg.data.reader, cfg.data.frames, cfg.data.screening)
    fingerprint = scene_fingerprint(scene)
    entries = {}
    for role, kind in ROLES.items():
        teacher_cfg = cfg.teacher.get(role)
        if teacher_cfg is not None:
            code_dim = cfg.vl_cache_code_dim if role == "vl" else None
            entries[role] = run_teacher(
                kind, teacher_cfg, scene, fingerprint, cfg.cache_root, cfg.progress, cfg.preview_frames, code_dim
            )
    if not entries:
        raise CacheError("no teacher configured: set teacher/vl=... and/or teacher/instance=...")
    return entries


def compute_missing_teachers(cfg: DictConfig, scene: Scene, fingerprint: str) -> None:
    """Before training (`cfg`: a train config): compute each teacher entry the run reads that is
    not in the cache yet, as pvlff-precompute does; entries already there are left alone."""
    for role in teacher_roles(cfg):
        teacher_cfg = cfg.teacher.get(role)
        if teacher_cfg is None:
            continue
        code_dim = cfg.vl_cache_code_dim if role == "vl" else None
        path, _ = teacher_entry(Path(cfg.cache_root), scene, teacher_cfg, fingerprint, code_dim)
        if not path.is_dir():
            log.info("%s: not cached yet for %s; computing it now", teacher_cfg.name, scene.name)
            c = cfg.teacher_caches
            run_teacher(
                ROLES[role], teacher_cfg, scene, fingerprint, cfg.cache_root, c.progress, c.preview_frames, code_dim
            )
