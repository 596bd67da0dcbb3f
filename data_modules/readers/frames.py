"""What every reader needs: checked image and pose files, resizing with the right filter per
kind of image, intrinsics that follow a resize, and the benchmark's every-k-th test split."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from data_modules.scene import Scene, SceneFormatError


def need(path: Path, why: str) -> Path:
    if not path.is_file():
        raise SceneFormatError(f"{path}: file missing ({why})")
    return path


def read_json(path: Path, why: str) -> dict:
    """A JSON file's content, or an error naming the file (missing: `why` it is needed)."""
    try:
        return json.loads(need(path, why).read_text())
    except json.JSONDecodeError as e:
        raise SceneFormatError(f"{path}: not valid JSON ({e})") from None


def read_image(path: Path, dtypes: tuple[type, ...], channels: int | None, why: str) -> np.ndarray:
    """An image file as stored (colour ones as RGB), checked for dtype and channel count."""
    img = cv2.imread(str(need(path, why)), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise SceneFormatError(f"{path}: cannot be decoded as an image")
    got = img.shape[2] if img.ndim == 3 else None
    if img.dtype not in dtypes or got != channels:
        raise SceneFormatError(
            f"{path}: expected {channels or 1} channel(s) of {'/'.join(np.dtype(d).name for d in dtypes)}, "
            f"got {got or 1} of {img.dtype}"
        )
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB) if channels == 3 else img


def check_rigid(pose: np.ndarray, source: str) -> np.ndarray:
    """A 4x4 camera-to-world matrix, refused unless finite and rigid."""
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise SceneFormatError(f"{source}: expected a finite 4x4 camera-to-world matrix, got shape {pose.shape}")
    rot = pose[:3, :3]
    if (
        not np.allclose(pose[3], [0, 0, 0, 1])
        or not np.allclose(rot.T @ rot, np.eye(3), atol=1e-4)
        or np.linalg.det(rot) < 0
    ):
        raise SceneFormatError(f"{source}: not a rigid camera-to-world transform (rotation and [0 0 0 1] last row)")
    return pose


def resize_colour(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """[H, W, 3] to size (H', W'): area averaging when shrinking, bilinear when growing."""
    h, w = size
    if img.shape[:2] == (h, w):
        return img
    shrink = h < img.shape[0] or w < img.shape[1]
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def resize_nearest(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Depth and label maps to size (H', W'): nearest neighbour, so no value is invented
    (bilinear depth makes flying pixels at edges; bilinear labels make classes that are not there)."""
    h, w = size
    if img.shape[:2] == (h, w):
        return img
    rows = np.minimum(((np.arange(h) + 0.5) * img.shape[0] / h).astype(int), img.shape[0] - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * img.shape[1] / w).astype(int), img.shape[1] - 1)
    return img[rows][:, cols]


def scale_intrinsics(K: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Intrinsics [3, 3] (pixel centres at +0.5) of the same camera resampled from (H, W) to (H', W')."""
    out = K.astype(np.float64).copy()
    out[0] *= to_size[1] / from_size[1]
    out[1] *= to_size[0] / from_size[0]
    out[2] = [0, 0, 1]
    return out  # a ray transform stays as it is (data_modules.camera)


def stack_consumed(items: list[np.ndarray], dtype) -> np.ndarray:
    """`np.stack(items).astype(dtype)`, letting go of each item once copied, so that a room's
    frames are held once while they are stacked, not twice."""
    out = np.empty((len(items), *items[0].shape), dtype)
    for i in range(len(items)):
        out[i], items[i] = items[i], None
    return out


def every_kth_split(num_frames: int, k: int) -> dict[str, np.ndarray]:
    """Frames 0, k, 2k, ... are held out for testing, the rest train (the benchmark protocol)."""
    idx = np.arange(num_frames)
    test = idx % k == 0
    return {"train": idx[~test], "test": idx[test]}


def output_size(native: tuple[int, int], image_size) -> tuple[int, int]:
    """(H, W) to read frames at: `image_size` [H, W] if given, else the native size."""
    return (int(image_size[0]), int(image_size[1])) if image_size else native


def assemble_scene(
    name: str,
    frames: list[dict],
    intrinsics: np.ndarray,
    ray_transform: np.ndarray,
    test_every: int,
    classes,
    points=None,
    metadata: dict | None = None,
) -> Scene:
    """The Scene of frames read one by one, each {"id", "rgb", "depth", "pose"} and, in a labelled
    scene, "semantic" and "instance"; every k-th frame is held out. The camera is K and
    `ray_transform` (data_modules.camera)."""
    labelled = all("semantic" in f for f in frames)
    if not labelled and any("semantic" in f for f in frames):
        raise SceneFormatError(f"{name}: some frames have labels and others do not")
    stack = lambda key, dtype: stack_consumed([f.pop(key) for f in frames], dtype)  # noqa: E731
    return Scene(
        name=name,
        frame_ids=tuple(f["id"] for f in frames),
        rgb=stack("rgb", np.uint8),
        depth=stack("depth", np.float32),
        intrinsics=intrinsics,
        poses=stack("pose", np.float64),
        split=every_kth_split(len(frames), test_every),
        ray_transform=ray_transform,
        classes=classes if labelled else None,
        semantic=stack("semantic", np.int32) if labelled else None,
        instance=stack("instance", np.int32) if labelled else None,
        points=points if labelled else None,
        metadata=metadata or {},
    )
