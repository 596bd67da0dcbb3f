"""The one camera convention of pvlff, and rays and projections in it.

OpenCV axes (x right, y down, z forward), camera-to-world poses [4, 4], metres, and continuous
pixel coordinates in which the centre of pixel (row v, column u) is at (u + 0.5, v + 0.5).
With that convention a principal point at (W / 2, H / 2) is the image centre. Depth is planar
z-depth (distance along the optical axis), 0 where invalid.

A camera is a pinhole K [3, 3] and a ray transform T [3, 3] (camera space): the ray of pixel uv
is T @ K^-1 [u, v, 1], scaled to z = 1. T is the identity for a pinhole (every built-in,
Replica and ScanNet camera); HyperSim's tilt-shift cameras, whose image plane is not orthogonal
to the optical axis, have others. T does not change when the image is resized (only K does).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt


def intrinsics_from_fov(width: int, height: int, hfov_deg: float) -> np.ndarray:
    """[3, 3] pinhole intrinsics with square pixels and the principal point at the image centre."""
    fx = (width / 2.0) / np.tan(np.deg2rad(hfov_deg) / 2.0)
    return np.array([[fx, 0.0, width / 2.0], [0.0, fx, height / 2.0], [0.0, 0.0, 1.0]])


def pixel_grid(height: int, width: int) -> np.ndarray:
    """[H, W, 2] continuous (u, v) coordinates of pixel centres."""
    v, u = np.meshgrid(np.arange(height) + 0.5, np.arange(width) + 0.5, indexing="ij")
    return np.stack([u, v], axis=-1)


PINHOLE = np.eye(3)  # the ray transform of a pinhole camera


def camera_directions(K: np.ndarray, ray_transform: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """[..., 3] camera-frame directions with z = 1 for pixel coordinates uv [..., 2]."""
    x = (uv[..., 0] - K[0, 2]) / K[0, 0]
    y = (uv[..., 1] - K[1, 2]) / K[1, 1]
    dirs = np.stack([x, y, np.ones_like(x)], axis=-1) @ ray_transform.T  # exact for the identity
    return dirs / dirs[..., 2:]


def pixel_rays(
    K: np.ndarray, ray_transform: np.ndarray, c2w: np.ndarray, height: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """World rays through every pixel centre.

    Returns origins [H, W, 3] and directions [H, W, 3] scaled so that a point at planar depth d
    along the ray is origin + d * direction (directions are not unit length).
    """
    dirs_cam = camera_directions(K, ray_transform, pixel_grid(height, width))
    dirs = dirs_cam @ c2w[:3, :3].T
    origins = np.broadcast_to(c2w[:3, 3], dirs.shape).copy()
    return origins, dirs


def backproject(depth: np.ndarray, K: np.ndarray, ray_transform: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """[H, W, 3] world points of a planar depth map [H, W]."""
    origins, dirs = pixel_rays(K, ray_transform, c2w, *depth.shape)
    return origins + depth[..., None] * dirs


def project(
    points: np.ndarray, K: np.ndarray, ray_transform: np.ndarray, c2w: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Project world points [..., 3]: returns pixel coordinates uv [..., 2] and planar depth [...]."""
    w2c = np.linalg.inv(c2w)
    cam = points @ w2c[:3, :3].T + w2c[:3, 3]
    z = cam[..., 2]
    ray = cam @ np.linalg.inv(ray_transform).T  # the pinhole ray (scaled) of that camera ray
    w = ray[..., 2]
    uv = np.stack([K[0, 0] * ray[..., 0] / w + K[0, 2], K[1, 1] * ray[..., 1] / w + K[1, 2]], axis=-1)
    return uv, z


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """[4, 4] camera-to-world pose at `eye` looking at `target`, image-up closest to `up`."""
    forward = target - eye
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    norm = np.linalg.norm(right)
    if norm < 1e-8:
        raise ValueError(f"look_at: view direction {forward} is parallel to up {up}")
    right /= norm
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, eye
    return pose


def reproject_depth(depth: np.ndarray, K_from: np.ndarray, K_to: np.ndarray, size_to: tuple[int, int]) -> np.ndarray:
    """Planar depth [h, w] of one camera resampled into a camera at the same pose with
    intrinsics K_to and size (H, W), as RGB-D sensors need (depth and colour share a pose but
    not their intrinsics): each valid pixel moves to the pixel its point projects into, the
    nearest surface wins, and pixels nothing lands on stay 0 (invalid)."""
    valid = depth > 0
    points = camera_directions(K_from, PINHOLE, pixel_grid(*depth.shape)[valid]) * depth[valid][:, None]  # z = depth
    col = np.floor(K_to[0, 0] * points[:, 0] / points[:, 2] + K_to[0, 2]).astype(np.int64)
    row = np.floor(K_to[1, 1] * points[:, 1] / points[:, 2] + K_to[1, 2]).astype(np.int64)
    h, w = size_to
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    out = np.full(h * w, np.inf, dtype=np.float32)
    np.minimum.at(out, row[inside] * w + col[inside], points[inside, 2].astype(np.float32))
    out[np.isinf(out)] = 0.0
    return out.reshape(h, w)


def surface_normals(points: np.ndarray, valid: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """[H, W, 3] unit normals of a back-projected depth map [H, W, 3] from central differences,
    each facing the `camera` centre [3] (as convexity reads them); zero where a neighbour is
    invalid."""
    dx = np.zeros_like(points)
    dy = np.zeros_like(points)
    dx[:, 1:-1] = points[:, 2:] - points[:, :-2]
    dy[1:-1] = points[2:] - points[:-2]
    n = np.cross(dx, dy)
    ok = valid.copy()
    ok[:, 1:-1] &= valid[:, 2:] & valid[:, :-2]
    ok[1:-1] &= valid[2:] & valid[:-2]
    ok[[0, -1]] = False
    ok[:, [0, -1]] = False
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(ok[..., None] & (norm > 0), n / np.maximum(norm, 1e-12), 0.0)
    away = ((points - camera) * n).sum(-1) > 0
    n[away] *= -1
    return n


def fill_holes(depth: np.ndarray) -> np.ndarray:
    """[H, W] depth with every invalid pixel (0) given the nearest measured depth: what a stand-in
    that reads a surface at every pixel takes from a sensor's holed map (as is without a measure)."""
    valid = depth > 0
    if valid.all() or not valid.any():
        return depth
    rows, cols = distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return depth[rows, cols]
