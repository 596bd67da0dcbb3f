"""The realistic stand-in teachers: CLIP-like similarities, errors fixed to surfaces and repeated
from nearby views, weak classes, SAM's leaks, merges, clutter masks and fragments."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_teachers import _teacher

from data_modules.camera import backproject
from pvlff.teachers.realistic_lseg import area_pool, confusable_classes
from pvlff.teachers.surface_noise import cell_values, noise_spread, smooth_noise


@pytest.fixture(scope="module")
def lseg(small_scene):
    teacher = _teacher("vl", "realistic_lseg")
    teacher.prepare(small_scene)
    return teacher


def _world(scene, i):
    return backproject(scene.depth[i], scene.intrinsics, scene.ray_transform, scene.poses[i])


def test_surface_noise_is_a_function_of_the_world_point_alone():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, (500, 3))
    np.testing.assert_array_equal(smooth_noise(pts, 0.4, 7), smooth_noise(pts.copy(), 0.4, 7))
    assert not np.array_equal(smooth_noise(pts, 0.4, 7), smooth_noise(pts, 0.4, 8))
    # smooth: points 1 cm apart differ far less than points a metre apart
    near = np.abs(smooth_noise(pts, 0.4, 7) - smooth_noise(pts + 0.01, 0.4, 7)).mean()
    far = np.abs(smooth_noise(pts, 0.4, 7) - smooth_noise(pts + 1.0, 0.4, 7)).mean()
    assert near < 0.2 * far
    # a cell's value is constant inside it and uniform over cells
    assert cell_values(np.array([[0.1, 0.1, 0.1]]), 1.0, 3) == cell_values(np.array([[0.9, 0.2, 0.5]]), 1.0, 3)
    values = cell_values(rng.uniform(0, 100, (5000, 3)), 1.0, 3)
    assert 0.45 < values.mean() < 0.55 and values.min() >= 0 and values.max() < 1
    assert 0.3 < noise_spread(0) < 1.0


def test_realistic_lseg_is_clip_like_low_cosines_with_small_leads(lseg, small_scene):
    f = lseg(small_scene.frame(3))
    assert f.shape == (18, 24, 384) and f.dtype == np.float32  # half of 36 x 48
    np.testing.assert_array_equal(f, lseg(small_scene.frame(3)))
    prompts = lseg.encode_text([n for n in small_scene.classes.names])
    unit = f / np.linalg.norm(f, axis=-1, keepdims=True)
    sims = np.sort(unit.reshape(-1, 384) @ prompts.T, axis=1)
    assert 0.1 < sims[:, -1].mean() < 0.4  # CLIP-family: the best prompt near 0.2-0.35
    assert np.median(sims[:, -1] - sims[:, -2]) < 0.1  # leads of a few hundredths


def test_realistic_lseg_errors_stay_on_the_surface_across_views(small_scene):
    fixed = _teacher("vl", "realistic_lseg", ["teacher.vl.view_share=0"])
    fixed.prepare(small_scene)
    pts = _world(small_scene, 2)
    here = small_scene.frame(2)
    there = dataclasses.replace(here, index=7)  # the same surface points seen by another view
    shown = fixed.shown_classes(here, pts)
    assert (shown != here.semantic).any()  # some error regions
    np.testing.assert_array_equal(shown, fixed.shown_classes(there, pts))
    # with a share of the error field per view, the same points are partly named otherwise
    varying = _teacher("vl", "realistic_lseg", ["teacher.vl.view_share=0.5"])
    varying.prepare(small_scene)
    assert not np.array_equal(varying.shown_classes(here, pts), varying.shown_classes(there, pts))


def test_realistic_lseg_weak_classes_are_wrong_more_often(small_scene):
    wall = small_scene.classes.names.index("wall")
    shares = {}
    for factor in (1.0, 4.0):
        teacher = _teacher(
            "vl", "realistic_lseg", ["teacher.vl.weak_classes=[wall]", f"teacher.vl.weak_factor={factor}",
                                     "teacher.vl.class_spread=0", "teacher.vl.view_share=0"],
        )  # fmt: skip
        teacher.prepare(small_scene)
        wrong = total = 0
        for i in range(small_scene.num_frames):
            frame = small_scene.frame(i)
            on_wall = frame.semantic == wall
            wrong += (teacher.shown_classes(frame, _world(small_scene, i))[on_wall] != wall).sum()
            total += on_wall.sum()
        shares[factor] = wrong / total
    assert shares[4.0] > 2 * shares[1.0]


def test_confusers_are_text_similar_and_similar_coloured_never_void():
    emb = np.eye(4)[[0, 1, 1, 2]] + 0.1  # class 2 reads like class 1
    emb /= np.linalg.norm(emb, axis=1, keepdims=True)
    colour = np.array([[0, 0, 0], [1, 1, 1], [0.1, 0.1, 0.1], [0.05, 0.0, 0.0]])  # 3 looks like 0 and 2
    out = confusable_classes(emb, colour, void_id=0, n=1)
    assert out[1, 0] == 2 and out[3, 1] == 2  # text-similar; similar-coloured (0 is void: never)
    assert (out != 0).all() and (out != np.arange(4)[:, None]).all()


def test_area_pool_mixes_the_classes_of_a_cell():
    x = np.zeros((4, 4, 2))
    x[:, :2, 0] = x[:, 2:, 1] = 1
    np.testing.assert_allclose(area_pool(x, (1, 1))[0, 0], [0.5, 0.5])
    np.testing.assert_allclose(area_pool(x, (2, 2))[:, 0], [[1, 0], [1, 0]])


def test_realistic_teachers_need_ground_truth(small_scene):
    unlabelled = dataclasses.replace(small_scene, semantic=None, instance=None)
    with pytest.raises(ValueError, match="realistic LSeg stand-in needs them"):
        _teacher("vl", "realistic_lseg").prepare(unlabelled)
    with pytest.raises(ValueError, match="realistic SAM stand-in needs them"):
        _teacher("instance", "realistic_sam").prepare(unlabelled)


# every error switched off: only the whole objects, boundaries exact
CLEAN_SAM = [
    f"teacher.instance.{k}=0"
    for k in ("miss_probability", "small_miss_probability", "parts_probability", "leak_probability",
              "hole_probability", "merge_probability", "region_probability", "fragment_probability",
              "jitter_pixels", "min_area")
]  # fmt: skip


def _objects(frame, scene):
    key = frame.semantic.astype(np.int64) * 65536 + frame.instance
    labelled = frame.semantic != scene.classes.void_id
    return {int(k): key == k for k in np.unique(key[labelled])}


def _has(masks, target):
    return any(np.array_equal(m, target) for m in masks)


def test_realistic_sam_with_every_error_off_gives_the_objects(small_scene):
    teacher = _teacher("instance", "realistic_sam", CLEAN_SAM)
    teacher.prepare(small_scene)
    frame = small_scene.frame(2)
    masks = teacher(frame)
    objects = _objects(frame, small_scene)
    assert len(masks) == len(objects) and all(_has(masks, o) for o in objects.values())


def test_realistic_sam_merges_replace_the_objects_own_masks(small_scene):
    teacher = _teacher("instance", "realistic_sam", [*CLEAN_SAM, "teacher.instance.merge_probability=1"])
    teacher.prepare(small_scene)
    merged = 0
    for i in range(small_scene.num_frames):
        frame = small_scene.frame(i)
        masks = teacher(frame)
        objects = _objects(frame, small_scene)
        for m in masks:
            inside = [k for k, o in objects.items() if (m & o).any()]
            if len(inside) == 2:  # a union of two touching things, and neither alone
                merged += 1
                assert all(small_scene.classes.thing[k // 65536] for k in inside)
                assert not any(_has(masks, objects[k]) for k in inside)
    assert merged > 0


def test_realistic_sam_leaks_across_low_contrast_borders_and_masks_stuff_and_fragments(small_scene):
    leaky = _teacher("instance", "realistic_sam", [*CLEAN_SAM, "teacher.instance.leak_probability=1",
                                                   "teacher.instance.leak_contrast=1"])  # fmt: skip
    leaky.prepare(small_scene)
    frame = small_scene.frame(2)
    objects = _objects(frame, small_scene)
    own = [max(objects.values(), key=lambda o: (m & o).sum()) for m in leaky(frame)]
    spill = [(m & ~o).sum() for m, o in zip(leaky(frame), own, strict=True)]
    assert max(spill) > 0  # whole-object masks reaching past their own objects
    regions = _teacher("instance", "realistic_sam", [*CLEAN_SAM, "teacher.instance.region_probability=1",
                                                     "teacher.instance.fragment_probability=1"])  # fmt: skip
    regions.prepare(small_scene)
    masks = regions(frame)
    assert len(masks) > len(objects)
    stuff = ~small_scene.classes.thing_mask[frame.semantic] | (frame.semantic == small_scene.classes.void_id)
    straddling = [m for m in masks if sum((m & o).any() for o in objects.values()) > 1]
    assert any(stuff[m].mean() > 0.9 and not _has(list(objects.values()), m) for m in masks)
    assert straddling  # fragments across borders


def test_realistic_sam_repeats_its_decisions_for_views_from_nearby(small_scene):
    teacher = _teacher("instance", "realistic_sam")
    teacher.prepare(small_scene)
    draws = lambda camera: [teacher._draw((k,), 0, np.asarray(camera)) for k in range(200)]  # noqa: E731
    assert draws([0.1, 0.2, 1.1]) == draws([0.6, 0.9, 1.4])  # one camera cell
    assert np.mean(np.array(draws([0.1, 0.2, 1.1])) == np.array(draws([2.1, 0.2, 1.1]))) < 0.05
    frame = small_scene.frame(4)
    np.testing.assert_array_equal(teacher(frame), teacher(frame))
