"""Exact ray casting: depth of known primitives, and the grouped intersection against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from data_modules.camera import PINHOLE, backproject, intrinsics_from_fov, look_at, pixel_rays, project
from data_modules.procedural.geometry import Boxes, GroupedBoxes, first_hit, occluded
from data_modules.procedural.layout import Room
from data_modules.procedural.renderer import render_view
from data_modules.procedural.textures import Material

RENDER = OmegaConf.create(
    {"ambient": 0.2, "falloff": 0.0, "shadows": True, "shadow_offset": 1e-4, "gamma": 2.2, "texture_samples": 1}
)


def _room(boxes: Boxes, classes: list[int]) -> Room:
    n = len(boxes)
    return Room(
        size=np.array([10.0, 10.0, 3.0]),
        boxes=GroupedBoxes.build(boxes, np.arange(n)),
        materials=[Material("plain", (0.5, 0.5, 0.5), (0.4, 0.4, 0.4), 1.0, i) for i in range(n)],
        part_class=np.asarray(classes),
        part_instance=np.arange(1, n + 1),
        part_object=np.arange(n),
        part_names=[""] * n,
        objects=[],
        lights=np.array([[0.0, 0.0, 2.0]]),
        light_intensity=np.array([1.0]),
    )


def _wall_at(distance: float) -> Boxes:
    # a wall whose near face is the plane x = distance
    return Boxes(np.array([[distance + 0.05, 0.0, 1.0]]), np.array([[0.05, 20.0, 20.0]]), np.zeros(1))


def test_depth_of_a_fronto_parallel_wall_is_its_distance_everywhere():
    K = intrinsics_from_fov(64, 48, 90.0)
    pose = look_at(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    out = render_view(_room(_wall_at(2.75), [1]), K, PINHOLE, pose, 48, 64, 0, RENDER)
    np.testing.assert_allclose(out["depth"], 2.75, atol=1e-6)
    assert (out["semantic"] == 1).all() and (out["instance"] == 1).all()


def test_depth_of_a_wall_seen_obliquely_matches_the_plane_equation():
    K = intrinsics_from_fov(40, 30, 70.0)
    eye = np.array([0.3, -0.2, 1.2])
    pose = look_at(eye, np.array([3.0, 1.5, 0.4]), np.array([0.0, 0.0, 1.0]))
    out = render_view(_room(_wall_at(4.0), [1]), K, PINHOLE, pose, 30, 40, 0, RENDER)
    _, dirs = pixel_rays(K, PINHOLE, pose, 30, 40)
    expected = (4.0 - eye[0]) / dirs[..., 0]  # planar depth: ray dirs have camera z = 1
    np.testing.assert_allclose(out["depth"], expected, rtol=1e-6)
    # and every depth pixel back-projects onto the plane x = 4
    np.testing.assert_allclose(backproject(out["depth"].astype(np.float64), K, PINHOLE, pose)[..., 0], 4.0, atol=1e-5)


def test_yawed_box_is_hit_on_its_rotated_face():
    yaw = np.deg2rad(30.0)
    boxes = Boxes(np.array([[3.0, 0.0, 0.0]]), np.array([[0.5, 0.5, 0.5]]), np.array([yaw]))
    origin, direction = np.zeros((1, 3)), np.array([[1.0, 0.0, 0.0]])
    t, idx = first_hit(GroupedBoxes.build(boxes, np.zeros(1, dtype=int)), origin, direction)
    # the face at local x = -0.5 lies on the plane (p - c) . (cos, sin, 0) = -0.5, which the
    # ray along +x through y = 0 meets at x = 3 - 0.5 / cos(yaw)
    assert idx[0] == 0
    np.testing.assert_allclose(t[0], 3.0 - 0.5 / np.cos(yaw), atol=1e-12)


def test_grouped_intersection_equals_brute_force():
    rng = np.random.default_rng(0)
    n = 60
    boxes = Boxes(rng.uniform(-3, 3, (n, 3)), rng.uniform(0.05, 0.6, (n, 3)), rng.uniform(0, np.pi, n))
    groups = rng.integers(0, 12, n)
    origins = rng.uniform(-4, 4, (500, 3))
    dirs = rng.normal(size=(500, 3))
    t, idx = first_hit(GroupedBoxes.build(boxes, groups), origins, dirs)
    # brute force: every ray against every box, one group
    t_all, idx_all = first_hit(GroupedBoxes.build(boxes, np.zeros(n, dtype=int)), origins, dirs)
    hit = np.isfinite(t_all)
    assert hit.sum() > 100  # the test sees many hits
    np.testing.assert_allclose(t[hit], t_all[hit])
    assert (idx == idx_all).all()
    # and the brute force itself agrees with a per-box loop
    for k in range(0, 500, 50):
        best = np.inf
        for b in range(n):
            single = Boxes(boxes.centre[b : b + 1], boxes.half[b : b + 1], boxes.yaw[b : b + 1])
            tb, _ = first_hit(GroupedBoxes.build(single, np.zeros(1, dtype=int)), origins[k : k + 1], dirs[k : k + 1])
            best = min(best, tb[0])
        assert best == pytest.approx(t_all[k]) if np.isfinite(best) else not np.isfinite(t_all[k])


def test_occlusion_sees_a_box_between_point_and_light():
    boxes = GroupedBoxes.build(
        Boxes(np.array([[1.0, 0.0, 0.0]]), np.full((1, 3), 0.2), np.zeros(1)), np.zeros(1, dtype=int)
    )
    origins = np.zeros((3, 3))
    to_light = np.array([[2.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 2.0, 0.0]])
    assert occluded(boxes, origins, to_light, np.ones(3)).tolist() == [True, False, False]


@pytest.mark.parametrize(
    "ray_transform",
    [PINHOLE, np.array([[1.0, 0.0, 0.12], [0.0, 1.0, -0.08], [0.03, -0.05, 1.0]])],
    ids=["pinhole", "tilt_shift"],
)
def test_project_inverts_backproject(ray_transform):
    K = intrinsics_from_fov(32, 24, 80.0)
    pose = look_at(np.array([1.0, 2.0, 1.5]), np.array([4.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]))
    depth = np.random.default_rng(1).uniform(0.5, 5.0, (24, 32))
    points = backproject(depth, K, ray_transform, pose)
    uv, z = project(points, K, ray_transform, pose)
    v, u = np.mgrid[0:24, 0:32]
    np.testing.assert_allclose(uv[..., 0], u + 0.5, atol=1e-9)  # pixel centres at +0.5
    np.testing.assert_allclose(uv[..., 1], v + 0.5, atol=1e-9)
    np.testing.assert_allclose(z, depth, atol=1e-9)
    cam = (points - pose[:3, 3]) @ pose[:3, :3]  # planar depth is camera z for any ray transform
    np.testing.assert_allclose(cam[..., 2], depth, atol=1e-9)
    moved = np.linalg.norm(points - backproject(depth, K, PINHOLE, pose), axis=-1)
    assert (moved.max() > 0.1) == (ray_transform is not PINHOLE)


def _textured_wall(kind: str, scale: float) -> Room:
    room = _room(_wall_at(3.0), [1])
    room.materials[0] = Material(kind, (0.9, 0.9, 0.9), (0.1, 0.1, 0.1), scale, 0)
    return room


def _wall_view(room: Room, texture_samples: int) -> np.ndarray:
    K = intrinsics_from_fov(64, 48, 90.0)  # a pixel covers about 9.4 cm of the wall at 3 m
    pose = look_at(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    cfg = OmegaConf.merge(RENDER, {"texture_samples": texture_samples})
    return render_view(room, K, PINHOLE, pose, 48, 64, 0, cfg)["rgb"].astype(float)


def test_a_pattern_finer_than_a_pixel_is_averaged_not_aliased():
    room = _textured_wall("checker", 0.02)  # 2 cm squares, ~5 per pixel
    point, filtered = _wall_view(room, 1), _wall_view(room, 4)
    # point sampling picks one square per pixel: dark and light pixels at random
    assert point.std() > 40
    # the footprint holds many squares: pixels near their mean, with the same lighting
    assert filtered.std() < point.std() / 3
    assert abs(filtered.mean() - point.mean()) < 15


def test_a_pattern_coarser_than_a_pixel_keeps_its_edges():
    room = _textured_wall("checker", 1.0)  # 1 m squares, ~10 pixels a side
    point, filtered = _wall_view(room, 1), _wall_view(room, 4)
    diff = np.abs(point - filtered).max(-1)
    assert np.median(diff) <= 1  # inside the squares only the smooth grain moves, by a level or so
    assert (diff > 4).mean() < 0.25  # only pixels on square edges blend
