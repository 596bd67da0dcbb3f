"""The RGB-D mask teacher: it reads no ground truth, breaks borders at depth jumps and concave
edges, joins the faces of a convex object, and nests parts inside objects."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hydra.errors import InstantiationException
from test_teachers import _teacher

from data_modules.camera import surface_normals
from pvlff.teachers.rgbd_segments import UnionFind, borders


def test_borders_are_continuous_where_the_depth_goes_on_and_broken_at_a_jump():
    labels = np.repeat(np.array([[0, 0, 1, 1, 2, 2]]), 4, axis=0)
    depth = np.repeat(np.array([[2.0, 2.0, 2.02, 2.02, 3.0, 3.0]]), 4, axis=0)
    pairs, continuous = borders(labels, depth, 0.03)
    assert pairs.tolist() == [[0, 1], [1, 2]] and continuous.tolist() == [True, False]


def test_normals_of_a_plane_are_one_direction():
    v, u = np.mgrid[0:6, 0:8].astype(float)
    points = np.stack([u, v, 0.5 * u + 2.0], -1)  # the plane z = 0.5 x + 2
    n = surface_normals(points, np.ones((6, 8), bool), np.zeros(3))
    inner = n[1:-1, 1:-1].reshape(-1, 3)
    assert ((points[1:-1, 1:-1].reshape(-1, 3) * inner).sum(-1) < 0).all()  # all facing the camera
    np.testing.assert_allclose(np.abs(inner), np.broadcast_to(np.abs(inner[0]), inner.shape), atol=1e-9)
    np.testing.assert_allclose(np.abs(inner[0]), np.array([0.5, 0, 1]) / np.hypot(0.5, 1), atol=1e-9)
    assert (n[0] == 0).all()  # no neighbour on one side: no normal


def _bent_surface(turn: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Superpixels 0 | 1 | 2 side by side, 0 and 1 on one plane facing the camera at the origin
    (z = 5), 2 turning 45 degrees towards the camera (turn -1: a concave edge, as a wall meets the
    floor) or away from it (turn 1: a convex edge, as a box's faces meet): labels [8, 12], points
    [8, 12, 3], depth [8, 12]."""
    v, u = np.mgrid[0:8, 0:12].astype(float)
    z = 5.0 + turn * 0.02 * np.clip(u - 7, 0, None)
    points = np.stack([0.02 * u, 0.02 * v, z], -1)
    labels = (u // 4).astype(np.int64)
    return labels, points, z


@pytest.mark.parametrize(("turn", "joined"), [(-1.0, False), (1.0, True)])
def test_flat_borders_join_parts_and_convex_ones_objects_never_concave_ones(turn, joined):
    teacher = _teacher("instance", "rgbd")
    labels, points, depth = _bent_surface(turn)
    normals = surface_normals(points, np.ones(depth.shape, bool), np.zeros(3))
    masks = teacher._merged(labels, points, normals, depth)
    region = [labels == r for r in range(3)]
    assert any(np.array_equal(m, region[0] | region[1]) for m in masks)  # one plane: one part
    assert any(m[region[2]].all() and m[region[0]].all() for m in masks) == joined


def test_union_find_joins_transitively():
    forest = UnionFind(5)
    forest.union(0, 1)
    forest.union(3, 1)
    labels = forest.labels()
    assert labels[0] == labels[1] == labels[3] and len({labels[0], labels[2], labels[4]}) == 3


def test_the_rgbd_teacher_needs_no_labels_and_nests_parts_in_objects(small_scene):
    unlabelled = dataclasses.replace(small_scene, semantic=None, instance=None, points=None, classes=None)
    teacher = _teacher("instance", "rgbd", ["teacher.instance.min_area=5"])
    teacher.prepare(unlabelled)
    frame = unlabelled.frame(2)
    masks = teacher(frame)
    np.testing.assert_array_equal(masks, teacher(frame))
    assert masks.dtype == bool and masks.shape[1:] == frame.depth.shape and len(masks) > 3
    area = masks.reshape(len(masks), -1).sum(1)
    inside = (masks[:, None] & masks[None]).reshape(len(masks), len(masks), -1).sum(-1) == area[:, None]
    np.fill_diagonal(inside, False)
    assert inside.any()  # nested: some mask lies wholly inside a larger one
    with pytest.raises(ValueError, match="has no depth: the RGB-D segmenter needs it"):
        teacher.prepare(dataclasses.replace(unlabelled, depth=np.zeros_like(unlabelled.depth)))


def test_the_stages_chosen_are_the_stages_given():
    labels, points, depth = _bent_surface(1.0)
    normals = surface_normals(points, np.ones(depth.shape, bool), np.zeros(3))
    region = [labels == r for r in range(3)]

    def masks(stages):
        return _teacher("instance", "rgbd", [f"teacher.instance.stages=[{','.join(stages)}]"])._merged(
            labels, points, normals, depth
        )

    every = masks(["superpixels", "parts", "objects"])
    assert [m for m in every if any(np.array_equal(m, r) for r in region)]  # the superpixels themselves
    objects = masks(["objects"])
    assert all(np.array_equal(m, region[0] | region[1] | region[2]) for m in objects) and len(objects) == 1
    with pytest.raises(InstantiationException, match=r"stages: \['pixels'\]; choose from"):
        masks(["pixels"])
