"""Boxes rotated about the vertical axis, and vectorised exact ray intersection with them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = 1e-9


def yaw_matrix(yaw: float) -> np.ndarray:
    """[3, 3] rotation about +z (the world's up axis)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Boxes:
    """P boxes: centres [P, 3], half extents [P, 3] and yaw angles [P] (rotation about +z)."""

    centre: np.ndarray
    half: np.ndarray
    yaw: np.ndarray

    def __len__(self) -> int:
        return len(self.centre)

    def to_local(self, points: np.ndarray, index: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Points [R, 3] into the frames of boxes `index` (broadcast: [R, 3] with [R] indices,
        or [R, 1, 3] against all boxes giving [R, P, 3])."""
        c, s = np.cos(self.yaw[index]), np.sin(self.yaw[index])
        d = points - self.centre[index]
        return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1], d[..., 2]], axis=-1)

    def rotate_to_local(self, vectors: np.ndarray, index: np.ndarray | slice = slice(None)) -> np.ndarray:
        c, s = np.cos(self.yaw[index]), np.sin(self.yaw[index])
        v = vectors
        x, y = c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]
        return np.stack([x, y, np.broadcast_to(v[..., 2], x.shape)], axis=-1)

    def rotate_to_world(self, vectors: np.ndarray, index: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.yaw[index]), np.sin(self.yaw[index])
        v = vectors
        return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], axis=-1)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """[R, P] Euclidean distance from points [R, 3] to each box (0 inside)."""
        local = self.to_local(points[:, None, :])
        outside = np.maximum(np.abs(local) - self.half, 0.0)
        return np.linalg.norm(outside, axis=-1)


def _slab_entry(boxes: Boxes, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit distances [R, P] of rays [R, 3] through all boxes (entry > exit: miss).

    Written axis by axis: reductions over a trailing axis of size 3 are slow in numpy.
    """
    c, s = np.cos(boxes.yaw), np.sin(boxes.yaw)
    ox, oy = origins[:, :1] - boxes.centre[:, 0], origins[:, 1:2] - boxes.centre[:, 1]
    local_o = (c * ox + s * oy, -s * ox + c * oy, origins[:, 2:] - boxes.centre[:, 2])
    local_d = (c * dirs[:, :1] + s * dirs[:, 1:2], -s * dirs[:, :1] + c * dirs[:, 1:2], dirs[:, 2:])
    near = far = None
    for axis in range(3):
        d = local_d[axis]
        inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
        t1 = (-boxes.half[:, axis] - local_o[axis]) * inv
        t2 = (boxes.half[:, axis] - local_o[axis]) * inv
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        near = lo if near is None else np.maximum(near, lo)
        far = hi if far is None else np.minimum(far, hi)
    return near, far


@dataclass(frozen=True)
class GroupedBoxes:
    """Parts grouped by object, with one axis-aligned bound per group: a ray is tested against
    a group's parts only if it enters the group's bound (about 10x fewer tests in a room)."""

    parts: Boxes
    groups: list[np.ndarray]  # [G] arrays of part indices
    bounds: Boxes  # [G] axis-aligned boxes around each group

    @classmethod
    def build(cls, parts: Boxes, group_of_part: np.ndarray) -> GroupedBoxes:
        groups = [np.flatnonzero(group_of_part == g) for g in np.unique(group_of_part)]
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])  # [8, 3]
        lo, hi = [], []
        for idx in groups:
            corners = signs[None] * parts.half[idx, None, :]  # [p, 8, 3] local corners
            c, s = np.cos(parts.yaw[idx])[:, None], np.sin(parts.yaw[idx])[:, None]
            world = (
                np.stack(
                    [
                        c * corners[..., 0] - s * corners[..., 1],
                        s * corners[..., 0] + c * corners[..., 1],
                        corners[..., 2],
                    ],
                    axis=-1,
                )
                + parts.centre[idx, None, :]
            )
            lo.append(world.reshape(-1, 3).min(0))
            hi.append(world.reshape(-1, 3).max(0))
        lo, hi = np.array(lo), np.array(hi)
        bounds = Boxes((lo + hi) / 2, (hi - lo) / 2 + 1e-6, np.zeros(len(groups)))
        return cls(parts, groups, bounds)

    def _candidates(self, origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray):
        """Per group: the rays entering its bound before t_max, and their slab distances to its parts."""
        g_near, g_far = _slab_entry(self.bounds, origins, dirs)
        enters = (g_near <= g_far) & (g_far > _EPS) & (g_near < t_max[:, None])
        for g, idx in enumerate(self.groups):
            rays = np.flatnonzero(enters[:, g])
            if len(rays):
                sub = Boxes(self.parts.centre[idx], self.parts.half[idx], self.parts.yaw[idx])
                yield rays, idx, *_slab_entry(sub, origins[rays], dirs[rays])


def first_hit(boxes: GroupedBoxes, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest entry of each ray into any part, from outside the parts.

    origins, dirs: [R, 3] (dirs need not be unit; t is in units of |dir|).
    Returns t [R] (inf where nothing is hit) and the part index [R] (-1 where nothing is hit).
    """
    best_t = np.full(len(origins), np.inf)
    best_idx = np.full(len(origins), -1, dtype=np.int64)
    for rays, idx, t_near, t_far in boxes._candidates(origins, dirs, best_t):
        t = np.where((t_near <= t_far) & (t_near > _EPS), t_near, np.inf)
        k = np.argmin(t, axis=1)
        t_k = t[np.arange(len(rays)), k]
        closer = t_k < best_t[rays]
        best_t[rays[closer]] = t_k[closer]
        best_idx[rays[closer]] = idx[k[closer]]
    return best_t, best_idx


def occluded(boxes: GroupedBoxes, origins: np.ndarray, dirs: np.ndarray, t_max: np.ndarray) -> np.ndarray:
    """[R] bool: does any part cut the segment origin + t * dir for 0 < t < t_max [R]?"""
    out = np.zeros(len(origins), dtype=bool)
    for rays, _, t_near, t_far in boxes._candidates(origins, dirs, t_max):
        hit = (t_near <= t_far) & (t_far > _EPS) & (t_near < t_max[rays, None])
        out[rays[hit.any(axis=1)]] = True
    return out


def surface_frame(boxes: Boxes, points: np.ndarray, index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For points [R, 3] on the surface of boxes `index` [R]: local points [R, 3] measured from
    the box's min corner, the face axis [R] (0, 1, 2) and the world unit normal [R, 3]."""
    local = boxes.to_local(points, index)
    half = boxes.half[index]
    axis = np.argmax(np.abs(local) / half, axis=1)
    rows = np.arange(len(points))
    normal_local = np.zeros_like(local)
    normal_local[rows, axis] = np.sign(local[rows, axis])
    return local + half, axis, boxes.rotate_to_world(normal_local, index)
