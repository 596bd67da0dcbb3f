"""PQ^scene by the benchmarks' rules: a hand-worked case per rule, and agreement with a literal,
loop-by-loop reading of those rules on random scenes with GT void and void predictions."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from pvlff.inference.metrics import scene_panoptic_quality

VOID, WALL, FLOOR, CHAIR, SOFA = 0, 1, 2, 4, 6
THINGS = (CHAIR, SOFA)


def pq(ps, pi, gs, gi, **kwargs):
    return scene_panoptic_quality(np.array(ps), np.array(pi), np.array(gs), np.array(gi), THINGS, **kwargs)


def test_a_prediction_half_on_gt_void_is_only_its_pixels_on_labelled_gt():
    # wall: 6 GT pixels, 4 predicted; a sofa on 2 wall pixels and on 4 void pixels. The void pixels
    # go first (rule 1), so the sofa is 2 pixels on the wall: a false positive, though most of
    # the predicted sofa lay on void.
    gs = [WALL] * 6 + [VOID] * 4
    ps = [WALL] * 4 + [SOFA] * 6
    out = pq(ps, [0] * 4 + [3] * 6, gs, [0] * 10)
    assert out["per_class"][WALL] == pytest.approx({"pq": 100 * 4 / 6, "sq": 100 * 4 / 6, "rq": 100.0,
                                                    "tp": 1, "fp": 0, "fn": 0})  # fmt: skip
    assert out["per_class"][SOFA] == {"pq": 0.0, "sq": 0.0, "rq": 0.0, "tp": 0, "fp": 1, "fn": 0}
    assert out["pq"] == pytest.approx(100 * 4 / 6 / 2)


def test_a_gt_segment_mostly_predicted_void_is_no_false_negative():
    # a chair of 4 pixels, 3 predicted void and 1 sofa; a wall matched exactly
    gs, gi = [WALL] * 4 + [CHAIR] * 4, [0] * 4 + [1] * 4
    ps, pi = [WALL] * 4 + [VOID] * 3 + [SOFA], [0] * 4 + [0] * 3 + [2]
    out = pq(ps, pi, gs, gi)
    assert out["per_class"][CHAIR] == {"pq": 0.0, "sq": 0.0, "rq": 0.0, "tp": 0, "fp": 0, "fn": 0}  # still counts
    assert out["per_class"][SOFA]["fp"] == 1
    assert out["pq"] == pytest.approx(100 / 3) and out["sq"] == pytest.approx(100 / 3)
    # half predicted void is not "more than half": then it is a false negative
    half = pq([WALL] * 4 + [VOID] * 2 + [SOFA] * 2, pi, gs, gi)
    assert half["per_class"][CHAIR]["fn"] == 1


def test_predicted_void_leaves_the_union_of_the_segment_it_lies_on():
    # a chair of 4 pixels: 3 predicted chair, 1 void. The void pixel is out of the union: IoU 1.
    out = pq([CHAIR] * 3 + [VOID], [1] * 4, [CHAIR] * 4, [1] * 4)
    assert out["per_class"][CHAIR] == {"pq": 100.0, "sq": 100.0, "rq": 100.0, "tp": 1, "fp": 0, "fn": 0}


def test_a_class_under_the_share_on_one_side_only_is_dropped_and_becomes_void():
    # GT: wall 996 pixels, chair 4 (0.4%); prediction: wall 990, chair 10 (1%)
    gs, gi = [WALL] * 996 + [CHAIR] * 4, [0] * 996 + [1] * 4
    ps, pi = [WALL] * 990 + [CHAIR] * 10, [0] * 990 + [1] * 10
    kept = pq(ps, pi, gs, gi)
    assert set(kept["per_class"]) == {WALL, CHAIR}
    assert kept["per_class"][CHAIR]["fp"] == kept["per_class"][CHAIR]["fn"] == 1  # IoU 4 / 10
    assert kept["pq"] == pytest.approx((100 * 990 / 996 + 0) / 2)
    # filtered: the chair is dropped (its GT share), its predicted pixels take the void colour and
    # leave the wall's union: IoU 990 / (990 + 996 - 6 - 990) = 1
    filtered = pq(ps, pi, gs, gi, min_class_fraction=0.005)
    assert set(filtered["per_class"]) == {WALL} and filtered["pq"] == pytest.approx(100.0)
    # the same share in the prediction alone drops a class too
    rare = pq([WALL] * 996 + [SOFA] * 4, [0] * 996 + [2] * 4, [WALL] * 1000, [0] * 1000, min_class_fraction=0.005)
    assert set(rare["per_class"]) == {WALL}


def test_things_and_stuff_are_also_averaged_apart():
    gs, gi = [WALL] * 4 + [CHAIR] * 4, [0] * 4 + [1] * 4
    out = pq([WALL] * 4 + [SOFA] * 4, [0] * 4 + [1] * 4, gs, gi)
    assert out["pq_stuff"] == 100.0 and out["pq_things"] == 0.0 and out["pq"] == pytest.approx(100 / 3)


def literal_pq(ps, pi, gs, gi, things, void, fraction):
    """The benchmark's rules read one by one over (class, instance) colours, with dictionaries and
    loops: the reference the vectorised function must equal."""
    keep = gs != void
    ps, pi, gs, gi = ps[keep], pi[keep], gs[keep], gi[keep]
    classes = (set(ps.tolist()) | set(gs.tolist())) - {void}
    if fraction > 0:
        for side in (ps, gs):
            counts = Counter(side.tolist())
            classes -= {c for c, n in counts.items() if n / len(side) < fraction}
    void_colour = (max(classes | {0}) + 1, 0)

    def colour(c, i):
        if c not in classes:
            return void_colour
        return (c, i if c in things else 0)

    pred = [colour(c, i) for c, i in zip(ps.tolist(), pi.tolist(), strict=True)]
    gt = [colour(c, i) for c, i in zip(gs.tolist(), gi.tolist(), strict=True)]
    pred_area, gt_area, inter = Counter(pred), Counter(gt), Counter(zip(pred, gt, strict=True))
    stats = {c: {"iou": 0.0, "tp": 0, "fp": 0, "fn": 0} for c in classes}
    pred_hit, gt_hit = set(), set()
    for (p, g), n in inter.items():
        if g == void_colour or p[0] != g[0]:
            continue
        union = pred_area[p] - inter[(p, void_colour)] + gt_area[g] - inter[(void_colour, g)] - n
        if n / union > 0.5:
            pred_hit.add(p)
            gt_hit.add(g)
            stats[g[0]]["iou"] += n / union
            stats[g[0]]["tp"] += 1
    for g in set(gt_area) - gt_hit - {void_colour}:
        if inter[(void_colour, g)] / gt_area[g] <= 0.5:
            stats[g[0]]["fn"] += 1
    for p in set(pred_area) - pred_hit - {void_colour}:
        if inter[(p, void_colour)] / pred_area[p] <= 0.5:
            stats[p[0]]["fp"] += 1
    pqs = []
    for s in stats.values():
        denom = s["tp"] + 0.5 * s["fp"] + 0.5 * s["fn"]
        pqs.append(100 * s["iou"] / denom if denom else 0.0)
    return float(np.mean(pqs)) if pqs else 0.0


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("fraction", [0.0, 0.005, 0.05])
def test_equals_the_rules_read_literally_on_random_scenes(seed, fraction):
    rng = np.random.default_rng(seed)
    shape = (3, 10, 14)
    gs = rng.choice([VOID, WALL, FLOOR, CHAIR, SOFA], shape, p=[0.15, 0.3, 0.2, 0.2, 0.15])
    gi = np.where(np.isin(gs, THINGS), rng.integers(1, 4, shape), 0)
    ps, pi = gs.copy(), gi.copy()
    block = (slice(None), slice(0, rng.integers(3, 8)), slice(0, rng.integers(4, 12)))
    ps[block] = rng.choice([VOID, WALL, FLOOR, CHAIR, SOFA, 5], ps[block].shape)  # 5: a rare extra class
    pi[block] = rng.integers(0, 4, pi[block].shape)
    pi[:, 7:] = np.where(np.isin(ps[:, 7:], THINGS), 1, pi[:, 7:])  # merged instances
    ours = scene_panoptic_quality(ps, pi, gs, gi, THINGS, VOID, min_class_fraction=fraction)
    assert ours["pq"] == pytest.approx(literal_pq(ps.ravel(), pi.ravel(), gs.ravel(), gi.ravel(), set(THINGS), VOID,
                                                  fraction), abs=1e-9)  # fmt: skip
