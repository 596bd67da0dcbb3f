"""The procedural room: determinism, labels, visibility, geometry consistency across views."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SMALL_SCENE, compose_config
from data_modules.camera import PINHOLE, backproject, camera_directions, project
from data_modules.classes import ClassSet
from data_modules.procedural.generator import generate_scene, scene_rngs
from data_modules.procedural.geometry import first_hit
from data_modules.procedural.layout import STRUCTURE, LayoutError, build_room


def _scene_cfg(extra: list[str] = ()):
    return compose_config("generate", [*SMALL_SCENE, *extra])


def test_same_seed_same_scene_other_seed_other_scene():
    cfg = _scene_cfg()
    classes = ClassSet.from_config(cfg.classes)
    a = generate_scene(cfg.scene, classes, 7, False, cfg.sensor)
    b = generate_scene(cfg.scene, classes, 7, False, cfg.sensor)
    c = generate_scene(cfg.scene, classes, 8, False, cfg.sensor)
    for key in ("rgb", "depth", "poses", "semantic", "instance"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    np.testing.assert_array_equal(a.points.xyz, b.points.xyz)
    assert not np.array_equal(a.poses, c.poses) and not np.array_equal(a.rgb, c.rgb)


def test_trajectory_settings_do_not_change_the_room():
    classes = ClassSet.from_config(_scene_cfg().classes)
    a = generate_scene(_scene_cfg().scene, classes, 3, False, _scene_cfg().sensor)
    b = generate_scene(_scene_cfg(["scene.trajectory.target_jitter=0.3"]).scene, classes, 3, False, _scene_cfg().sensor)
    assert a.metadata["instance_classes"] == b.metadata["instance_classes"]
    assert not np.array_equal(a.poses, b.poses)


def test_every_instance_id_has_one_class(small_scene):
    s = small_scene
    declared = {int(k): v for k, v in s.metadata["instance_classes"].items()}
    for sem, ins in ((s.semantic.ravel(), s.instance.ravel()), (s.points.semantic, s.points.instance)):
        pairs = np.unique(np.stack([ins, sem], 1), axis=0)
        labelled = pairs[pairs[:, 0] > 0]
        assert len(np.unique(labelled[:, 0])) == len(labelled), "an instance id carries two classes"
        assert all(declared[i] == c for i, c in labelled)
        # id 0 is void clutter only
        assert set(pairs[pairs[:, 0] == 0, 1]) <= {s.classes.void_id}


def test_default_room_has_several_instances_of_every_thing():
    cfg = compose_config("generate", [])
    classes = ClassSet.from_config(cfg.classes)
    room = build_room(cfg.scene, classes, scene_rngs(0)[0])
    per_class = np.bincount(list(room.instance_classes.values()), minlength=len(classes))
    wanted = ["bed", "chair", "sofa", "television", "toilet", "sink", "bag"]
    assert all(per_class[classes.id_of(n)] >= 2 for n in wanted), dict(zip(classes.names, per_class, strict=True))
    assert all(
        per_class[classes.id_of(n)] >= 1
        for n in ["door", "window", "cabinet", "table", "shelves", "curtain", "lamp", "counter", "otherprop"]
    )
    # every non-structural object lies inside the room (groups of parts are objects, in order)
    bounds = room.boxes.bounds
    furniture = np.array([not o.structural for o in room.objects])
    assert (bounds.centre - bounds.half)[furniture].min() > -1e-3
    assert ((bounds.centre + bounds.half)[furniture] <= room.size + 1e-3).all()


def test_a_room_too_small_for_its_furniture_is_a_clear_error():
    cfg = _scene_cfg(["scene.room.size=[2.0,2.0,2.7]", "scene.placement.max_tries=20"])
    with pytest.raises(LayoutError, match="could not place .* enlarge scene.room.size"):
        generate_scene(cfg.scene, ClassSet.from_config(cfg.classes), 0, False, cfg.sensor)


def test_every_view_sees_several_objects(small_scene):
    s = small_scene
    structural = {s.classes.id_of(n) for n in STRUCTURE}
    for v in range(s.num_frames):
        ids, counts = np.unique(s.instance[v], return_counts=True)
        cls = {i: c for i, c in zip(s.instance[v].ravel(), s.semantic[v].ravel(), strict=True)}
        objects = [i for i, n in zip(ids, counts, strict=True) if i > 0 and cls[i] not in structural and n >= 5]
        assert len(objects) >= 3, f"view {v} sees {len(objects)} objects"


def test_views_vary_in_height_yaw_and_pitch(small_scene):
    poses = small_scene.poses
    forward = poses[:, :3, 2]
    pitch = np.degrees(np.arcsin(forward[:, 2]))
    yaw = np.degrees(np.arctan2(forward[:, 1], forward[:, 0]))
    assert np.ptp(poses[:, 2, 3]) > 0.1 and np.ptp(pitch) > 5 and np.ptp(yaw) > 20
    # camera-to-world rotations are proper and the image x axis stays level (no roll)
    np.testing.assert_allclose(np.linalg.det(poses[:, :3, :3]), 1.0, atol=1e-9)
    np.testing.assert_allclose(poses[:, 2, 0], 0.0, atol=1e-9)


def test_held_out_split_is_every_fourth_view(small_scene):
    assert small_scene.split["test"].tolist() == list(range(0, small_scene.num_frames, 4))
    assert len(np.intersect1d(small_scene.split["train"], small_scene.split["test"])) == 0
    assert len(small_scene.split["train"]) + len(small_scene.split["test"]) == small_scene.num_frames


def test_poses_and_intrinsics_reproject_points_to_where_they_were_rendered(small_scene):
    """A surface point rendered at a pixel of view j, projected into view i and cast again
    through exactly that image position, is hit at its projected depth when visible and is
    never seen behind itself."""
    s = small_scene
    cfg = _scene_cfg()
    room = build_room(cfg.scene, s.classes, scene_rngs(int(s.name.rsplit("-s", 1)[1]))[0])
    h, w = s.image_size
    visible_total = 0
    for j in range(s.num_frames - 1):  # consecutive views overlap
        i = j + 1
        pts = backproject(s.depth[j].astype(np.float64), s.intrinsics, PINHOLE, s.poses[j]).reshape(-1, 3)
        uv, z = project(pts, s.intrinsics, PINHOLE, s.poses[i])
        inside = (z > 0.05) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        dirs = camera_directions(s.intrinsics, PINHOLE, uv[inside]) @ s.poses[i][:3, :3].T
        origins = np.broadcast_to(s.poses[i][:3, 3], dirs.shape)
        t, part = first_hit(room.boxes, origins, dirs)
        tol = 1e-5 * z[inside]  # depth is stored as float32
        assert (t <= z[inside] + tol).all(), "a point was seen behind the surface it lies on"
        seen = np.abs(t - z[inside]) < tol
        assert seen.mean() > 0.3
        # and it is the same object: the instance rendered at pixel j is the part's instance
        np.testing.assert_array_equal(room.part_instance[part[seen]], s.instance[j].ravel()[inside][seen])
        visible_total += seen.sum()
    assert visible_total > 1000


def test_labels_agree_across_views(small_scene):
    s = small_scene
    h, w = s.image_size
    for j in range(s.num_frames - 1):
        i = j + 1
        pts = backproject(s.depth[j].astype(np.float64), s.intrinsics, PINHOLE, s.poses[j]).reshape(-1, 3)
        uv, z = project(pts, s.intrinsics, PINHOLE, s.poses[i])
        u, v = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
        inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        visible = inside.copy()
        # within a coarse pixel the depth changes by a few per cent on slanted surfaces
        visible[inside] = np.abs(s.depth[i][v[inside], u[inside]] - z[inside]) < 0.05 * z[inside]
        assert visible.sum() > 0.2 * len(pts)
        assert (s.instance[i][v[visible], u[visible]] == s.instance[j].ravel()[visible]).mean() > 0.9


def test_labelled_points_lie_on_rendered_surfaces(small_scene):
    s = small_scene
    uv, z = project(s.points.xyz.astype(np.float64), s.intrinsics, PINHOLE, s.poses[0])
    h, w = s.image_size
    u, v = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    on_surface = inside.copy()
    on_surface[inside] = np.abs(s.depth[0][v[inside], u[inside]] - z[inside]) < 0.01
    assert on_surface.sum() > 100
    assert (s.instance[0][v[on_surface], u[on_surface]] == s.points.instance[on_surface]).mean() > 0.9
