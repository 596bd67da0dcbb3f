"""The offline teachers: shapes, determinism, and the properties that make them useful stand-ins."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hydra.utils import instantiate

from conftest import compose_config
from pvlff.teachers.base import NoTextEncoderError, filter_masks
from pvlff.viz.teacher_preview import upsample


def _teacher(group: str, option: str, overrides: list[str] = ()):
    cfg = compose_config("precompute", [f"teacher/{group}={option}", *overrides])
    return instantiate(cfg.teacher[group])


@pytest.fixture(scope="module")
def lseg(small_scene):
    teacher = _teacher("vl", "simulated_lseg")
    teacher.prepare(small_scene)
    return teacher


def _pixel_accuracy(teacher, scene, frames) -> float:
    prompts = teacher.encode_text(list(scene.classes.names))
    hits = total = 0
    for i in frames:
        pred = (upsample(teacher(scene.frame(i)), scene.image_size) @ prompts.T).argmax(-1)
        labelled = scene.semantic[i] != scene.classes.void_id
        hits += (pred == scene.semantic[i])[labelled].sum()
        total += labelled.sum()
    return hits / total


def test_simulated_lseg_shapes_and_determinism(lseg, small_scene):
    f = lseg(small_scene.frame(3))
    assert f.shape == (9, 12, 384) and f.dtype == np.float32  # a quarter of 36 x 48
    np.testing.assert_array_equal(f, lseg(small_scene.frame(3)))
    assert not np.array_equal(f, lseg(small_scene.frame(4)))


def test_simulated_lseg_is_right_on_most_pixels_but_not_all(lseg, small_scene):
    accuracy = _pixel_accuracy(lseg, small_scene, range(small_scene.num_frames))
    assert 0.6 < accuracy < 0.99


def test_simulated_lseg_confuses_with_close_classes(small_scene):
    teacher = _teacher("vl", "simulated_lseg", ["teacher.vl.confusion_rate=1.0", "teacher.vl.noise_std=0"])
    teacher.prepare(small_scene)
    frame = small_scene.frame(2)
    labels = teacher._confused_labels(frame)
    for inst in np.unique(frame.instance[frame.instance > 0]):
        region = frame.instance == inst
        true, named = np.bincount(frame.semantic[region]).argmax(), labels[region][0]
        assert named != true and named in teacher._close[true]
    # with every instance confused, pixel accuracy collapses
    assert _pixel_accuracy(teacher, small_scene, [2]) < 0.2


def test_any_prompt_is_answered_by_similarity(lseg, small_scene):
    scene = small_scene
    sofa = scene.classes.id_of("sofa")
    frame = next(i for i in range(scene.num_frames) if (scene.semantic[i] == sofa).sum() > 20)
    feats = upsample(lseg(scene.frame(frame)), scene.image_size)
    prompts = lseg.encode_text(["couch", "a place to sleep"])
    on_sofa = feats[scene.semantic[frame] == sofa] @ prompts.T
    assert np.median(on_sofa[:, 0]) > np.median(on_sofa[:, 1])  # a sofa looks more like a couch than a bed
    assert lseg.encode_text(["bed"]) @ lseg.encode_text(["a place to sleep"]).T > 0.5


def test_simulated_lseg_needs_ground_truth(small_scene):
    teacher = _teacher("vl", "simulated_lseg")
    unlabelled = dataclasses.replace(small_scene, semantic=None, instance=None, points=None)
    with pytest.raises(ValueError, match="no ground-truth classes: the simulated LSeg needs them"):
        teacher.prepare(unlabelled)


def test_random_conv_features_have_no_text_side(small_scene):
    teacher = _teacher("vl", "random_conv")
    f = teacher(small_scene.frame(0))
    assert f.shape == (9, 12, 64) and teacher.dim == 64 and not teacher.has_text
    np.testing.assert_array_equal(f, _teacher("vl", "random_conv")(small_scene.frame(0)))
    assert not np.array_equal(f, _teacher("vl", "random_conv", ["teacher.vl.seed=1"])(small_scene.frame(0)))
    assert f.std() > 0.01
    with pytest.raises(NoTextEncoderError, match="no text side"):
        teacher.encode_text(["sofa"])


def test_multiscale_masks_are_nested_overlapping_and_uncapped(small_scene):
    teacher = _teacher("instance", "multiscale")
    masks = teacher(small_scene.frame(5))
    assert masks.dtype == bool and masks.shape[1:] == small_scene.image_size
    np.testing.assert_array_equal(masks, teacher(small_scene.frame(5)))
    areas = masks.reshape(len(masks), -1).sum(1)
    assert len(masks) > 32 and areas.min() > 20
    flat = masks.reshape(len(masks), -1).astype(np.float32)
    inter = flat @ flat.T
    iou = inter / (areas[:, None] + areas[None] - inter)
    np.fill_diagonal(iou, 0)
    assert iou.max() <= 0.8
    contained = inter / areas[:, None]  # share of mask i inside mask j
    np.fill_diagonal(contained, 0)
    nested = (contained > 0.95) & (areas[None, :] > 1.5 * areas[:, None])
    assert nested.sum() > 10, "some masks lie inside larger ones (the hierarchy)"
    assert (masks.sum(0) >= 2).mean() > 0.5, "masks overlap"


def test_filter_masks_drops_small_and_duplicates_but_keeps_nested():
    big = np.zeros((20, 20), bool)
    big[2:18, 2:18] = True
    near_copy = big.copy()
    near_copy[2, 2:6] = False  # IoU > 0.8 with big
    inner = np.zeros_like(big)
    inner[5:10, 5:10] = True  # nested in big
    tiny = np.zeros_like(big)
    tiny[0, 0:3] = True
    kept = filter_masks(np.stack([big, near_copy, inner, tiny]), min_area=5, max_iou=0.8)
    assert len(kept) == 2
    np.testing.assert_array_equal(kept[0], big)
    np.testing.assert_array_equal(kept[1], inner)


def test_ground_truth_masks_are_the_labelled_segments_of_a_frame(small_scene):
    teacher = _teacher("instance", "gt_masks")
    teacher.prepare(small_scene)
    frame = small_scene.frame(3)
    masks = teacher(frame)
    labelled = frame.semantic != small_scene.classes.void_id
    pairs = {(int(s), int(i)) for s, i in zip(frame.semantic[labelled], frame.instance[labelled], strict=True)}
    assert len(masks) == len(pairs) and masks.dtype == bool
    assert (masks.sum(0) == labelled).all()  # disjoint, covering every labelled pixel, never void
    for m in masks:  # each mask is one whole (class, instance) segment
        assert len({(int(s), int(i)) for s, i in zip(frame.semantic[m], frame.instance[m], strict=True)}) == 1


def test_ground_truth_masks_refuse_a_scene_without_instances(small_scene):
    import dataclasses

    unlabelled = dataclasses.replace(small_scene, semantic=None, instance=None)
    with pytest.raises(ValueError, match="no ground-truth instances: teacher/instance=gt_masks is a diagnosis"):
        _teacher("instance", "gt_masks").prepare(unlabelled)


def test_simulated_sam_gives_objects_and_their_parts_nested(small_scene):
    teacher = _teacher(
        "instance", "simulated_sam", ["teacher.instance.min_area=5", "teacher.instance.parts_probability=1"]
    )
    teacher.prepare(small_scene)
    frame = small_scene.frame(2)
    masks = teacher(frame)
    np.testing.assert_array_equal(masks, teacher(frame))  # the same masks on every run
    labelled = frame.semantic != small_scene.classes.void_id
    segment = frame.semantic.astype(np.int64) * 1000 + frame.instance
    objects = [segment == s for s in np.unique(segment[labelled])]
    iou = np.array([[(m & o).sum() / (m | o).sum() for o in objects] for m in masks])
    assert (iou.max(0) > 0.7).mean() > 0.6  # most objects found whole (boundaries jittered)
    inside = np.array([[(m & o).sum() / m.sum() for o in objects] for m in masks])
    parts = (inside.max(1) > 0.99) & (iou.max(1) < 0.9)  # wholly inside an object, smaller than it
    assert parts.any()  # nested: parts inside the masks of their objects
    assert ((masks & labelled).sum(axis=(1, 2)) > 0.8 * masks.sum(axis=(1, 2))).all()  # jitter: a pixel or two of void


def test_simulated_sam_knobs_miss_and_drop(small_scene):
    none = _teacher("instance", "simulated_sam", ["teacher.instance.miss_probability=1",
                                                   "teacher.instance.merge_probability=0",
                                                   "teacher.instance.parts_probability=0"])  # fmt: skip
    none.prepare(small_scene)
    assert len(none(small_scene.frame(0))) == 0
    big = _teacher("instance", "simulated_sam", ["teacher.instance.min_area=400"])
    big.prepare(small_scene)
    assert (big(small_scene.frame(0)).sum(axis=(1, 2)) > 400).all()
    import dataclasses

    with pytest.raises(ValueError, match="no ground-truth instances: the simulated SAM needs them"):
        none.prepare(dataclasses.replace(small_scene, semantic=None, instance=None))
