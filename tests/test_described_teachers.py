"""Rooms that describe themselves, and the stand-in teachers that read what a view shows instead
of the answer: the described LSeg stand-in (features made of the room's descriptions) and the SAM
stand-in cut by the image (outlines made of the view's superpixels)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from test_teachers import _teacher

from data_modules.procedural.descriptions import colour_name, describe_room
from data_modules.readers.builtin import read_scene
from pvlff.teachers.image_sam import _Superpixels


@pytest.fixture(scope="module")
def lseg(small_scene):
    teacher = _teacher("vl", "described_lseg")
    teacher.prepare(small_scene)
    return teacher


@pytest.fixture(scope="module")
def sam(small_scene):
    teacher = _teacher("instance", "image_sam")
    teacher.prepare(small_scene)
    return teacher


def _without_labels(scene):
    """The scene with its class and instance ids scrambled: what a teacher that reads no GT
    labels must not notice."""
    rng = np.random.default_rng(0)
    return dataclasses.replace(
        scene,
        semantic=rng.permutation(scene.semantic.ravel()).reshape(scene.semantic.shape),
        instance=scene.instance[::-1],
    )


@pytest.mark.parametrize(
    ("rgb", "name"),
    [
        ((0.55, 0.36, 0.2), "brown"),
        ((0.92, 0.92, 0.9), "white"),
        ((0.8, 0.72, 0.62), "beige"),
        ((0.3, 0.3, 0.33), "grey"),
        ((0.1, 0.1, 0.12), "black"),
        ((0.85, 0.2, 0.2), "red"),
        ((0.25, 0.35, 0.55), "blue"),
        ((0.35, 0.5, 0.3), "green"),
        ((0.9, 0.75, 0.2), "yellow"),
        ((0.6, 0.3, 0.7), "purple"),
    ],
)
def test_colour_names_are_the_everyday_ones(rgb, name):
    assert colour_name(np.array(rgb)) == name


def test_a_generated_room_describes_its_objects_and_parts(small_scene, small_scene_dir):
    meta = small_scene.metadata
    objects, parts = meta["objects"], meta["parts"]
    assert len(objects) > 20 and len(parts) > len(objects)
    nouns = {o["noun"] for o in objects}
    assert {"wall", "floor", "bed", "chair", "sofa", "box"} <= nouns
    for o in objects:
        assert o["description"].endswith(o["noun"]) and o["colour"] in o["description"]
        assert o["size"] in ("small", "medium", "large")
    chair = next(o for o in objects if o["noun"] == "chair")
    assert {"leg", "seat", "back"} <= set(chair["parts"])
    bed = next(o for o in objects if o["noun"] == "bed")
    assert "pillow" in bed["parts"]
    pillow = next(p for p in parts if p["name"] == "pillow")
    assert pillow["description"].endswith("pillow of the bed") and objects[pillow["object"]]["noun"] == "bed"
    # every instance the labels hold is described, with its class
    described = {o["instance"]: o["class"] for o in objects if o["instance"]}
    assert {int(k): v for k, v in meta["instance_classes"].items()} == described
    # the part maps and the points agree with the labels: a part belongs to one instance
    part_object = np.array([p["object"] for p in parts])
    instance_of = np.array([o["instance"] for o in objects])[part_object]
    shows = small_scene.part >= 0
    assert shows.mean() > 0.99  # a closed room: every pixel shows a part
    np.testing.assert_array_equal(instance_of[small_scene.part[shows]], small_scene.instance[shows])
    points = small_scene.points
    assert points.part is not None and (points.part >= 0).all()
    np.testing.assert_array_equal(instance_of[points.part], points.instance)
    again = read_scene(small_scene_dir)  # written and read back the same
    np.testing.assert_array_equal(again.part, small_scene.part)


def test_sizes_are_ranked_within_a_kind():
    """Within a kind, every object called small is smaller than every one called large, and a kind
    of one object is medium."""
    from conftest import compose_config
    from data_modules.classes import ClassSet
    from data_modules.procedural.generator import scene_rngs
    from data_modules.procedural.layout import build_room

    cfg = compose_config("generate", [])
    room = build_room(cfg.scene, ClassSet.from_config(cfg.classes), scene_rngs(0)[0])
    objects = describe_room(room)["objects"]
    volume = np.prod(2 * room.boxes.bounds.half, axis=1)
    ranked = 0
    for noun in {o["noun"] for o in objects}:
        kin = [i for i, o in enumerate(objects) if o["noun"] == noun]
        small = [volume[i] for i in kin if objects[i]["size"] == "small"]
        large = [volume[i] for i in kin if objects[i]["size"] == "large"]
        if len(kin) == 1:
            assert objects[kin[0]]["size"] == "medium", noun
        if small and large:
            assert max(small) < min(large), noun
            ranked += 1
    assert ranked >= 1  # the default room has a kind with both


def test_described_lseg_reads_descriptions_not_labels(lseg, small_scene):
    f = lseg(small_scene.frame(3))
    assert f.shape == (18, 24, 384) and f.dtype == np.float32
    blind = _teacher("vl", "described_lseg")
    blind.prepare(_without_labels(small_scene))
    np.testing.assert_array_equal(f, blind(_without_labels(small_scene).frame(3)))
    # CLIP-low cosines with the class names, small leads
    prompts = lseg.encode_text(list(small_scene.classes.names))
    unit = f / np.linalg.norm(f, axis=-1, keepdims=True)
    sims = np.sort(unit.reshape(-1, 384) @ prompts.T, axis=1)
    assert 0.1 < sims[:, -1].mean() < 0.4
    assert np.median(sims[:, -1] - sims[:, -2]) < 0.1


def test_described_lseg_answers_attribute_phrases(lseg, small_scene):
    """An object's cells answer to a phrase of its own colour more than to one of another colour."""
    objects = small_scene.metadata["objects"]
    part_object = np.array([p["object"] for p in small_scene.metadata["parts"]])
    wins = total = 0
    for v in range(0, small_scene.num_frames, 2):
        obj = part_object[np.maximum(small_scene.part[v], 0)][::2, ::2]  # the cells of half resolution
        feats = lseg(small_scene.frame(v))
        for i in np.unique(obj):
            cells, o = obj == i, objects[i]
            if cells.sum() < 6:
                continue
            other = next(c for c in ("red", "blue", "green", "white", "brown") if c != o["colour"])
            phrases = lseg.encode_text([f"a {o['colour']} {o['noun']}", f"a {other} {o['noun']}"])
            sims = feats[cells] @ phrases.T
            wins += int(sims[:, 0].mean() > sims[:, 1].mean())
            total += 1
    assert total >= 10 and wins / total > 0.7


def test_described_lseg_errors_stay_on_the_surface_in_two_views(small_scene):
    """Two real views of one surface: cells that show the same points lean the same way."""
    teacher = _teacher("vl", "described_lseg", ["teacher.vl.view_share=0"])
    teacher.prepare(small_scene)
    from data_modules.camera import backproject

    pts = [
        backproject(small_scene.depth[i], small_scene.intrinsics, small_scene.ray_transform, small_scene.poses[i])
        for i in range(small_scene.num_frames)
    ]
    fields = [teacher._error_field(p, i) for i, p in enumerate(pts)]
    # pairs of pixels of two views within 1 cm of each other in the world read one error field
    a, b = pts[0].reshape(-1, 3), pts[1].reshape(-1, 3)
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    i, j = np.nonzero(d < 0.01)
    assert len(i) > 20, "views 0 and 1 of the small scene should share surface"
    here, there = fields[0].ravel()[i], fields[1].ravel()[j]
    assert np.corrcoef(here, there)[0, 1] > 0.95 and np.median(np.abs(here - there)) < 0.03
    other = _teacher("vl", "described_lseg", ["teacher.vl.view_share=0.5"])
    other.prepare(small_scene)
    moved = other._error_field(pts[1], 1).ravel()[j] - other._error_field(pts[0], 0).ravel()[i]
    assert np.median(np.abs(moved)) > 2 * np.median(np.abs(here - there))  # a share drawn anew per view


def test_described_teachers_refuse_a_scene_without_descriptions(small_scene):
    bare = dataclasses.replace(small_scene, part=None)
    with pytest.raises(ValueError, match="no part maps"):
        _teacher("vl", "described_lseg").prepare(bare)
    with pytest.raises(ValueError, match="no part maps"):
        _teacher("instance", "image_sam").prepare(bare)


def test_image_sam_outlines_are_made_of_the_views_superpixels(sam, small_scene):
    frame = small_scene.frame(5)
    masks = sam(frame)
    assert masks.ndim == 3 and masks.shape[1:] == frame.depth.shape and len(masks) > 5
    coarse = sam.superpixels(frame, sam.segment_scale)
    fine = sam.superpixels(frame, sam.subpart_scale)
    for m in masks:  # each mask takes every superpixel of one of the two scales whole or not at all
        whole = [np.all(np.isin(np.unique(s[m]), np.unique(s[~m]), invert=True)) for s in (coarse, fine)]
        assert any(whole)
    blind = _teacher("instance", "image_sam")
    blind.prepare(_without_labels(small_scene))
    np.testing.assert_array_equal(masks, blind(_without_labels(small_scene).frame(5)))


def test_image_sam_leaks_follow_colour_across_a_border():
    """Three superpixels in a row: the mask on the left one leaks into its neighbour of nearly its
    colour at the same depth, not into one of another colour, nor across a depth jump."""
    segments = np.repeat(np.repeat(np.array([[0, 1, 2]]), 4, 0), 4, 1)  # [4, 12]
    rgb = np.zeros((4, 12, 3), np.uint8)
    rgb[:, :4], rgb[:, 4:8], rgb[:, 8:] = (200, 40, 40), (205, 45, 40), (40, 40, 200)
    frame = _frame(rgb, np.full((4, 12), 2.0, np.float32))
    view = _Superpixels(segments, frame)
    left = np.array([True, False, False])
    leaked = view.leak(left, contrast=0.08, depth_step=0.05)
    assert leaked[:, :8].all() and not leaked[:, 8:].any()
    stepped = np.full((4, 12), 2.0, np.float32)
    stepped[:, 4:8] = 3.0
    assert not _Superpixels(segments, _frame(rgb, stepped)).leak(left, 0.08, 0.05)[:, 4:].any()


def _frame(rgb, depth):
    from data_modules.scene import Frame

    return Frame(0, "0", rgb, depth, None, None)


def test_attribute_and_part_phrases_are_scored_against_the_objects_that_have_them(small_scene, benchmark_module):
    phrases = benchmark_module("phrase_queries").described_phrases(small_scene.points.part, small_scene.metadata)
    objects = small_scene.metadata["objects"]
    part_object = np.array([p["object"] for p in small_scene.metadata["parts"]])
    obj = part_object[small_scene.points.part]
    assert phrases["attribute"] and phrases["part"]
    for phrase, truth in phrases["attribute"].items():
        words = phrase.split()
        chosen = {objects[i]["noun"] for i in np.unique(obj[truth])}
        assert chosen == {words[-1]} and truth.any()
        assert all(words[1] in (objects[i]["colour"], objects[i]["material"]) for i in np.unique(obj[truth]))
        # the kind's other objects, of another colour or material, are not meant
        kin = [i for i, o in enumerate(objects) if o["noun"] == words[-1] and o["instance"]]
        assert len({objects[i]["colour"] for i in kin} | {objects[i]["material"] for i in kin}) > 2
    pillows = phrases["part"]["the pillow"]
    assert {small_scene.metadata["parts"][p]["name"] for p in np.unique(small_scene.points.part[pillows])} == {"pillow"}


def test_described_lseg_gives_the_same_features_on_one_thread_as_on_several(
    lseg, small_scene, small_scene_dir, tmp_path
):
    """The features do not hang on how the linear algebra splits its work (a null space read off an
    SVD did: its basis is any, and the gap moved with the thread count)."""
    import os
    import subprocess
    import sys

    out = tmp_path / "one_thread.npy"
    code = (
        "import sys, numpy as np; sys.path.insert(0, 'tests'); from test_teachers import _teacher;"
        "from data_modules.readers.builtin import read_scene;"
        f"s = read_scene({str(small_scene_dir)!r}); t = _teacher('vl', 'described_lseg'); t.prepare(s);"
        f"np.save({str(out)!r}, t(s.frame(4)))"
    )
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=Path(__file__).resolve().parents[1])
    np.testing.assert_allclose(np.load(out), lseg(small_scene.frame(4)), atol=1e-4)
