"""Posed captures in nerfstudio's format (what `ns-process-data` writes from COLMAP, Polycam,
Record3D, Metashape), read into pvlff's convention once, and any Scene written in it:

```
<capture>/transforms.json   intrinsics (top level or per frame), frames [{file_path,
                            transform_matrix, depth_file_path?}], applied_transform
<capture>/images/...        colour, the paths relative to the json's folder
<capture>/depth/...         optional: 16-bit PNG (x depth_unit_scale_factor: nerfstudio's 1e-3,
                            millimetres) or .npy
<capture>/sparse_pc.ply     optional (`ply_file_path`): COLMAP's points, which bound a scene
                            without depth
```
Conventions (docs.nerf.studio, "Data conventions"): camera-to-world `transform_matrix` with
OpenGL camera axes (+x right, +y up, +z back), turned into OpenCV's here; intrinsics `fl_x, fl_y,
cx, cy, w, h` in pixel coordinates whose pixel centres are at +0.5 (a ray "for pixel (0, 0)" goes
through that pixel's centre), as in pvlff; `camera_model` PINHOLE (or COLMAP's SIMPLE_PINHOLE),
OPENCV (or SIMPLE_RADIAL / RADIAL: `k1, k2, k3, p1, p2`) or OPENCV_FISHEYE (`k1..k4`). Distorted
or differently calibrated frames are remapped once into one pinhole camera (the first frame's,
cropped to valid pixels where it is distorted): colour bilinear, depth and labels nearest.

Scale: nerfstudio turns depth into the poses' units with `depth_unit_scale_factor`, so with
depth the poses are in metres; without depth the poses' unit is unknown (COLMAP's is arbitrary)
unless `metres_per_unit` says it, and the scene is read in its own units with a warning.

pvlff's own keys (ignored by nerfstudio) carry what the format has no place for, so that a
built-in scene makes the round trip: per frame `pvlff_semantic_path` and `pvlff_instance_path`
(16-bit PNG class and instance ids) and `pvlff_part_path` (1 + the part, 0 none), and top-level
`pvlff` {classes, split, points, name, objects, parts}.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import cv2
import numpy as np

from data_modules.atomic import atomic_directory, atomic_file
from data_modules.camera import PINHOLE
from data_modules.classes import ClassSet
from data_modules.ply import PlyError, read_ply_vertices
from data_modules.readers.builtin import read_labelled_points, write_labelled_points
from data_modules.readers.frames import (
    check_rigid,
    every_kth_split,
    need,
    output_size,
    read_image,
    read_json,
    resize_colour,
    resize_nearest,
    scale_intrinsics,
    stack_consumed,
)
from data_modules.scene import Scene, SceneFormatError

log = logging.getLogger(__name__)

TRANSFORMS = "transforms.json"
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # camera axes, either way
PERSPECTIVE = {"PINHOLE", "SIMPLE_PINHOLE", "OPENCV", "SIMPLE_RADIAL", "RADIAL"}
FISHEYE = {"OPENCV_FISHEYE"}
INTRINSICS = ("fl_x", "fl_y", "cx", "cy")


def _camera_of(meta: dict, frame: dict, where: str) -> dict:
    """A frame's camera: intrinsics, size and distortion, the frame's own values over the file's."""

    def value(key: str, default=None):
        got = frame.get(key, meta.get(key, default))
        if got is None:
            raise SceneFormatError(f"{where}: no {key} (neither in the frame nor at the top of the file)")
        return got

    model = str(value("camera_model", "PINHOLE"))
    if model not in PERSPECTIVE | FISHEYE:
        raise SceneFormatError(
            f"{where}: camera_model {model!r} cannot be undistorted by pvlff "
            f"(supported: {', '.join(sorted(PERSPECTIVE | FISHEYE))})"
        )
    try:
        fx, fy, cx, cy = (float(value(k)) for k in INTRINSICS)
        dist = {k: float(value(k, 0.0)) for k in ("k1", "k2", "k3", "k4", "p1", "p2")}
        size = (int(value("h", 0)), int(value("w", 0)))  # 0: the image's own
    except (TypeError, ValueError) as e:
        raise SceneFormatError(f"{where}: intrinsics must be numbers ({e})") from None
    if not all(np.isfinite([fx, fy, cx, cy])) or fx <= 0 or fy <= 0:
        raise SceneFormatError(f"{where}: focal lengths must be finite and positive, got fl_x={fx}, fl_y={fy}")
    return {
        "model": model,
        "K": np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]),
        "dist": dist,
        "size": size,
        "distorted": any(v != 0.0 for v in dist.values()),
    }


def _opencv(K: np.ndarray) -> np.ndarray:
    """OpenCV's intrinsics (pixel centres at integers) of K (pixel centres at +0.5)."""
    out = K.copy()
    out[:2, 2] -= 0.5
    return out


def _coefficients(camera: dict) -> np.ndarray:
    """OpenCV's distortion vector of a camera: k1..k4 (fisheye) or k1, k2, p1, p2, k3."""
    d = camera["dist"]
    keys = ("k1", "k2", "k3", "k4") if camera["model"] in FISHEYE else ("k1", "k2", "p1", "p2", "k3")
    return np.array([d[k] for k in keys])


def _remap(camera: dict, target_K: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The maps [H, W] that resample a frame of `camera` into the pinhole `target_K` at size (H, W)."""
    K, D, (h, w) = _opencv(camera["K"]), _coefficients(camera), size
    if camera["model"] in FISHEYE:
        return cv2.fisheye.initUndistortRectifyMap(K, D, np.eye(3), _opencv(target_K), (w, h), cv2.CV_32FC1)
    return cv2.initUndistortRectifyMap(K, D, np.eye(3), _opencv(target_K), (w, h), cv2.CV_32FC1)


def _target_camera(camera: dict, size: tuple[int, int]) -> np.ndarray:
    """The pinhole every frame is read into: the first frame's, cropped to its valid pixels when
    it is distorted (no black border)."""
    if not camera["distorted"]:
        return camera["K"]
    K, D, (h, w) = _opencv(camera["K"]), _coefficients(camera), size
    if camera["model"] in FISHEYE:
        new = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(K, D, (w, h), np.eye(3), balance=0.0)
    else:
        new, _ = cv2.getOptimalNewCameraMatrix(K, D, (w, h), alpha=0.0)
    out = np.array(new, dtype=np.float64)
    out[:2, 2] += 0.5
    return out


def _resample(img: np.ndarray, maps, size: tuple[int, int], nearest: bool) -> np.ndarray:
    """A frame's image into the common camera (`maps`, None where it already is) at `size`:
    bilinear for colour, nearest for depth and labels (no invented values)."""
    if maps is not None:
        interpolation = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        img = cv2.remap(img, *maps, interpolation, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return resize_nearest(img, size) if nearest else resize_colour(img, size)


def _same_size(img: np.ndarray, colour: np.ndarray, what: str) -> None:
    if img.shape[:2] != colour.shape[:2]:
        raise SceneFormatError(
            f"{what} is {img.shape[1]}x{img.shape[0]}, the image {colour.shape[1]}x{colour.shape[0]}"
        )


def _sparse_points(path: Path, unit: float | None) -> np.ndarray:
    """[M, 3] float32 points of the capture's point cloud (ns-process-data's sparse_pc.ply, in
    the frame of the poses), scaled like them."""
    try:
        v = read_ply_vertices(need(path, "the capture's ply_file_path"))
    except PlyError as e:
        raise SceneFormatError(str(e)) from None
    if not {"x", "y", "z"} <= v.keys():
        raise SceneFormatError(f"{path}: vertices without x, y, z")
    xyz = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64) * (unit or 1.0)
    return xyz[np.isfinite(xyz).all(1)].astype(np.float32)


def _depth(path: Path, scale: float, why: str) -> np.ndarray:
    if path.suffix == ".npy":
        try:
            raw = np.load(path)
        except (OSError, ValueError) as e:
            raise SceneFormatError(f"{path}: not a readable .npy depth map ({e})") from None
        if raw.ndim != 2 or not np.issubdtype(raw.dtype, np.number):
            raise SceneFormatError(f"{path}: expected a 2D numeric depth map, got {raw.dtype} {raw.shape}")
    else:
        raw = read_image(path, (np.uint16,), None, why)
    depth = raw.astype(np.float32) * scale
    return np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)


def read_nerfstudio(
    path: str,
    depth_unit_scale_factor: float,
    metres_per_unit: float | None,
    frame_stride: int,
    image_size: list[int] | None,
    test_every: int,
) -> Scene:
    root = Path(path)
    json_path = root if root.suffix == ".json" else root / TRANSFORMS
    root = json_path.parent
    meta = read_json(json_path, f"a nerfstudio capture has a {TRANSFORMS}")
    frames_meta = meta.get("frames")
    if not isinstance(frames_meta, list) or not frames_meta:
        raise SceneFormatError(f"{json_path}: expected a non-empty 'frames' list")
    own = meta.get("pvlff", {})
    with_depth = ["depth_file_path" in f for f in frames_meta]
    if any(with_depth) and not all(with_depth):
        raise SceneFormatError(f"{json_path}: depth_file_path is given for some frames only (all or none)")
    labelled = own.get("classes") is not None and any("pvlff_semantic_path" in f for f in frames_meta)
    with_parts = labelled and own.get("parts") is not None and all("pvlff_part_path" in f for f in frames_meta)
    target = ClassSet.from_config(own["classes"]) if labelled else None
    unit = metres_per_unit if metres_per_unit is not None else (1.0 if all(with_depth) else None)
    if unit is None:
        log.warning(
            "%s: no depth, so the poses' unit is unknown (COLMAP's is arbitrary); reading the scene in its own "
            "units. Set data.reader.metres_per_unit if you know it: the depth loss is off without depth, but "
            "model.hhe_*.finest_cell_m and the sampling distances assume metres",
            json_path,
        )
    frames, target_K, size, native = [], None, None, None
    for index in range(0, len(frames_meta), frame_stride):
        f = frames_meta[index]
        where = f"{json_path} frame {index} ({f.get('file_path', 'no file_path')})"
        if "file_path" not in f or "transform_matrix" not in f:
            raise SceneFormatError(f"{where}: every frame needs file_path and transform_matrix")
        camera = _camera_of(meta, f, where)
        image_path = root / f["file_path"]
        colour = read_image(image_path, (np.uint8,), 3, f"{where}: its file_path")
        if camera["size"][0] and colour.shape[:2] != camera["size"]:
            raise SceneFormatError(
                f"{where}: {image_path} is {colour.shape[1]}x{colour.shape[0]}, its intrinsics say "
                f"{camera['size'][1]}x{camera['size'][0]} (give each frame its own w, h and intrinsics)"
            )
        if target_K is None:
            native = colour.shape[:2]
            target_K = _target_camera(camera, native)
            size = output_size(native, image_size)
        same = not camera["distorted"] and np.array_equal(camera["K"], target_K) and colour.shape[:2] == native
        maps = None if same else _remap(camera, target_K, native)
        try:
            pose = np.asarray(f["transform_matrix"], dtype=np.float64)
        except (TypeError, ValueError):
            raise SceneFormatError(f"{where}: transform_matrix is not a 4x4 matrix of numbers") from None
        pose = check_rigid(pose, f"{where}: transform_matrix") @ GL_TO_CV
        if unit is not None:
            pose[:3, 3] *= unit

        frame = {"id": Path(f["file_path"]).stem, "rgb": _resample(colour, maps, size, False), "pose": pose}
        if with_depth[index]:
            depth = _depth(root / f["depth_file_path"], depth_unit_scale_factor, f"{where}: its depth_file_path")
            _same_size(depth, colour, f"{where}: its depth {f['depth_file_path']}")
            frame["depth"] = _resample(depth, maps, size, True)
        else:
            frame["depth"] = np.zeros(size, np.float32)
        if labelled:
            for key, kind in (("semantic", "pvlff_semantic_path"), ("instance", "pvlff_instance_path")):
                label_path = root / f[kind] if kind in f else None
                if label_path is None:
                    raise SceneFormatError(f"{where}: no {kind} (every frame of a labelled capture has one)")
                ids = read_image(label_path, (np.uint16, np.uint8), None, f"{where}: its {kind}").astype(np.int32)
                _same_size(ids, colour, f"{where}: its {kind} {label_path.name}")
                frame[key] = _resample(ids, maps, size, True)
            if with_parts:
                part = read_image(root / f["pvlff_part_path"], (np.uint16,), None, f"{where}: its pvlff_part_path")
                _same_size(part, colour, f"{where}: its pvlff_part_path")
                frame["part"] = _resample(part.astype(np.int32), maps, size, True) - 1
            if frame["semantic"].max() >= len(target):
                raise SceneFormatError(f"{where}: class id {frame['semantic'].max()} is not in {target.name!r}")
        frames.append(frame)
    ids = [fr["id"] for fr in frames]
    twice = sorted({i for i in ids if ids.count(i) > 1})
    if twice:
        raise SceneFormatError(f"{json_path}: two frames share a file name ({twice[0]})")
    split = own.get("split") if frame_stride == 1 and own.get("split") else every_kth_split(len(frames), test_every)
    stack = lambda key, dtype: stack_consumed([fr.pop(key) for fr in frames], dtype)  # noqa: E731
    points = read_labelled_points(root / own["points"], target) if labelled and own.get("points") else None
    sparse = _sparse_points(root / meta["ply_file_path"], unit) if meta.get("ply_file_path") else None
    try:
        return Scene(
            name=str(own.get("name", root.name)),
            frame_ids=tuple(ids),
            rgb=stack("rgb", np.uint8),
            depth=stack("depth", np.float32),
            intrinsics=scale_intrinsics(target_K, native, size),
            poses=stack("pose", np.float64),
            split={k: np.asarray(v, dtype=np.int64) for k, v in split.items()},
            ray_transform=PINHOLE,
            classes=target,
            semantic=stack("semantic", np.int32) if labelled else None,
            instance=stack("instance", np.int32) if labelled else None,
            part=stack("part", np.int32) if with_parts else None,
            points=points,
            sparse_points=sparse,
            metadata={
                "dataset": "nerfstudio",
                "has_depth": all(with_depth),
                "metres_per_unit": unit,
                "applied_transform": meta.get("applied_transform"),
                **({"objects": own["objects"], "parts": own["parts"]} if with_parts else {}),
            },
        )
    except ValueError as e:
        raise SceneFormatError(f"{json_path}: {e}") from None


def write_nerfstudio(scene: Scene, directory: Path) -> Path:
    """Write `scene` (pinhole cameras) in nerfstudio's format, depth as 16-bit millimetres,
    atomically; returns the transforms.json."""
    if not np.array_equal(scene.ray_transform, PINHOLE):
        raise ValueError(f"{scene.name}: only pinhole cameras have a place in transforms.json")
    h, w = scene.image_size
    K = scene.intrinsics
    frames = []
    with atomic_directory(Path(directory)) as tmp:
        subs = ("images", "depth") + (("semantic", "instance") if scene.semantic is not None else ())
        subs += ("part",) if scene.part is not None else ()
        for sub in subs:
            (tmp / sub).mkdir()
        for i, fid in enumerate(scene.frame_ids):
            name = f"{fid}.png"
            cv2.imwrite(str(tmp / "images" / name), cv2.cvtColor(scene.rgb[i], cv2.COLOR_RGB2BGR))
            mm = np.round(scene.depth[i].astype(np.float64) * 1000.0)
            cv2.imwrite(str(tmp / "depth" / name), np.where(mm < 65536, mm, 0).astype(np.uint16))
            frame = {
                "file_path": f"images/{name}",
                "transform_matrix": (scene.poses[i] @ GL_TO_CV).tolist(),
                "depth_file_path": f"depth/{name}",
            }
            if scene.semantic is not None:
                cv2.imwrite(str(tmp / "semantic" / name), scene.semantic[i].astype(np.uint16))
                cv2.imwrite(str(tmp / "instance" / name), scene.instance[i].astype(np.uint16))
                frame |= {"pvlff_semantic_path": f"semantic/{name}", "pvlff_instance_path": f"instance/{name}"}
            if scene.part is not None:
                cv2.imwrite(str(tmp / "part" / name), (scene.part[i] + 1).astype(np.uint16))
                frame["pvlff_part_path"] = f"part/{name}"
            frames.append(frame)
        own = {"name": scene.name, "split": {k: v.tolist() for k, v in scene.split.items()}}
        if scene.part is not None:  # what a room that describes itself says of its objects and parts
            own |= {"objects": scene.metadata["objects"], "parts": scene.metadata["parts"]}
        if scene.classes is not None:
            own["classes"] = scene.classes.to_config()
        if scene.points is not None:
            write_labelled_points(tmp / "points.ply", scene.points)
            own["points"] = "points.ply"
        meta = {
            "camera_model": "PINHOLE",
            "fl_x": float(K[0, 0]),
            "fl_y": float(K[1, 1]),
            "cx": float(K[0, 2]),
            "cy": float(K[1, 2]),
            "w": w,
            "h": h,
            "frames": frames,
            "applied_transform": np.eye(4)[:3].tolist(),
            "pvlff": own,
        }
        (tmp / TRANSFORMS).write_text(json.dumps(meta, indent=1))
    return Path(directory) / TRANSFORMS


def write_refined_transforms(path: str, scene: Scene, poses: np.ndarray, target: Path) -> Path:
    """A copy of the capture's transforms.json at `path` (a folder or the file) whose frames read
    in the Scene hold the camera-to-world poses [N, 4, 4] (pvlff's convention, metres) instead,
    in nerfstudio's axes and the capture's own unit; written atomically to `target`."""
    source = Path(path)
    source = source if source.suffix == ".json" else source / TRANSFORMS
    meta = read_json(source, f"a nerfstudio capture has a {TRANSFORMS}")
    unit = scene.metadata.get("metres_per_unit") or 1.0
    index = {fid: i for i, fid in enumerate(scene.frame_ids)}
    for frame in meta["frames"]:
        i = index.get(Path(frame["file_path"]).stem)
        if i is not None:  # frames a stride skipped keep their own
            pose = poses[i] @ GL_TO_CV
            pose[:3, 3] /= unit
            frame["transform_matrix"] = pose.tolist()
    with atomic_file(target) as tmp:
        tmp.write_text(json.dumps(meta, indent=1))
    return target
