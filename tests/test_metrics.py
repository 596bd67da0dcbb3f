"""The metrics on hand-worked cases, and PQ^scene against torchmetrics where the rules coincide."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchmetrics.detection import PanopticQuality

from pvlff.inference.metrics import best_instance_matches, instance_coverage, scene_panoptic_quality, semantic_scores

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


def test_gt_instance_id_0_is_never_an_instance():
    # a chair (id 1, 4 px) and 2 thing pixels without an instance id: only the chair is covered
    gs = np.array([CHAIR] * 6)
    gi = np.array([1, 1, 1, 1, 0, 0])
    pred = np.array([5, 5, 5, 5, 6, 6])
    out = instance_coverage(pred, gs, gi, THINGS)
    assert out["instances"] == 1 and out["mcov"] == 100.0


def test_per_frame_pq_matches_ids_within_each_view_only():
    from pvlff.inference.metrics import per_frame_panoptic_quality

    # one chair seen in two views, called 1 in the first and 2 in the second
    gs = np.full((2, 5), CHAIR)
    gi = np.ones((2, 5), int)
    pi = np.array([[1] * 5, [2] * 5])
    assert pq(gs, pi, gs, gi)["pq"] == 0.0  # PQ^scene: two segments for one chair
    assert per_frame_panoptic_quality(gs, pi, gs, gi, THINGS) == 100.0
    # a view with only void is left out of the mean; none left is None
    void_view = np.zeros((1, 5), int)
    both = per_frame_panoptic_quality(
        np.concatenate([gs[:1], void_view]), np.concatenate([pi[:1], void_view]),
        np.concatenate([gs[:1], void_view]), np.concatenate([gi[:1], void_view]), THINGS,
    )  # fmt: skip
    assert both == 100.0
    assert per_frame_panoptic_quality(void_view, void_view, void_view, void_view, THINGS) is None


def test_paper_protocol_miou_averages_each_class_over_the_views_that_hold_it():
    from pvlff.inference.paper_protocol import per_view_semantic_scores

    # view 0 holds classes 1 and 2; view 1 holds class 1 only, and predicts 2 where GT is 1
    gt = np.array([[1, 1, 2, 2], [1, 1, 1, 1]])
    pred = np.array([[1, 1, 2, 2], [1, 1, 2, 2]])
    out = per_view_semantic_scores(pred, gt, num_classes=3)
    # class 1: view 0 IoU 1, view 1 IoU 2/4 -> 0.75; class 2: view 0 only (its FPs in view 1,
    # whose GT lacks it, never count) -> 1. mIoU = 87.5; one confusion matrix would give
    # class 1 4/6, class 2 2/4 -> 58.3
    assert out["miou"] == pytest.approx(87.5)
    assert out["iou"][1] == pytest.approx(0.75) and out["iou"][2] == pytest.approx(1.0)
    assert out["macc"] == pytest.approx(87.5)  # class 1: (1 + 0.5) / 2, class 2: 1
    assert list(out["counts"]) == [0, 2, 1]
    assert semantic_scores(pred, gt, 3)["miou"] == pytest.approx(100 * (4 / 6 + 2 / 4) / 2)


def test_paper_protocol_miou_counts_a_pixel_predicted_void_as_a_miss():
    from pvlff.inference.paper_protocol import per_view_semantic_scores

    out = per_view_semantic_scores(np.array([[1, 0]]), np.array([[1, 1]]), num_classes=2)
    assert out["miou"] == pytest.approx(50.0) and out["macc"] == pytest.approx(50.0)


def test_paper_protocol_scenes_add_up_their_per_class_statistics():
    from pvlff.inference.paper_protocol import per_view_semantic_scores, semantic_totals

    a = per_view_semantic_scores(np.array([[1, 1]]), np.array([[1, 1]]), 3)  # class 1: 1 view, IoU 1
    b = per_view_semantic_scores(np.array([[2, 2], [1, 2]]), np.array([[1, 1], [1, 1]]), 3)  # class 1: 0, 0.5
    total = semantic_totals({k: a["sums"][k] + b["sums"][k] for k in ("iou", "acc")}, a["counts"] + b["counts"])
    assert total["iou"][1] == pytest.approx(0.5)  # (1 + 0 + 0.5) / 3 views, not the mean of the scenes' means


def test_paper_protocol_coverage_takes_the_largest_intersection_not_the_best_iou():
    from pvlff.inference.paper_protocol import largest_intersection_coverage

    # a chair of 4 px: prediction 7 covers 3 of them but spreads over 6 more (IoU 3/10),
    # prediction 8 is exactly 1 of its pixels (IoU 1/4): the largest intersection is 7
    gs = np.array([CHAIR] * 4 + [WALL] * 6)
    gi = np.array([1] * 4 + [0] * 6)
    pred = np.array([7, 7, 7, 8] + [7] * 6)
    out = largest_intersection_coverage(pred, gs, gi, THINGS)
    assert out["mcov"] == pytest.approx(30.0)
    # ties go to the smaller predicted id, and id 0 is an instance like any other
    tie = largest_intersection_coverage(np.array([3, 3, 0, 0]), np.full(4, CHAIR), np.ones(4, int), THINGS)
    assert tie["mcov"] == pytest.approx(50.0)  # id 0 (2 px of 4) wins the tie against 3


def test_paper_protocol_gt_instance_is_an_id_with_its_majority_class_and_all_its_pixels():
    from pvlff.inference.paper_protocol import largest_intersection_coverage

    # instance 1: 3 chair pixels and 1 wall pixel -> a chair of area 4, predicted exactly by 5;
    # instance 2: 3 wall pixels and 1 sofa pixel -> a wall, not a thing; id 0 is no instance
    gs = np.array([CHAIR, CHAIR, CHAIR, WALL, WALL, WALL, WALL, SOFA, SOFA])
    gi = np.array([1, 1, 1, 1, 2, 2, 2, 2, 0])
    pred = np.array([5, 5, 5, 5, 6, 6, 6, 6, 6])
    out = largest_intersection_coverage(pred, gs, gi, THINGS)
    assert out["instances"] == 1 and out["mcov"] == 100.0 and out["per_class"] == {CHAIR: 100.0}
    # the benchmark's rule has two thing instances, (chair, 1): 3 pixels, best IoU 3/4, and
    # (sofa, 2): 1 pixel, best IoU 1/5
    assert instance_coverage(pred, gs, gi, THINGS)["mcov"] == pytest.approx(100 * (0.75 + 0.2) / 2)
    # a tie of classes takes the smaller class id
    tied = largest_intersection_coverage(np.ones(2, int), np.array([SOFA, CHAIR]), np.ones(2, int), THINGS)
    assert tied["per_class"] == {CHAIR: 100.0}


def test_each_gt_instance_gets_its_best_prediction_with_precision_and_recall():
    # object 1: 10 pixels, prediction 5 holds 4 of them and nothing else, prediction 6 the other 6
    # and 6 pixels of object 2 (10 pixels) besides; prediction 7 the rest of object 2 and 2 of stuff
    gs = np.array([1] * 20 + [0] * 2)
    gi = np.array([1] * 10 + [2] * 10 + [0] * 2)
    pred = np.array([5] * 4 + [6] * 6 + [6] * 6 + [7] * 4 + [7] * 2)
    m = best_instance_matches(pred, gs, gi, [1])
    # object 1: prediction 5 IoU 4/10, prediction 6 IoU 6/16: 5, precision 1, recall 0.4
    # object 2: prediction 6 IoU 6/16, prediction 7 IoU 4/12: 6, precision 6/12, recall 0.6
    np.testing.assert_allclose(
        np.stack([m["iou"], m["precision"], m["recall"]], 1), [[0.4, 1.0, 0.4], [6 / 16, 0.5, 0.6]]
    )
    assert m["gt_class"].tolist() == [1, 1] and m["gt_area"].tolist() == [10, 10]
    # a GT instance under "no instance" (-1) alone has IoU, precision and recall 0
    none = best_instance_matches(np.array([-1, -1, 3]), np.array([1, 1, 1]), np.array([1, 1, 2]), [1])
    assert none["iou"].tolist() == [0.0, 1.0] and none["precision"].tolist() == [0.0, 1.0]
