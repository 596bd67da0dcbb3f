"""Decoded frames of a large room, kept on disk and read memory-mapped.

A room of a real dataset's size decodes to gigabytes (a Replica sequence, 900 frames of 640x480:
0.8 GB of colour, 1.1 GB of depth, 1.1 GB each of class and instance ids), and every stage opens
the whole room. So the first read of a room at least `min_mb` large decodes it once into a store
folder of .npy arrays, and every later read (any stage, any process) opens them memory-mapped: a
page is read when a batch touches it and may be dropped again by the OS. Smaller rooms are read
into memory as before.

```
<store_dir>/<source name>-<key>/
  scene.json       name, frame ids, camera, split, classes, metadata; written last
  rgb.npy ...      the Scene's arrays (rgb, depth, poses, semantic, instance, part, sparse_points,
                   points_xyz, points_rgb, points_semantic, points_instance, points_part), where present
```
The key hashes the reader's settings and the size and modification time of every file under the
files and folders they name, so an edited or regenerated frame gets a new store. The folder appears
in one rename, written once where two processes decode the same room together.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from data_modules.atomic import atomic_directory
from data_modules.classes import ClassSet
from data_modules.readers.frames import read_json
from data_modules.readers.screening import Screening, screen_frames
from data_modules.scene import LabelledPoints, Scene, SceneFormatError
from data_modules.teacher_cache import entry_lock

log = logging.getLogger(__name__)

MANIFEST = "scene.json"
ARRAYS = ("rgb", "depth", "poses", "semantic", "instance", "part", "sparse_points", "true_poses", "true_depth")
POINT_ARRAYS = ("xyz", "rgb", "semantic", "instance", "part")


def open_scene(reader: DictConfig, store: DictConfig | None, screening: DictConfig | None) -> Scene:
    """The Scene of `reader` (a reader's config with its `_target_`), its faulty frames screened
    (`screening`, data_modules.readers.screening; null: as read); with `store` ({store_dir,
    min_mb}; null: always in memory) a room of at least min_mb is read memory-mapped from its store
    (screened before it is stored)."""

    def read() -> Scene:
        scene = instantiate(reader)
        return scene if screening is None else screen_frames(scene, Screening(**screening))

    if store is None:
        return read()
    settings = OmegaConf.to_container(reader, resolve=True)
    screened = OmegaConf.to_container(screening) if screening is not None else None
    folder = Path(store.store_dir) / f"{_source_name(settings)}-{_key(settings, screened)}"
    if not (folder / MANIFEST).is_file():
        scene = read()
        size_mb = _decoded_bytes(scene) / 2**20
        if size_mb < store.min_mb:
            return scene
        with entry_lock(folder):  # a second process decoding the same room writes it once
            if not (folder / MANIFEST).is_file():
                log.info("%s: %.0f MB decoded; keeping it memory-mapped in %s", scene.name, size_mb, folder)
                write_store(scene, folder)
        del scene
    return read_store(folder)


def _source_name(settings: dict) -> str:
    path = settings.get("path")
    return Path(path).name if path else settings["_target_"].rsplit(".", 1)[-1]


def _key(settings: dict, screening: dict | None) -> str:
    """sha1 of the settings, the screening's and (name, size, mtime) of every file under the paths
    the settings name."""
    files = []
    for value in settings.values():
        if isinstance(value, str) and os.path.exists(value):
            root = Path(value)
            for f in sorted(root.rglob("*")) if root.is_dir() else [root]:
                if f.is_file():
                    stat = f.stat()
                    files.append([str(f), stat.st_size, stat.st_mtime_ns])
    blob = {"settings": settings, "files": files} | ({"screening": screening} if screening is not None else {})
    blob = json.dumps(blob, sort_keys=True, default=str).encode()
    return hashlib.sha1(blob).hexdigest()[:12]


def _decoded_bytes(scene: Scene) -> int:
    return sum(getattr(scene, name).nbytes for name in ARRAYS if getattr(scene, name) is not None)


def write_store(scene: Scene, folder: Path) -> None:
    with atomic_directory(folder) as tmp:
        for name in ARRAYS:
            if getattr(scene, name) is not None:
                np.save(tmp / f"{name}.npy", getattr(scene, name))
        if scene.points is not None:
            for name in POINT_ARRAYS:
                if getattr(scene.points, name) is not None:
                    np.save(tmp / f"points_{name}.npy", getattr(scene.points, name))
        manifest = {
            "name": scene.name,
            "frame_ids": list(scene.frame_ids),
            "intrinsics": scene.intrinsics.tolist(),
            "ray_transform": scene.ray_transform.tolist(),
            "split": {k: v.tolist() for k, v in scene.split.items()},
            "classes": scene.classes.to_config() if scene.classes is not None else None,
            "metadata": scene.metadata,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest))


def read_store(folder: Path) -> Scene:
    """The Scene of a store folder, its arrays memory-mapped (read-only)."""
    manifest = read_json(folder / MANIFEST, "a frame store has its scene.json written last")

    def array(name: str) -> np.ndarray | None:
        path = folder / f"{name}.npy"
        if not path.is_file():
            return None
        try:
            return np.load(path, mmap_mode="r")
        except ValueError as e:
            raise SceneFormatError(
                f"{path}: not a .npy array ({e}); remove {folder} to decode the room again"
            ) from None

    points = None
    if (folder / "points_xyz.npy").is_file():
        points = LabelledPoints(**{name: array(f"points_{name}") for name in POINT_ARRAYS})
    return Scene(
        name=manifest["name"],
        frame_ids=tuple(manifest["frame_ids"]),
        rgb=array("rgb"),
        depth=array("depth"),
        intrinsics=np.asarray(manifest["intrinsics"], dtype=np.float64),
        poses=np.array(array("poses")),  # small, and read by torch, which wants it writable
        split={k: np.asarray(v, dtype=np.int64) for k, v in manifest["split"].items()},
        ray_transform=np.asarray(manifest["ray_transform"], dtype=np.float64),
        classes=ClassSet.from_config(manifest["classes"]) if manifest["classes"] is not None else None,
        semantic=array("semantic"),
        instance=array("instance"),
        part=array("part"),
        points=points,
        sparse_points=array("sparse_points"),
        metadata=manifest["metadata"],
        true_poses=array("true_poses"),
        true_depth=array("true_depth"),
    )
