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


def cast(room: Room, K: np.ndarray, ray_transform: np.ndarray, pose: np.ndarray, height: int, width: int):
    """Primary rays of one view: origins and directions [H*W, 3], planar depth and part index [H*W].

    Directions have camera-frame z = 1, so the ray parameter of the hit is its planar depth.
    """
    origins, dirs = pixel_rays(K, ray_transform, pose, height, width)
    origins, dirs = origins.reshape(-1, 3), dirs.reshape(-1, 3)
    depth, part = first_hit(room.boxes, origins, dirs)
    return origins, dirs, depth, part


def labels(room: Room, part: np.ndarray, void_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Class and instance id of hit parts [R]; rays that hit nothing are void."""
    hit = part >= 0
    semantic = np.where(hit, room.part_class[np.maximum(part, 0)], void_id)
    instance = np.where(hit, room.part_instance[np.maximum(part, 0)], 0)
    return semantic, instance


def footprint_offsets(samples: int) -> np.ndarray:
    """[S*S, 2] sub-pixel offsets (pixels) of a samples x samples grid centred in the pixel."""
    steps = (np.arange(samples) + 0.5) / samples - 0.5
    return np.stack(np.meshgrid(steps, steps, indexing="ij"), -1).reshape(-1, 2)


def filtered_albedo(room: Room, origins, dirs, du, dv, depth, part, axis, normal, samples: int) -> np.ndarray:
    """[R, 3] albedo averaged over each pixel's footprint on the plane of its hit face.

    A camera integrates over its pixel (and a rasteriser filters textures to the footprint); point
    sampling would alias patterns finer than a pixel into noise that no view agrees with. The
    sub-pixel rays (dirs + a du + b dv, a grid of offsets; du, dv [3] the direction's change per
    pixel) meet the face's plane; only the texture is averaged, the geometry and the lighting stay
    those of the pixel centre. Rays [R, 3] (camera z = 1), planar hit depths, parts, face axes [R], normals [R, 3].
    """
    offsets = footprint_offsets(samples)  # [S, 2]
    points = origins + depth[:, None] * dirs
    offset_dist = (normal * (points - origins)).sum(-1)  # [R]
    sub = dirs + offsets[:, :1, None] * du + offsets[:, 1:, None] * dv  # [S, R, 3]
    cos = (normal * sub).sum(-1)
    t = offset_dist / np.where(cos == 0, 1e-12, cos)  # [S, R]
    # a sub-ray that misses the plane or meets it past 4x the centre's distance (grazing) takes
    # the centre's point
    ok = (t > 0) & (t < 4 * depth)
    hits = np.where(ok[..., None], origins + t[..., None] * sub, points).reshape(-1, 3)
    parts = np.tile(part, len(offsets))
    local = room.boxes.parts.to_local(hits, parts) + room.boxes.parts.half[parts]
    uv = np.take_along_axis(local, _FACE_UV[np.tile(axis, len(offsets))], 1)
    base = np.empty_like(hits)
    order = np.argsort(parts, kind="stable")
    ids, starts = np.unique(parts[order], return_index=True)
    for p, sel in zip(ids, np.split(order, starts[1:]), strict=True):
        base[sel] = albedo(room.materials[p], uv[sel, 0], uv[sel, 1])
    return base.reshape(len(offsets), -1, 3).mean(0)


def shade(room: Room, points: np.ndarray, part: np.ndarray, base: np.ndarray, normal: np.ndarray, cfg) -> np.ndarray:
    """[R, 3] linear radiance of hit points [R, 3] on parts [R] (all >= 0), albedo base [R, 3],
    world normals [R, 3]."""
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


def render_view(
    room: Room, K: np.ndarray, ray_transform: np.ndarray, pose: np.ndarray, height: int, width: int, void_id: int, cfg
) -> dict:
    """Render one view. Returns rgb [H, W, 3] uint8, depth [H, W] float32 (metres, planar),
    semantic [H, W] and instance [H, W] ids, and the part [H, W] each pixel shows (-1: none)."""
    origins, dirs, depth, part = cast(room, K, ray_transform, pose, height, width)
    hit = part >= 0
    radiance = np.zeros((len(part), 3))
    points, on = origins[hit] + depth[hit, None] * dirs[hit], part[hit]
    _, axis, normal = surface_frame(room.boxes.parts, points, on)
    # a pixel step moves a ray's direction (camera z = 1) by about the transformed camera x / fx
    # and y / fy axes (exactly, for a pinhole)
    du, dv = pose[:3, :3] @ ray_transform[:, 0] / K[0, 0], pose[:3, :3] @ ray_transform[:, 1] / K[1, 1]
    base = filtered_albedo(room, origins[hit], dirs[hit], du, dv, depth[hit], on, axis, normal, cfg.texture_samples)
    radiance[hit] = shade(room, points, on, base, normal, cfg)
    rgb = np.clip(radiance, 0.0, 1.0) ** (1.0 / cfg.gamma)
    semantic, instance = labels(room, part, void_id)
    return {
        "rgb": np.round(rgb * 255).astype(np.uint8).reshape(height, width, 3),
        "depth": np.where(hit, depth, 0.0).astype(np.float32).reshape(height, width),
        "semantic": semantic.reshape(height, width),
        "instance": instance.reshape(height, width),
        "part": part.reshape(height, width),
    }
