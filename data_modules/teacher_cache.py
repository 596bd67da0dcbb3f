"""The on-disk cache of 2D teacher outputs, one entry per (scene, teacher, settings).

```
<cache root>/<scene name>/<teacher name>-<key>/     key = hash of settings (weight files by
                                                    content) and scene fingerprint
  meta.json            kind (features | masks), teacher, settings, scene fingerprint, frames,
                       shapes; written last
  frames/<id>.npy      features: float16 [h, w, C];  masks: uint8 [M, ceil(H*W/8)] packed bits
  code.npz             features: their semantic code (data_modules.semantic_code), fitted on demand
  codes/<id>.npy       features stored as codes (meta stored_code_dim k): float16 [h, w, k]
                       instead of frames/, read decoded through code.npz
```
An entry is built in `<entry>.partial/`, one atomically written file per frame, and renamed
into place once every frame is there: a folder without `.partial` is complete. An interrupted
run leaves the partial folder, and the next run computes only the frames it lacks. One
process at a time builds an entry: `entry_lock` holds `.<entry>.lock` beside it, so a second
process (another sweep job) waits, then finds the entry complete.
Readers memory-map one frame at a time, so reading a frame never loads the others.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from data_modules.atomic import atomic_file
from data_modules.file_identity import by_content
from data_modules.scene import Scene
from data_modules.semantic_code import CODE_FILE, SemanticCode, fit_code, load_code, save_code

KINDS = ("features", "masks")

log = logging.getLogger(__name__)


class CacheError(ValueError):
    """A cache entry is missing, incomplete, or does not match what was asked for."""


def scene_fingerprint(scene: Scene) -> str:
    """A hash of what teachers see of a scene (names, sizes and pixels of every frame)."""
    h = hashlib.sha1()
    h.update(json.dumps([scene.name, list(scene.frame_ids), list(scene.rgb.shape)]).encode())
    h.update(np.ascontiguousarray(scene.rgb).data)
    if scene.semantic is not None:  # the simulated teachers read ground truth too
        h.update(np.ascontiguousarray(scene.semantic).data)
        h.update(np.ascontiguousarray(scene.instance).data)
    if scene.part is not None:  # and the stand-ins that describe a view, the parts and their descriptions
        h.update(np.ascontiguousarray(scene.part).data)
        h.update(json.dumps([scene.metadata.get("objects"), scene.metadata.get("parts")]).encode())
    return h.hexdigest()[:16]


def entry_path(root: Path, scene_name: str, teacher: str, settings: dict, fingerprint: str) -> Path:
    blob = json.dumps({"settings": settings, "scene": fingerprint}, sort_keys=True).encode()
    return Path(root) / scene_name / f"{teacher}-{hashlib.sha1(blob).hexdigest()[:12]}"


def teacher_entry(
    cache_root: Path, scene: Scene, teacher_cfg: DictConfig, fingerprint: str, stored_code_dim: int | None = None
) -> tuple[Path, dict]:
    """Where a teacher's cache entry for a scene lives, and what identifies it: the teacher's
    settings with its weight files by content (data_modules.file_identity), the scene's
    fingerprint; `stored_code_dim` k: a features entry kept as k codes a pixel (an entry of its own)."""
    settings = by_content(OmegaConf.to_container(teacher_cfg, resolve=True), Path(cache_root))
    if stored_code_dim is not None:
        settings = {**settings, "stored_code_dim": stored_code_dim}
    identity = {
        "teacher": teacher_cfg.name,
        "settings": settings,
        "scene": scene.name,
        "scene_fingerprint": fingerprint,
        "frames": list(scene.frame_ids),
    }
    return entry_path(cache_root, scene.name, teacher_cfg.name, settings, fingerprint), identity


def stored_code_dim(meta: dict) -> int | None:
    """k where an entry's identity (or meta.json) says it keeps k codes a pixel, else None."""
    return meta.get("settings", {}).get("stored_code_dim")


def teacher_roles(cfg: DictConfig) -> list[str]:
    """The teacher roles a train config reads: the semantic teacher (vl) and, where the field has
    an instance head, the mask teacher (instance)."""
    return ["vl", "instance"] if cfg.model.instance_feature else ["vl"]


def open_teacher(
    cache_root: Path,
    teacher_cfg: DictConfig | None,
    role: str,
    scene: Scene,
    fingerprint: str,
    stored_code_dim: int | None = None,
):
    """The cache entry of a teacher (`role`: vl or instance; a vl entry kept as `stored_code_dim`
    codes), None without a teacher, or a clear error if it was never computed."""
    if teacher_cfg is None:
        return None
    path, _ = teacher_entry(
        Path(cache_root), scene, teacher_cfg, fingerprint, stored_code_dim if role == "vl" else None
    )
    if not path.is_dir():
        others = sorted(p.name for p in path.parent.glob(f"{teacher_cfg.name}-*")) if path.parent.is_dir() else []
        raise CacheError(
            f"{path}: no {role} cache for teacher {teacher_cfg.name!r} with these settings on {scene.name!r} "
            f"(found: {others or 'none'}); run pvlff-precompute with the same data and teacher settings"
        )
    return (FeatureCache if role == "vl" else MaskCache)(path)


@contextmanager
def entry_lock(path: Path) -> Iterator[None]:
    """Hold the lock of the entry at `path` (an exclusive flock, released when the process dies),
    waiting for another process that holds it."""
    lock_path = Path(path).with_name(f".{Path(path).name}.lock")
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("%s: another process is computing this entry; waiting for it", path)
            fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _read_meta(path: Path) -> dict:
    meta_path = path / "meta.json"
    if not meta_path.is_file():
        raise CacheError(f"{meta_path}: missing; not a teacher cache entry")
    try:
        return json.loads(meta_path.read_text())
    except json.JSONDecodeError as e:
        raise CacheError(f"{meta_path}: not valid JSON ({e})") from None


def _matches(meta: dict, identity: dict) -> bool:
    return all(meta.get(k) == v for k, v in identity.items())


class CacheWriter:
    """Builds one entry frame by frame; `finish()` makes it visible.

    `identity` (kind, teacher, settings, scene fingerprint, frames) is what the entry is of;
    `finish` adds what is learnt while computing (shapes)."""

    def __init__(self, path: Path, identity: dict):
        if identity["kind"] not in KINDS:
            raise ValueError(f"cache kind must be one of {KINDS}, got {identity['kind']!r}")
        self.path = Path(path)
        self.partial = self.path.with_name(self.path.name + ".partial")
        self.meta = identity
        # an entry stored as codes: the teacher's frames are written to frames/ first, then encoded
        # into codes/ (what the finished entry keeps)
        self.stored_code_dim = stored_code_dim(identity)
        self.folder = "codes" if self.stored_code_dim else "frames"
        for folder in {"frames", self.folder}:
            (self.partial / folder).mkdir(parents=True, exist_ok=True)
        started = self.partial / "meta.json"
        if started.is_file() and not _matches(json.loads(started.read_text()), identity):
            raise CacheError(f"{started}: an unfinished entry with other settings is in the way; delete {self.partial}")
        with atomic_file(started) as tmp:
            tmp.write_text(json.dumps(identity, indent=1))

    def _frame_path(self, frame_id: str, folder: str) -> Path:
        return self.partial / folder / f"{frame_id}.npy"

    def missing(self, folder: str | None = None) -> list[int]:
        """Indices of frames not written yet to `folder` (default: what the entry keeps)."""
        folder = folder or self.folder
        return [i for i, f in enumerate(self.meta["frames"]) if not self._frame_path(f, folder).is_file()]

    def write(self, index: int, array: np.ndarray, folder: str | None = None) -> None:
        with atomic_file(self._frame_path(self.meta["frames"][index], folder or self.folder)) as tmp:
            np.save(tmp, array)

    def read(self, index: int, folder: str | None = None) -> np.ndarray:
        """A frame written by this or an interrupted earlier run."""
        return np.load(self._frame_path(self.meta["frames"][index], folder or self.folder), mmap_mode="r")

    def finish(self, extra: dict) -> Path:
        """Record `extra` in meta.json and move the complete entry into place (an entry stored as
        codes drops the teacher's full frames after)."""
        if self.missing():
            raise CacheError(f"{self.partial}: {len(self.missing())} frames still missing")
        with atomic_file(self.partial / "meta.json") as tmp:
            tmp.write_text(json.dumps({**self.meta, **extra}, indent=1))
        os.replace(self.partial, self.path)
        if self.folder != "frames":
            shutil.rmtree(self.path / "frames")
        return self.path


def open_writer(path: Path, identity: dict) -> CacheWriter | None:
    """A writer for a new or unfinished entry, or None if the entry is already complete."""
    if Path(path).is_dir():
        if not _matches(_read_meta(Path(path)), identity):
            raise CacheError(f"{path}: holds an entry written by other settings; not overwriting it")
        return None
    return CacheWriter(path, identity)


class _Entry:
    def __init__(self, path: Path, kind: str):
        self.path = Path(path)
        if self.path.with_name(self.path.name + ".partial").is_dir() and not self.path.is_dir():
            raise CacheError(f"{self.path}: unfinished (only {self.path.name}.partial exists); rerun pvlff-precompute")
        self.meta = _read_meta(self.path)
        if self.meta.get("kind") != kind:
            raise CacheError(f"{self.path}: a {self.meta.get('kind')!r} entry, expected {kind!r}")
        self.frames: list[str] = self.meta["frames"]
        self.stored_code_dim = stored_code_dim(self.meta)  # features only
        self.folder = "codes" if self.stored_code_dim else "frames"
        self._maps: dict[int, np.ndarray] = {}  # opened once: a training step reads several frames

    def __len__(self) -> int:
        return len(self.frames)

    def _load(self, index: int) -> np.ndarray:
        if index not in self._maps:
            path = self.path / self.folder / f"{self.frames[index]}.npy"
            try:
                self._maps[index] = np.load(path, mmap_mode="r")
            except (OSError, ValueError) as e:
                raise CacheError(f"{path}: cannot be read ({e})") from None
        return self._maps[index]


class FeatureCache(_Entry):
    """Read a features entry: `frame(i)` is [h, w, C], a read-only memory map (float16) or, where
    the entry keeps codes, the codes decoded (float32); `cells` reads some pixels' features."""

    def __init__(self, path: Path):
        super().__init__(path, "features")
        self.shape = tuple(self.meta["shape"])  # (h, w, C)
        self._stored_shape = (*self.shape[:2], self.stored_code_dim or self.shape[2])
        self._code: SemanticCode | None = None

    def stored(self, index: int) -> np.ndarray:
        """What the entry keeps of frame `index`: features [h, w, C] or codes [h, w, k], float16."""
        fresh = index not in self._maps
        arr = self._load(index)
        if arr.shape != self._stored_shape or arr.dtype != np.float16:
            raise CacheError(
                f"{self.path}: frame {self.frames[index]} is {arr.dtype} {arr.shape}, "
                f"expected float16 {self._stored_shape}"
            )
        if fresh and not np.isfinite(arr).all():  # once a frame: NaN features would make every loss NaN
            raise CacheError(f"{self.path}: frame {self.frames[index]} has NaN or inf features; recompute the entry")
        return arr

    def frame(self, index: int) -> np.ndarray:
        stored = self.stored(index)
        return self.code().decode(stored) if self.stored_code_dim else stored

    def cells(self, index: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Features [n, C] float32 of the cells (rows [n], cols [n]) of frame `index`."""
        stored = self.stored(index)[rows, cols]
        return self.code().decode(stored) if self.stored_code_dim else np.asarray(stored, np.float32)

    def code(self) -> SemanticCode:
        """The entry's semantic code: read from code.npz, or fitted to every frame and written there
        first (one process at a time)."""
        if self._code is None:
            path = self.path / CODE_FILE
            if not path.is_file():
                if self.stored_code_dim:
                    raise CacheError(f"{path}: missing, so the entry's codes cannot be decoded; recompute the entry")
                with entry_lock(self.path):
                    if not path.is_file():
                        log.info("%s: fitting the semantic code (principal axes of %d frames)", self.path, len(self))
                        save_code(path, fit_code((self.stored(i) for i in range(len(self))), self.shape[2]))
            self._code = load_code(path, self.shape[2])
        return self._code


class MaskCache(_Entry):
    """Read a masks entry: `frame(i)` unpacks one frame's masks to [M, H, W] bool."""

    def __init__(self, path: Path):
        super().__init__(path, "masks")
        self.image_size = tuple(self.meta["image_size"])  # (H, W)
        self._areas: dict[int, np.ndarray] = {}

    def packed(self, index: int) -> np.ndarray:
        """[M, ceil(H*W/8)] uint8 (memory-mapped)."""
        return self._load(index)

    def frame(self, index: int) -> np.ndarray:
        return unpack_masks(self._load(index), self.image_size)

    def some(self, index: int, which: np.ndarray) -> np.ndarray:
        """Masks `which` [K] (indices into the frame's masks) of one frame, unpacked to [K, H, W] bool."""
        return unpack_masks(self._load(index)[which], self.image_size)

    def areas(self, index: int) -> np.ndarray:
        """[M] pixel count of each of a frame's masks (counted from the packed bits once)."""
        if index not in self._areas:
            self._areas[index] = np.bitwise_count(np.asarray(self._load(index))).sum(1, dtype=np.int64)
        return self._areas[index]


def pack_masks(masks: np.ndarray) -> np.ndarray:
    """[M, H, W] bool -> [M, ceil(H*W/8)] uint8."""
    return np.packbits(masks.reshape(len(masks), -1), axis=1)


def unpack_masks(packed: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
    """[M, ceil(H*W/8)] uint8 -> [M, H, W] bool; the inverse of `pack_masks`."""
    h, w = image_size
    return np.unpackbits(packed, axis=1, count=h * w).reshape(len(packed), h, w).astype(bool)
