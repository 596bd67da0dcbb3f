"""Exact ray casting of a procedural room: RGB (Lambert, point lights, shadows), planar depth,
class and instance ids per pixel."""

from __future__ import annotations

import numpy as np

from data_modules.camera import pixel_rays
from data_modules.procedural.geometry import first_hit, occluded, surface_frame
from data_modules.procedural.layout import Room
from data_modules.procedural.textures import albedo

# the two in-face coordinates for each face axis
_FACE_UV = np.array([[1, 2], [0, 2], [0, 1]])


def cast(room: Room, K: np.ndarray, pose: np.ndarray, height: int, width: int):
    """Primary rays of one view: origins and directions [H*W, 3], planar depth and part index [H*W].

    Directions have camera-frame z = 1, so the ray parameter of the hit is its planar depth.
    """
    origins, dirs = pixel_rays(K, pose, height, width)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    depth, part = first_hit(room.boxes, origins, dirs)
    return origins, dirs, depth, part


def labels(room: Room, part: np.ndarray, void_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Class and instance id of hit parts [R]; rays that hit nothing are void."""
    hit = part >= 0
    semantic = np.where(hit, room.part_class[np.maximum(part, 0)], void_id)
    instance = np.where(hit, room.part_instance[np.maximum(part, 0)], 0)
    return semantic, instance


def shade(room: Room, points: np.ndarray, part: np.ndarray, cfg) -> np.ndarray:
    """[R, 3] linear radiance of hit points [R, 3] on parts [R] (all >= 0)."""
    local, axis, normal = surface_frame(room.boxes.parts, points, part)
    uv = np.take_along_axis(local, _FACE_UV[axis], axis=1)
    base = np.empty_like(points)
    for p in np.unique(part):
        sel = part == p
        base[sel] = albedo(room.materials[p], uv[sel, 0], uv[sel, 1])
    irradiance = np.full(len(points), cfg.ambient)
    start = points + normal * cfg.shadow_offset
    for light, power in zip(room.lights, room.light_intensity, strict=True):
        to_light = light - start  # [R, 3], unnormalised: the light is at t = 1
        dist = np.linalg.norm(to_light, axis=1)
        cos = np.maximum((normal * to_light).sum(axis=1) / dist, 0.0)
        lit = cos > 0
        if cfg.shadows:
            lit[lit] &= ~occluded(room.boxes, start[lit], to_light[lit], np.ones(lit.sum()))
        irradiance += np.where(lit, power * cos / (1.0 + cfg.falloff * dist**2), 0.0)
    emissive = np.array([room.materials[p].kind == "emissive" for p in range(len(room.materials))])[part]
    return np.where(emissive[:, None], base, base * irradiance[:, None])


def render_view(room: Room, K: np.ndarray, pose: np.ndarray, height: int, width: int, void_id: int, cfg) -> dict:
    """Render one view. Returns rgb [H, W, 3] uint8, depth [H, W] float32 (metres, planar),
    semantic [H, W] and instance [H, W] ids."""
    origins, dirs, depth, part = cast(room, K, pose, height, width)
    hit = part >= 0
    radiance = np.zeros((len(part), 3))
    points = origins[hit] + depth[hit, None] * dirs[hit]
    radiance[hit] = shade(room, points, part[hit], cfg)
    rgb = np.clip(radiance, 0.0, 1.0) ** (1.0 / cfg.gamma)
    semantic, instance = labels(room, part, void_id)
    return {
        "rgb": np.round(rgb * 255).astype(np.uint8).reshape(height, width, 3),
        "depth": np.where(hit, depth, 0.0).astype(np.float32).reshape(height, width),
        "semantic": semantic.reshape(height, width),
        "instance": instance.reshape(height, width),
    }
