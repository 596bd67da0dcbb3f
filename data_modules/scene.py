"""The Scene every reader returns: posed RGB-D frames, intrinsics and optional ground truth."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from data_modules.camera import PINHOLE
from data_modules.classes import ClassSet


@dataclass(frozen=True)
class LabelledPoints:
    """A surface point cloud with per-point ground truth, for 3D evaluation."""

    xyz: np.ndarray  # [M, 3] float32, metres, world frame
    rgb: np.ndarray  # [M, 3] uint8
    semantic: np.ndarray  # [M] int, class id (void = the class set's void id)
    instance: np.ndarray  # [M] int, scene-consistent instance id (0 = none)
    part: np.ndarray | None = None  # [M] int, the part each point lies on (scene metadata's "parts"; -1 none)

    def __post_init__(self) -> None:
        m = len(self.xyz)
        if self.part is not None and self.part.shape != (m,):
            raise ValueError(f"LabelledPoints: expected part [{m}], got {self.part.shape}")
        if (
            self.xyz.shape != (m, 3)
            or self.rgb.shape != (m, 3)
            or self.semantic.shape != (m,)
            or self.instance.shape != (m,)
        ):
            raise ValueError(
                "LabelledPoints: expected xyz [M, 3], rgb [M, 3], semantic [M], instance [M]; got "
                f"{self.xyz.shape}, {self.rgb.shape}, {self.semantic.shape}, {self.instance.shape}"
            )


@dataclass(frozen=True)
class Frame:
    """What a 2D teacher sees of one frame (real teachers use `rgb` only)."""

    index: int
    frame_id: str
    rgb: np.ndarray  # [H, W, 3] uint8
    depth: np.ndarray  # [H, W] float32 metres, 0 = invalid
    semantic: np.ndarray | None  # [H, W] class ids
    instance: np.ndarray | None  # [H, W] instance ids
    part: np.ndarray | None = None  # [H, W] the part each pixel shows (scene metadata's "parts"; -1 none)


@dataclass(frozen=True)
class Scene:
    """Frames in the camera convention of `data_modules.camera` (OpenCV, camera-to-world, metres).

    `split` maps "train" and "test" to frame indices. Ground truth (`semantic`, `instance`,
    `points`) is optional; where present, `classes` says what the ids mean. A capture without
    depth may bring `sparse_points` instead, which bound the scene and are what queries score.
    """

    name: str
    frame_ids: tuple[str, ...]  # [N] names of the frames in the source layout
    rgb: np.ndarray  # [N, H, W, 3] uint8
    depth: np.ndarray  # [N, H, W] float32, planar z-depth in metres, 0 = invalid
    intrinsics: np.ndarray  # [3, 3] float64 pinhole K, pixel centres at +0.5
    poses: np.ndarray  # [N, 4, 4] float64, camera-to-world
    split: dict[str, np.ndarray]  # "train" / "test" -> [n] int frame indices
    ray_transform: np.ndarray = field(default_factory=lambda: PINHOLE.copy())  # [3, 3] see data_modules.camera
    classes: ClassSet | None = None
    semantic: np.ndarray | None = None  # [N, H, W] int, class ids
    instance: np.ndarray | None = None  # [N, H, W] int, scene-consistent instance ids (0 = none)
    part: np.ndarray | None = None  # [N, H, W] int, the part each pixel shows (built-in rooms; -1 none)
    points: LabelledPoints | None = None
    sparse_points: np.ndarray | None = None  # [M, 3] float32 unlabelled surface points (structure from motion)
    metadata: dict = field(default_factory=dict)
    # what a simulated sensor perturbed, kept for scoring only (training never reads them): the
    # poses the views were taken from and their exact depth
    true_poses: np.ndarray | None = None  # [N, 4, 4] float64, camera-to-world
    true_depth: np.ndarray | None = None  # [N, H, W] float32, planar z-depth in metres

    def __post_init__(self) -> None:
        n, h, w = self.depth.shape
        expected = {
            "frame_ids": (len(self.frame_ids), n),
            "rgb": (self.rgb.shape, (n, h, w, 3)),
            "intrinsics": (self.intrinsics.shape, (3, 3)),
            "ray_transform": (self.ray_transform.shape, (3, 3)),
            "poses": (self.poses.shape, (n, 4, 4)),
        }
        if self.semantic is not None:
            expected["semantic"] = (self.semantic.shape, (n, h, w))
        if self.instance is not None:
            expected["instance"] = (self.instance.shape, (n, h, w))
        if self.part is not None:
            expected["part"] = (self.part.shape, (n, h, w))
        if self.true_poses is not None:
            expected["true_poses"] = (self.true_poses.shape, (n, 4, 4))
        if self.true_depth is not None:
            expected["true_depth"] = (self.true_depth.shape, (n, h, w))
        for name, (got, want) in expected.items():
            if got != want:
                raise ValueError(f"Scene {self.name!r}: {name} has shape {got}, expected {want}")
        self._check_camera(h, w)
        if (self.semantic is not None or self.points is not None) and self.classes is None:
            raise ValueError(f"Scene {self.name!r}: ground-truth labels need a class set")
        for key in ("train", "test"):
            idx = self.split.get(key)
            if idx is None:
                raise ValueError(f"Scene {self.name!r}: split has no {key!r} frames")
            if len(idx) and (idx.min() < 0 or idx.max() >= n):
                raise ValueError(f"Scene {self.name!r}: {key} split indexes outside 0..{n - 1}")

    def _check_camera(self, h: int, w: int) -> None:
        """Refuse a camera whose rays are not finite or do not all point forward (z > 0 at the
        image corners, hence everywhere: a ray's z is linear in the pixel)."""
        if not (np.isfinite(self.intrinsics).all() and np.isfinite(self.ray_transform).all()):
            raise ValueError(f"Scene {self.name!r}: intrinsics and ray transform must be finite")
        if self.intrinsics[0, 0] <= 0 or self.intrinsics[1, 1] <= 0:
            raise ValueError(f"Scene {self.name!r}: focal lengths must be positive, got {np.diag(self.intrinsics)[:2]}")
        if abs(np.linalg.det(self.ray_transform)) < 1e-9:
            raise ValueError(f"Scene {self.name!r}: the ray transform is singular")
        corners = np.array([[0, 0, 1], [w, 0, 1], [0, h, 1], [w, h, 1]], dtype=np.float64)
        z = (corners @ np.linalg.inv(self.intrinsics).T @ self.ray_transform.T)[:, 2]
        if (z <= 0).any():
            raise ValueError(f"Scene {self.name!r}: the camera's rays do not all point forward (z {z} at the corners)")

    def frame(self, index: int) -> Frame:
        """One frame with whatever ground truth the scene has."""
        return Frame(
            index=index,
            frame_id=self.frame_ids[index],
            rgb=self.rgb[index],
            depth=self.depth[index],
            semantic=None if self.semantic is None else self.semantic[index],
            instance=None if self.instance is None else self.instance[index],
            part=None if self.part is None else self.part[index],
        )

    @property
    def num_frames(self) -> int:
        return self.depth.shape[0]

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W)."""
        return self.depth.shape[1], self.depth.shape[2]


class SceneFormatError(ValueError):
    """A scene on disk is not in the expected layout; the message names the file and what was expected."""
