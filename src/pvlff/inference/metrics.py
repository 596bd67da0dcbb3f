"""Scene-level panoptic and semantic metrics, as the peers (Panoptic Lifting, Contrastive Lift,
PVLFF) compute them over all test views of a scene at once.

Every function takes int arrays of one shape: [V, H, W] for views or [N] for points. Scores are
0-100. Class ids index `classes`-sized tables; `void_class` is the id of unlabelled pixels.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np


def _check_shapes(**arrays: np.ndarray) -> list[np.ndarray]:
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
    """PQ^scene: panoptic quality with segments that span every view of the scene.

    - Pixels whose GT class is `void_class` are no GT segment's; predicted pixels of class
      `void_class` are no predicted segment's.
    - Stuff classes are one segment per class (instance ids ignored); a thing segment is every
      pixel of one (class, instance id), over all views, so an id that changes between views
      splits the segment.
    - A predicted and a GT segment of the same class match when IoU > 0.5, where the union leaves
      out the prediction's pixels on GT void. An unmatched GT segment is a false negative; an
      unmatched prediction a false positive unless more than half of it lies on GT void.
    - Per class: PQ = sum IoU / (TP + FP/2 + FN/2), SQ = sum IoU / TP, RQ = TP / (TP + FP/2 + FN/2).
      `pq`, `sq`, `rq` are means over the classes with any TP, FP or FN (SQ over classes with TP;
      a class missing from GT whose predictions are all false positives counts with PQ 0).
    - `min_class_fraction` > 0 (0.005 in Panoptic Lifting) drops the classes that cover less than
      that fraction of the non-void pixels in the prediction or in the GT.

    Returns {"pq", "sq", "rq", "per_class": {class: {"pq", "sq", "rq", "tp", "fp", "fn"}}}.
    """
    ps, pi, gs, gi = _check_shapes(
        pred_semantic=pred_semantic, pred_instance=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance
    )
    things = np.asarray(sorted(thing_classes), dtype=np.int64)
    stride = int(max(pi.max(initial=0), gi.max(initial=0))) + 1
    gt_valid, pred_valid = gs != void_class, ps != void_class
    gt_seg = _segment_ids(gs, gi, things, stride)
    pred_seg = _segment_ids(ps, pi, things, stride)
    gt_ids, gt_area = np.unique(gt_seg[gt_valid], return_counts=True)
    pred_ids, pred_area = np.unique(pred_seg[pred_valid], return_counts=True)
    pred_on_void = np.zeros(len(pred_ids), np.int64)
    on_void = pred_valid & ~gt_valid
    ids, counts = np.unique(pred_seg[on_void], return_counts=True)
    pred_on_void[np.searchsorted(pred_ids, ids)] = counts
    both = gt_valid & pred_valid
    pairs, inter = np.unique(np.stack([gt_seg[both], pred_seg[both]]), axis=1, return_counts=True)
    g_idx, p_idx = np.searchsorted(gt_ids, pairs[0]), np.searchsorted(pred_ids, pairs[1])
    same_class = gt_ids[g_idx] // stride == pred_ids[p_idx] // stride
    union = gt_area[g_idx] + pred_area[p_idx] - pred_on_void[p_idx] - inter
    iou = inter / union
    match = same_class & (iou > 0.5)  # at most one partner each: IoU > 0.5 is unique
    gt_matched = np.zeros(len(gt_ids), bool)
    pred_matched = np.zeros(len(pred_ids), bool)
    gt_matched[g_idx[match]] = pred_matched[p_idx[match]] = True

    gt_class, pred_class = gt_ids // stride, pred_ids // stride
    valid_total = max(int(gt_valid.sum()), 1)
    classes = np.union1d(gt_class, pred_class)
    if min_class_fraction > 0:
        gt_share = np.array([gt_area[gt_class == c].sum() for c in classes]) / valid_total
        pred_share = np.array([pred_area[pred_class == c].sum() for c in classes]) / max(int(pred_valid.sum()), 1)
        classes = classes[(gt_share >= min_class_fraction) & (pred_share >= min_class_fraction)]
    per_class = {}
    for c in classes:
        in_c = gt_ids[g_idx[match]] // stride == c
        tp = int(in_c.sum())
        iou_sum = float(iou[match][in_c].sum())
        fn = int(((gt_class == c) & ~gt_matched).sum())
        fp = int(((pred_class == c) & ~pred_matched & (pred_on_void <= 0.5 * pred_area)).sum())
        if tp + fp + fn == 0:
            continue
        denom = tp + 0.5 * fp + 0.5 * fn
        per_class[int(c)] = {
            "pq": 100 * iou_sum / denom,
            "sq": 100 * iou_sum / tp if tp else 0.0,
            "rq": 100 * tp / denom,
            "tp": tp,
            "fp": fp,
            "fn": fn,
        }
    if not per_class:
        return {"pq": 0.0, "sq": 0.0, "rq": 0.0, "per_class": {}}
    with_tp = [v["sq"] for v in per_class.values() if v["tp"]]
    return {
        "pq": float(np.mean([v["pq"] for v in per_class.values()])),
        "sq": float(np.mean(with_tp)) if with_tp else 0.0,
        "rq": float(np.mean([v["rq"] for v in per_class.values()])),
        "per_class": per_class,
    }


def confusion_matrix(pred: np.ndarray, gt: np.ndarray, num_classes: int, void_class: int = 0) -> np.ndarray:
    """[num_classes, num_classes] pixel counts, rows GT and columns prediction, GT void removed."""
    p, g = _check_shapes(pred=pred, gt=gt)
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


def instance_coverage(
    pred_instance: np.ndarray,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    thing_classes: Iterable[int],
) -> dict:
    """mCov: the mean over GT thing instances (one per (class, id), over all views) of the best
    IoU with any predicted instance (class-agnostic; ids < 0 are no instance); mWCov weights each
    GT instance by its area.
    Returns {"mcov", "mwcov", "instances"}."""
    pi, gs, gi = _check_shapes(pred_instance=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance)
    things = np.isin(gs, np.asarray(list(thing_classes), dtype=np.int64))
    if not things.any():
        return {"mcov": 0.0, "mwcov": 0.0, "instances": 0}
    stride = int(gi.max()) + 1
    gt_seg = gs * stride + gi
    gt_ids, gt_inv, gt_area = np.unique(gt_seg[things], return_inverse=True, return_counts=True)
    pred_ids, pred_inv, pred_area = np.unique(pi, return_inverse=True, return_counts=True)
    pred_of_thing = pred_inv[things]
    pairs, inter = np.unique(np.stack([gt_inv, pred_of_thing]), axis=1, return_counts=True)
    iou = np.where(pred_ids[pairs[1]] >= 0, inter / (gt_area[pairs[0]] + pred_area[pairs[1]] - inter), 0.0)
    best = np.zeros(len(gt_ids))
    np.maximum.at(best, pairs[0], iou)
    return {
        "mcov": 100 * float(best.mean()),
        "mwcov": 100 * float((best * gt_area).sum() / gt_area.sum()),
        "instances": len(gt_ids),
    }
