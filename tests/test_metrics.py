"""The metrics on hand-worked cases, and PQ^scene against torchmetrics where the rules coincide."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchmetrics.detection import PanopticQuality

from pvlff.inference.metrics import instance_coverage, scene_panoptic_quality, semantic_scores

WALL, CHAIR, SOFA = 1, 4, 6  # stuff, thing, thing
THINGS = (CHAIR, SOFA)


def pq(ps, pi, gs, gi, **kwargs):
    return scene_panoptic_quality(np.array(ps), np.array(pi), np.array(gs), np.array(gi), THINGS, **kwargs)


def test_a_perfect_prediction_scores_100_with_other_instance_numbers():
    gs, gi = [WALL, WALL, CHAIR, CHAIR, SOFA], [0, 0, 1, 1, 2]
    out = pq(gs, [7, 7, 5, 5, 9], gs, gi)  # instance numbers are arbitrary; stuff ids ignored
    assert out["pq"] == out["sq"] == out["rq"] == 100.0
    assert out["per_class"][CHAIR] == {"pq": 100.0, "sq": 100.0, "rq": 100.0, "tp": 1, "fp": 0, "fn": 0}


def test_a_thing_whose_id_changes_between_views_is_split():
    # two views of one chair (5 pixels each); the prediction calls it 1 in view 0 and 2 in view 1
    gs = np.full((2, 5), CHAIR)
    gi = np.ones((2, 5), int)
    even = pq(gs, np.array([[1] * 5, [2] * 5]), gs, gi)
    assert even["per_class"][CHAIR] == {"pq": 0.0, "sq": 0.0, "rq": 0.0, "tp": 0, "fp": 2, "fn": 1}
    uneven = pq(gs, np.array([[1] * 5, [1, 1, 2, 2, 2]]), gs, gi)  # 7 of 10 pixels keep id 1
    assert uneven["per_class"][CHAIR]["tp"] == 1 and uneven["per_class"][CHAIR]["fp"] == 1
    assert uneven["pq"] == pytest.approx(100 * 0.7 / 1.5)
    assert uneven["sq"] == pytest.approx(70.0) and uneven["rq"] == pytest.approx(100 / 1.5)


def test_a_stuff_class_in_two_pieces_is_one_segment():
    gs = [WALL, WALL, SOFA, WALL, WALL]
    out = pq(gs, [0, 0, 3, 8, 8], gs, [0, 0, 1, 0, 0])  # the wall's two pieces carry other ids
    assert out["per_class"][WALL] == {"pq": 100.0, "sq": 100.0, "rq": 100.0, "tp": 1, "fp": 0, "fn": 0}


def test_gt_void_pixels_are_removed_before_anything_else():
    void = 0
    # a chair (4 px) predicted with 4 more pixels on void: IoU 1, not 0.5
    gs = [CHAIR] * 4 + [void] * 4
    out = pq([CHAIR] * 8, [1] * 8, gs, [1] * 4 + [0] * 4)
    assert out["per_class"][CHAIR]["sq"] == 100.0
    # GT void goes before anything else: a sofa mostly on void is its one pixel on the wall, a
    # false positive (PVLFF's own evaluator, which keeps the void pixels, exempted it)
    gs = [WALL, WALL, void, void, void, WALL, void]
    mostly = pq([WALL, SOFA, SOFA, SOFA, SOFA, WALL, void], [0, 3, 3, 3, 3, 0, 0], gs, [0] * 7)
    assert mostly["per_class"][SOFA]["fp"] == 1


def test_a_class_absent_from_gt_counts_with_zero():
    gs = [WALL, WALL, WALL, CHAIR]
    out = pq([WALL, WALL, WALL, SOFA], [0, 0, 0, 1], gs, [0, 0, 0, 1])
    assert out["per_class"][SOFA] == {"pq": 0.0, "sq": 0.0, "rq": 0.0, "tp": 0, "fp": 1, "fn": 0}
    assert out["pq"] == pytest.approx((100 + 0 + 0) / 3)  # wall, chair (missed), sofa (false)
    assert out["sq"] == pytest.approx(100 / 3)  # SQ 0 for the classes without a true positive, as the benchmark


def test_min_class_fraction_drops_rare_classes():
    gs = [WALL] * 199 + [CHAIR]
    ps = [WALL] * 199 + [SOFA]
    assert set(pq(ps, [0] * 199 + [1], gs, [0] * 199 + [1])["per_class"]) == {WALL, CHAIR, SOFA}
    kept = pq(ps, [0] * 199 + [1], gs, [0] * 199 + [1], min_class_fraction=0.01)
    assert set(kept["per_class"]) == {WALL} and kept["pq"] == 100.0


def test_different_shapes_are_refused():
    with pytest.raises(ValueError, match="differ in shape"):
        scene_panoptic_quality(np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 2)), np.zeros((3, 2)), THINGS)
    with pytest.raises(ValueError, match="differ in shape"):
        semantic_scores(np.zeros(4), np.zeros(5), 3)


def test_scene_pq_equals_torchmetrics_on_a_whole_scene_as_one_element():
    rng = np.random.default_rng(0)
    v, h, w = 3, 12, 16
    gs = rng.choice([WALL, 2, CHAIR, SOFA], (v, h, w))
    gi = np.where(np.isin(gs, THINGS), rng.integers(1, 4, (v, h, w)), 0)
    # a prediction that keeps most pixels and scrambles a block of each view
    ps, pi = gs.copy(), gi.copy()
    ps[:, :5, :6] = rng.choice([WALL, 2, CHAIR, SOFA], (v, 5, 6))
    pi[:, :5, :6] = np.where(np.isin(ps[:, :5, :6], THINGS), rng.integers(1, 4, (v, 5, 6)), 0)
    pi[:, 8:, :] = np.where(np.isin(ps[:, 8:, :], THINGS), 1, 0)  # merge instances at the bottom
    ours = scene_panoptic_quality(ps, pi, gs, gi, THINGS)
    metric = PanopticQuality(things=set(THINGS), stuffs={WALL, 2}, return_sq_and_rq=True)
    to = lambda s, i: torch.from_numpy(np.stack([s, i], -1))[None]  # noqa: E731
    tm_pq, tm_sq, tm_rq = metric(to(ps, pi), to(gs, gi)).tolist()
    assert ours["pq"] == pytest.approx(100 * tm_pq, abs=1e-4)
    assert 0 < ours["pq"] < 100 and ours["rq"] == pytest.approx(100 * tm_rq, abs=1e-4)


def test_miou_and_macc_from_one_confusion_matrix():
    gt = np.array([[1, 1, 1, 2], [2, 2, 0, 0]])
    pred = np.array([[1, 1, 2, 2], [2, 1, 1, 3]])  # void pixels (gt 0) are not counted
    out = semantic_scores(pred, gt, num_classes=4)
    # class 1: tp 2, fp 1, fn 1 -> IoU 0.5, acc 2/3; class 2: tp 2, fp 1, fn 1 -> IoU 0.5, acc 2/3
    assert out["miou"] == pytest.approx(50.0) and out["macc"] == pytest.approx(200 / 3)
    assert np.isnan(out["iou"][3]) and np.isnan(out["iou"][0])  # only predicted, or void


def test_coverage_takes_the_best_iou_per_gt_instance_weighted_by_area():
    gs = np.array([CHAIR] * 4 + [SOFA] * 2 + [WALL] * 2)
    gi = np.array([1] * 4 + [2] * 2 + [0] * 2)
    pred = np.array([5, 5, 5, 6, 6, 6, -1, -1])
    out = instance_coverage(pred, gs, gi, THINGS)
    # chair: best 3/4 (with 5); sofa: 2/3 (with 6: 3 pixels, 2 shared); -1 is no instance
    assert out["instances"] == 2
    assert out["mcov"] == pytest.approx(100 * (0.75 + 2 / 3) / 2)
    assert out["mwcov"] == pytest.approx(100 * (0.75 * 4 + 2 / 3 * 2) / 6)


def test_thing_segments_count_class_and_id_pairs_over_all_views():
    from pvlff.inference.scoring import thing_segments

    mask = np.zeros(8, bool)
    mask[[CHAIR, SOFA]] = True
    semantic = np.array([[WALL, CHAIR, CHAIR, SOFA], [CHAIR, SOFA, SOFA, WALL]])
    instance = np.array([[0, 1, 1, 1], [2, 1, 1, 0]])  # chair 1 and 2, sofa 1 seen in both views
    assert thing_segments(semantic, instance, mask) == 3


def test_coverage_per_class():
    gs = np.array([CHAIR] * 4 + [SOFA] * 2 + [WALL] * 2)
    gi = np.array([1] * 4 + [2] * 2 + [0] * 2)
    out = instance_coverage(np.array([5, 5, 5, 6, 6, 6, -1, -1]), gs, gi, THINGS)
    assert out["per_class"] == pytest.approx({CHAIR: 75.0, SOFA: 100 * 2 / 3})
