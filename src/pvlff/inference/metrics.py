"""Scene-level panoptic and semantic metrics, as the panoptic benchmarks' code (Panoptic Lifting,
Contrastive Lift) computes them over all test views of a scene at once.

Every function takes int arrays of one shape: [V, H, W] for views or [N] for points. Scores are
0-100. Class ids index `classes`-sized tables; `void_class` is the id of unlabelled pixels.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def check_shapes(**arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays flattened to int64 [n], refused where their shapes differ (the names say which)."""
    shapes = {name: np.shape(a) for name, a in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"prediction and ground truth differ in shape: {shapes}")
    return [np.asarray(a).reshape(-1).astype(np.int64) for a in arrays.values()]


def _segment_ids(semantic: np.ndarray, instance: np.ndarray, things: np.ndarray, stride: int) -> np.ndarray:
    """One id per segment: class * stride + instance for things, class * stride for stuff."""
    return semantic * stride + np.where(np.isin(semantic, things), instance, 0)


def scene_panoptic_quality(
    pred_semantic: np.ndarray,
    pred_instance: np.ndarray,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    thing_classes: Iterable[int],
    void_class: int = 0,
    min_class_fraction: float = 0.0,
) -> dict:
    """PQ^scene by the rules of the panoptic benchmarks' own code (Panoptic Lifting's
    `util/panoptic_quality.py` as `calculate_panoptic_quality_folders` drives it; Contrastive Lift
    ships the same), in the order they apply:

    1. Pixels whose GT class is `void_class` are removed from prediction and GT.
    2. Segments span every view: a thing segment is every pixel of one (class, instance id), so an
       id that changes between views splits it; stuff instance ids are zeroed (one segment per
       class). The evaluated classes are every class but void seen on either side; pixels of any
       other class (a predicted void, a prompt of no evaluated class) take a void colour.
    3. With `min_class_fraction` > 0 (0.005 in the benchmarks), a class that covers less than that
       share of the remaining pixels (void colour included) in the prediction or in the GT is
       dropped too, and its pixels take the void colour.
    4. A predicted and a GT segment of the same class match when IoU > 0.5, with
       union = |pred| - |pred on void-colour GT| + |gt| - |void-colour pred on gt| - intersection.
    5. An unmatched GT segment is a false negative unless more than half of it is predicted as the
       void colour; an unmatched prediction a false positive unless more than half of it lies on
       void-colour GT.
    6. Per class PQ = sum IoU / (TP + FP/2 + FN/2), SQ = sum IoU / TP, RQ = TP / (TP + FP/2 + FN/2)
       (0 where a denominator is 0); `pq`, `sq`, `rq` are means over every evaluated class, things
       and stuff together (`pq_things`, `pq_stuff` over each kind; None where a kind has none).

    PVLFF's own evaluator differs in rules 1 and 5: it keeps the pixels on GT void (its union
    leaves out predictions there instead) and never exempts a GT segment predicted as void.

    Returns {"pq", "sq", "rq", "pq_things", "pq_stuff", "per_class": {class: {"pq", "sq", "rq",
    "tp", "fp", "fn"}}}, scores 0-100.
    """
    ps, pi, gs, gi = check_shapes(
        pred_semantic=pred_semantic, pred_instance=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance
    )
    keep = gs != void_class  # rule 1
    ps, pi, gs, gi = ps[keep], pi[keep], gs[keep], gi[keep]
    classes = np.setdiff1d(np.union1d(ps, gs), [void_class])  # rule 2: absent from both sides is dropped
    if min_class_fraction > 0 and len(gs):  # rule 3
        rare = [
            c for c in classes for side in (ps, gs) if 0 < np.count_nonzero(side == c) < min_class_fraction * len(side)
        ]
        classes = np.setdiff1d(classes, rare)
    things = np.intersect1d(classes, np.asarray(list(thing_classes), dtype=np.int64))
    empty = {"pq": 0.0, "sq": 0.0, "rq": 0.0, "pq_things": None, "pq_stuff": None, "per_class": {}}
    if len(classes) == 0:
        return empty
    stride = int(max(pi.max(initial=0), gi.max(initial=0))) + 1
    # segment ids: class * stride + instance (things) or class * stride (stuff); -1 the void colour
    pred_seg = np.where(np.isin(ps, classes), _segment_ids(ps, pi, things, stride), -1)
    gt_seg = np.where(np.isin(gs, classes), _segment_ids(gs, gi, things, stride), -1)
    pairs, inter = np.unique(np.stack([pred_seg, gt_seg]), axis=1, return_counts=True)
    pred_ids, pred_area = np.unique(pred_seg[pred_seg >= 0], return_counts=True)
    gt_ids, gt_area = np.unique(gt_seg[gt_seg >= 0], return_counts=True)
    pred_on_void = np.zeros(len(pred_ids), np.int64)  # |pred on void-colour GT|
    rows = (pairs[1] < 0) & (pairs[0] >= 0)
    pred_on_void[np.searchsorted(pred_ids, pairs[0][rows])] = inter[rows]
    void_on_gt = np.zeros(len(gt_ids), np.int64)  # |void-colour pred on gt|
    rows = (pairs[0] < 0) & (pairs[1] >= 0)
    void_on_gt[np.searchsorted(gt_ids, pairs[1][rows])] = inter[rows]

    both = (pairs[0] >= 0) & (pairs[1] >= 0) & (pairs[0] // stride == pairs[1] // stride)  # rule 4
    p_idx, g_idx, inter = (
        np.searchsorted(pred_ids, pairs[0][both]),
        np.searchsorted(gt_ids, pairs[1][both]),
        inter[both],
    )
    union = pred_area[p_idx] - pred_on_void[p_idx] + gt_area[g_idx] - void_on_gt[g_idx] - inter
    iou = inter / union
    match = iou > 0.5
    pred_matched = np.zeros(len(pred_ids), bool)
    gt_matched = np.zeros(len(gt_ids), bool)
    pred_matched[p_idx[match]] = gt_matched[g_idx[match]] = True
    fn = ~gt_matched & (void_on_gt <= 0.5 * gt_area)  # rule 5
    fp = ~pred_matched & (pred_on_void <= 0.5 * pred_area)

    per_class = {}
    matched_class = pred_ids[p_idx[match]] // stride
    for c in classes:  # rule 6
        tp = int(np.count_nonzero(matched_class == c))
        iou_sum = float(iou[match][matched_class == c].sum())
        n_fp = int(np.count_nonzero(fp & (pred_ids // stride == c)))
        n_fn = int(np.count_nonzero(fn & (gt_ids // stride == c)))
        denom = tp + 0.5 * n_fp + 0.5 * n_fn
        per_class[int(c)] = {
            "pq": 100 * iou_sum / denom if denom else 0.0,
            "sq": 100 * iou_sum / tp if tp else 0.0,
            "rq": 100 * tp / denom if denom else 0.0,
            "tp": tp,
            "fp": n_fp,
            "fn": n_fn,
        }

    def mean(key: str, kind: np.ndarray) -> float | None:
        return float(np.mean([per_class[int(c)][key] for c in kind])) if len(kind) else None

    stuff = np.setdiff1d(classes, things)
    return {
        "pq": mean("pq", classes),
        "sq": mean("sq", classes),
        "rq": mean("rq", classes),
        "pq_things": mean("pq", things),
        "pq_stuff": mean("pq", stuff),
        "per_class": per_class,
    }


def per_frame_panoptic_quality(
    pred_semantic: np.ndarray,
    pred_instance: np.ndarray,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    thing_classes: Iterable[int],
    void_class: int = 0,
) -> float | None:
    """The mean over views [V, H, W] of each view's PQ on its own (its ids matched within that view
    only, so an id that changes between views costs nothing): the fair score of a 2D teacher,
    beside PQ^scene. Views without an evaluated class are left out; None when none is left."""
    check_shapes(
        pred_semantic=pred_semantic, pred_instance=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance
    )
    scores = [
        scene_panoptic_quality(*view, thing_classes, void_class)
        for view in zip(pred_semantic, pred_instance, gt_semantic, gt_instance, strict=True)
    ]
    kept = [s["pq"] for s in scores if s["per_class"]]
    return float(np.mean(kept)) if kept else None


def confusion_matrix(pred: np.ndarray, gt: np.ndarray, num_classes: int, void_class: int = 0) -> np.ndarray:
    """[num_classes, num_classes] pixel counts, rows GT and columns prediction, GT void removed."""
    p, g = check_shapes(pred=pred, gt=gt)
    keep = g != void_class
    return np.bincount(g[keep] * num_classes + p[keep], minlength=num_classes**2).reshape(num_classes, num_classes)


def semantic_scores(pred: np.ndarray, gt: np.ndarray, num_classes: int, void_class: int = 0) -> dict:
    """mIoU and mAcc from one confusion matrix over all of a scene's test views (GT void removed):
    IoU_c = TP / (TP + FP + FN) and Acc_c = TP / (TP + FN) (recall), averaged over the classes
    present in GT (a class only predicted lowers other classes' IoU through its FPs and is
    otherwise left out, as nanmean over GT classes does). Returns {"miou", "macc", "iou", "acc"}."""
    cm = confusion_matrix(pred, gt, num_classes, void_class).astype(np.float64)
    tp = np.diag(cm)
    gt_count, pred_count = cm.sum(1), cm.sum(0)
    present = gt_count > 0
    present[void_class] = False
    iou = np.where(present, tp / np.maximum(gt_count + pred_count - tp, 1), np.nan)
    acc = np.where(present, tp / np.maximum(gt_count, 1), np.nan)
    if not present.any():
        return {"miou": 0.0, "macc": 0.0, "iou": iou, "acc": acc}
    return {"miou": 100 * float(np.nanmean(iou)), "macc": 100 * float(np.nanmean(acc)), "iou": iou, "acc": acc}


def best_instance_matches(
    pred_instance: np.ndarray,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    thing_classes: Iterable[int],
) -> dict:
    """Each GT thing instance (one per (class, id), over all views; id 0 is none, never an
    instance) and the predicted instance of best IoU with it (class-agnostic; ids < 0 are no
    instance, IoU 0). Returns arrays over the GT instances [G]: "gt_class", "gt_area", "iou",
    "precision" (the share of the best prediction that lies on the instance) and "recall" (the
    share of the instance it holds); empty where the GT has no thing instance."""
    pi, gs, gi = check_shapes(pred_instance=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance)
    things = np.isin(gs, np.asarray(list(thing_classes), dtype=np.int64)) & (gi != 0)
    if not things.any():
        return {k: np.zeros(0) for k in ("gt_class", "gt_area", "iou", "precision", "recall")}
    stride = int(gi.max()) + 1
    gt_seg = gs * stride + gi
    gt_ids, gt_inv, gt_area = np.unique(gt_seg[things], return_inverse=True, return_counts=True)
    pred_ids, pred_inv, pred_area = np.unique(pi, return_inverse=True, return_counts=True)
    pairs, inter = np.unique(np.stack([gt_inv, pred_inv[things]]), axis=1, return_counts=True)
    inter = np.where(pred_ids[pairs[1]] >= 0, inter, 0)
    iou = inter / (gt_area[pairs[0]] + pred_area[pairs[1]] - inter)
    order = np.lexsort((iou, pairs[0]))  # by GT instance, then IoU: each instance's best is its last
    best = order[np.r_[np.flatnonzero(np.diff(pairs[0][order])), len(order) - 1]]  # [G], every GT has a pair
    return {
        "gt_class": gt_ids // stride,
        "gt_area": gt_area,
        "iou": iou[best],
        "precision": inter[best] / pred_area[pairs[1][best]],
        "recall": inter[best] / gt_area,
    }


def instance_coverage(
    pred_instance: np.ndarray,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    thing_classes: Iterable[int],
) -> dict:
    """mCov: the mean over GT thing instances of the best IoU with any predicted instance
    (`best_instance_matches`); mWCov weights each GT instance by its area; `per_class` is mCov over
    each thing class's GT instances. Returns {"mcov", "mwcov", "instances", "per_class": {class: mcov}}."""
    m = best_instance_matches(pred_instance, gt_semantic, gt_instance, thing_classes)
    best, gt_area, gt_class = m["iou"], m["gt_area"], m["gt_class"]
    if not len(best):
        return {"mcov": 0.0, "mwcov": 0.0, "instances": 0, "per_class": {}}
    return {
        "mcov": 100 * float(best.mean()),
        "mwcov": 100 * float((best * gt_area).sum() / gt_area.sum()),
        "instances": len(best),
        "per_class": {int(c): 100 * float(best[gt_class == c].mean()) for c in np.unique(gt_class)},
    }
