"""The built-in scene layout: what `pvlff-generate` writes, and its reader.

```
<scene>/
  scene.json          format, version, name, width, height, intrinsics [3x3] (pixel centres at
                      +0.5), ray_transform [3x3] (identity: pinhole; absent in older scenes),
                      frames [ids], split {train, test}, classes, instances {id: class},
                      points (file name or null), settings (what generated it)
  rgb/<id>.png        uint8 RGB
  depth/<id>.npy      float32 [H, W], planar z-depth in metres, 0 = invalid (NaN too, as a sensor gives it)
  pose/<id>.txt       4x4 camera-to-world, OpenCV axes, metres
  semantic/<id>.png   uint8 or uint16 class ids (optional, with instance/)
  instance/<id>.png   uint16 scene-consistent instance ids, 0 = none
  part/<id>.png       uint16 the part each pixel shows, 1 + its index in metadata.parts, 0 = none
                      (optional, with semantic/; metadata.objects and .parts describe them)
  points.ply          labelled surface points: x y z, red green blue, label, instance, and part
                      (the index in metadata.parts, -1 = none) where the scene has parts (optional)
  truth/pose/<id>.txt   a simulated sensor's true poses, where it perturbed them (scoring only)
  truth/depth/<id>.npy  a simulated sensor's exact depth, where it perturbed it (scoring only)
  contact_sheet.png   a picture of a few views with their labels
```
scene.json is written last and the folder appears in one rename, so a folder with a scene.json
is complete.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from data_modules.atomic import atomic_directory
from data_modules.camera import PINHOLE
from data_modules.classes import ClassSet
from data_modules.ply import PlyError, read_ply_vertices, write_ply
from data_modules.readers.frames import check_rigid, need, read_image, read_json, stack_consumed
from data_modules.scene import LabelledPoints, Scene, SceneFormatError

FORMAT, VERSION = "pvlff-scene", 1
MANIFEST = "scene.json"


def write_scene(scene: Scene, directory: Path, settings: dict) -> None:
    """Write `scene` to `directory` atomically (replacing what was there)."""
    with atomic_directory(directory) as tmp:
        labels = ("semantic", "instance") if scene.semantic is not None else ()
        truth = tuple(
            f"truth/{k}" for k, v in (("pose", scene.true_poses), ("depth", scene.true_depth)) if v is not None
        )
        for sub in ("rgb", "depth", "pose") + labels + (("part",) if scene.part is not None else ()) + truth:
            (tmp / sub).mkdir(parents=True)
        for i, fid in enumerate(scene.frame_ids):
            cv2.imwrite(str(tmp / "rgb" / f"{fid}.png"), cv2.cvtColor(scene.rgb[i], cv2.COLOR_RGB2BGR))
            np.save(tmp / "depth" / f"{fid}.npy", scene.depth[i].astype(np.float32))
            np.savetxt(tmp / "pose" / f"{fid}.txt", scene.poses[i], fmt="%.10f")
            if scene.semantic is not None:
                cv2.imwrite(
                    str(tmp / "semantic" / f"{fid}.png"),
                    scene.semantic[i].astype(np.uint8 if len(scene.classes) < 256 else np.uint16),
                )
                cv2.imwrite(str(tmp / "instance" / f"{fid}.png"), scene.instance[i].astype(np.uint16))
            if scene.part is not None:
                cv2.imwrite(str(tmp / "part" / f"{fid}.png"), (scene.part[i] + 1).astype(np.uint16))
            if scene.true_poses is not None:
                np.savetxt(tmp / "truth" / "pose" / f"{fid}.txt", scene.true_poses[i], fmt="%.10f")
            if scene.true_depth is not None:
                np.save(tmp / "truth" / "depth" / f"{fid}.npy", scene.true_depth[i].astype(np.float32))
        if scene.points is not None:
            write_labelled_points(tmp / "points.ply", scene.points)
        h, w = scene.image_size
        manifest = {
            "format": FORMAT,
            "version": VERSION,
            "name": scene.name,
            "width": w,
            "height": h,
            "intrinsics": scene.intrinsics.tolist(),
            "ray_transform": scene.ray_transform.tolist(),
            "frames": list(scene.frame_ids),
            "split": {k: v.tolist() for k, v in scene.split.items()},
            "classes": scene.classes.to_config() if scene.classes is not None else None,
            "points": "points.ply" if scene.points is not None else None,
            "metadata": scene.metadata,
            "settings": settings,
        }
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1))


def read_manifest(directory: Path) -> dict:
    """The parsed scene.json of a built-in scene folder, checked for format and version."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SceneFormatError(f"{directory}: scene folder does not exist (generate it with pvlff-generate)")
    path = directory / MANIFEST
    manifest = read_json(path, f"a built-in scene folder has a {MANIFEST} written last")
    if manifest.get("format") != FORMAT or manifest.get("version") != VERSION:
        raise SceneFormatError(
            f"{path}: expected format {FORMAT!r} version {VERSION}, got {manifest.get('format')!r} "
            f"version {manifest.get('version')!r}"
        )
    missing = {"name", "width", "height", "intrinsics", "frames", "split", "classes", "points"} - manifest.keys()
    if missing:
        raise SceneFormatError(f"{path}: missing keys {sorted(missing)}")
    return manifest


def _need(path: Path) -> Path:
    return need(path, f"every frame listed in {MANIFEST} needs it")


def _image(path: Path, shape: tuple[int, ...], dtypes: tuple[type, ...]) -> np.ndarray:
    img = read_image(path, dtypes, shape[2] if len(shape) == 3 else None, f"every frame listed in {MANIFEST} needs it")
    if img.shape != shape:
        raise SceneFormatError(f"{path}: expected shape {shape}, got {img.shape}")
    return img


def _pose(path: Path) -> np.ndarray:
    try:
        pose = np.loadtxt(_need(path))
    except ValueError as e:
        raise SceneFormatError(f"{path}: not a 4x4 matrix of numbers ({e})") from None
    return check_rigid(pose, str(path))


def _depth(path: Path, shape: tuple[int, int]) -> np.ndarray:
    try:
        depth = np.load(_need(path), allow_pickle=False)
    except ValueError as e:
        raise SceneFormatError(f"{path}: not a .npy array ({e})") from None
    if depth.dtype != np.float32 or depth.shape != shape:
        raise SceneFormatError(
            f"{path}: expected float32 metres of shape {shape}, got {depth.dtype} of shape {depth.shape}"
        )
    return depth  # NaN, infinite or negative depth is screened as the room opens (readers.screening)


def _parts(path: Path, shape: tuple[int, int], count: int) -> np.ndarray:
    """[H, W] int32 the part each pixel shows (-1: none) from its 1-based PNG."""
    stored = _image(path, shape, (np.uint16,))
    if stored.max() > count:
        raise SceneFormatError(f"{path}: part {stored.max() - 1} is not among the {count} parts of metadata.parts")
    return stored.astype(np.int32) - 1


def write_labelled_points(path: Path, p: LabelledPoints) -> None:
    """points.ply: x, y, z, red, green, blue, label (class id), instance (id, 0 = none), and
    part (-1 = none) where the points have parts."""
    vertices = {
        "x": p.xyz[:, 0],
        "y": p.xyz[:, 1],
        "z": p.xyz[:, 2],
        "red": p.rgb[:, 0],
        "green": p.rgb[:, 1],
        "blue": p.rgb[:, 2],
        "label": p.semantic.astype(np.uint16),
        "instance": p.instance.astype(np.uint16),
    }
    write_ply(path, vertices if p.part is None else {**vertices, "part": p.part.astype(np.int32)})


def read_labelled_points(path: Path, classes: ClassSet) -> LabelledPoints:
    try:
        v = read_ply_vertices(_need(path))
    except PlyError as e:
        raise SceneFormatError(str(e)) from None
    missing = {"x", "y", "z", "red", "green", "blue", "label", "instance"} - v.keys()
    if missing:
        raise SceneFormatError(f"{path}: vertex properties {sorted(missing)} missing")
    if len(v["label"]) and v["label"].max() >= len(classes):
        raise SceneFormatError(
            f"{path}: label {v['label'].max()} is not a class of {classes.name!r} ({len(classes)} classes)"
        )
    return LabelledPoints(
        xyz=np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float32),
        rgb=np.stack([v["red"], v["green"], v["blue"]], axis=1).astype(np.uint8),
        semantic=v["label"].astype(np.int32),
        instance=v["instance"].astype(np.int32),
        part=v["part"].astype(np.int32) if "part" in v else None,
    )


def read_scene(path: Path) -> Scene:
    """Read a built-in scene folder, checking every file against scene.json."""
    directory = Path(path)
    manifest = read_manifest(directory)
    h, w = int(manifest["height"]), int(manifest["width"])
    frames = [str(f) for f in manifest["frames"]]
    if not frames:
        raise SceneFormatError(f"{directory / MANIFEST}: lists no frames")
    twice = sorted({f for f in frames if frames.count(f) > 1})
    if twice:
        raise SceneFormatError(f"{directory / MANIFEST}: lists frame {twice[0]!r} more than once")
    classes = ClassSet.from_config(manifest["classes"]) if manifest["classes"] is not None else None
    labelled = classes is not None and (directory / "semantic").is_dir()
    with_parts = labelled and (directory / "part").is_dir()
    true_poses, true_depth = (directory / "truth" / k for k in ("pose", "depth"))
    rgb, depth, poses, semantic, instance, part, truth_p, truth_d = [], [], [], [], [], [], [], []
    for fid in frames:
        if true_poses.is_dir():
            truth_p.append(_pose(true_poses / f"{fid}.txt"))
        if true_depth.is_dir():
            truth_d.append(_depth(true_depth / f"{fid}.npy", (h, w)))
        rgb.append(_image(directory / "rgb" / f"{fid}.png", (h, w, 3), (np.uint8,)))
        depth.append(_depth(directory / "depth" / f"{fid}.npy", (h, w)))
        poses.append(_pose(directory / "pose" / f"{fid}.txt"))
        if labelled:
            sem_path = directory / "semantic" / f"{fid}.png"
            sem = _image(sem_path, (h, w), (np.uint8, np.uint16))
            if sem.max() >= len(classes):
                raise SceneFormatError(
                    f"{sem_path}: class id {sem.max()} is not in {classes.name!r} ({len(classes)} classes)"
                )
            semantic.append(sem)
            instance.append(_image(directory / "instance" / f"{fid}.png", (h, w), (np.uint16, np.uint8)))
        if with_parts:
            part.append(_parts(directory / "part" / f"{fid}.png", (h, w), len(manifest["metadata"].get("parts", []))))
    split = {k: np.asarray(manifest["split"].get(k, []), dtype=np.int64) for k in ("train", "test")}
    if np.intersect1d(split["train"], split["test"]).size:
        raise SceneFormatError(f"{directory / MANIFEST}: train and test splits share frames")
    try:
        return Scene(
            name=str(manifest["name"]),
            frame_ids=tuple(frames),
            rgb=stack_consumed(rgb, np.uint8),
            depth=stack_consumed(depth, np.float32),
            intrinsics=np.asarray(manifest["intrinsics"], dtype=np.float64),
            poses=np.stack(poses),
            split=split,
            # scenes written before cameras had a ray transform are all pinhole
            ray_transform=np.asarray(manifest.get("ray_transform", PINHOLE), dtype=np.float64),
            classes=classes,
            semantic=stack_consumed(semantic, np.int32) if labelled else None,
            instance=stack_consumed(instance, np.int32) if labelled else None,
            part=stack_consumed(part, np.int32) if with_parts else None,
            points=read_labelled_points(directory / manifest["points"], classes) if manifest["points"] else None,
            metadata=manifest.get("metadata", {}),
            true_poses=np.stack(truth_p) if truth_p else None,
            true_depth=stack_consumed(truth_d, np.float32) if truth_d else None,
        )
    except ValueError as e:
        raise SceneFormatError(f"{directory / MANIFEST}: {e}") from None
