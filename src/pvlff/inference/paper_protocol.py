"""The semantic and instance metrics by the rules of PVLFF's own evaluator (ethz-asl/pvlff
`autolabel/evaluation.py`, its panoptic path), for comparing with the paper's tables. PQ^scene has
one set of rules, the benchmark's (pvlff.inference.metrics).

The rules, where they differ from the benchmark's:
- mIoU / mAcc: each view is scored on its own, over the classes its GT holds (so a class's false
  positives in views without it never count); a class's score is the mean over the views that
  hold it, the metric the plain mean over classes.
- A GT instance is an instance id over all views (id 0 is none), its class the majority GT class
  of its pixels (ties: the smaller id), its area all its pixels; it is a thing instance when that
  class is a thing. Each takes the predicted id of largest intersection (ties: the smaller id) and
  scores the IoU with it (every predicted id an instance, 0 included, its area all its pixels).
- Scenes are totalled by summing the per-class statistics (`sums`, `counts`) across scenes.

Arrays are int [V, H, W] views; points [N] are one view.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from pvlff.inference.metrics import check_shapes


def _views(**arrays: np.ndarray) -> list[np.ndarray]:
    """The arrays of one shape as int64 [V, n] (points [N] are one view)."""
    views = len(next(iter(arrays.values()))) if np.ndim(next(iter(arrays.values()))) > 1 else 1
    return [a.reshape(views, -1) for a in check_shapes(**arrays)]


def per_view_semantic_scores(pred: np.ndarray, gt: np.ndarray, num_classes: int, void_class: int = 0) -> dict:
    """mIoU and mAcc as the per-view mean over the views holding each class (GT void removed; a
    pixel predicted void or as another class is a miss of its true class). Returns {"miou",
    "macc", "iou", "acc" ([K], NaN for classes in no view), "sums": {"iou", "acc"}, "counts"}, the
    per-class sums over views and the views holding each class, which scenes add up."""
    p, g = _views(pred=pred, gt=gt)
    iou_sum, acc_sum, views = np.zeros(num_classes), np.zeros(num_classes), np.zeros(num_classes, np.int64)
    for pv, gv in zip(p, g, strict=True):
        keep = gv != void_class
        cm = np.bincount(gv[keep] * num_classes + pv[keep], minlength=num_classes**2).reshape(num_classes, -1)
        tp, gt_count, pred_count = np.diag(cm), cm.sum(1), cm.sum(0)
        held = gt_count > 0
        iou_sum[held] += tp[held] / (gt_count + pred_count - tp)[held]
        acc_sum[held] += tp[held] / gt_count[held]
        views += held
    return semantic_totals({"iou": iou_sum, "acc": acc_sum}, views)


def semantic_totals(sums: dict, counts: np.ndarray) -> dict:
    """mIoU and mAcc (0-100) of per-class sums over views and view counts (one scene's, or several
    scenes' added up)."""
    held = counts > 0
    iou = np.where(held, sums["iou"] / np.maximum(counts, 1), np.nan)
    acc = np.where(held, sums["acc"] / np.maximum(counts, 1), np.nan)
    if not held.any():
        return {"miou": 0.0, "macc": 0.0, "iou": iou, "acc": acc, "sums": sums, "counts": counts}
    miou, macc = 100 * float(np.nanmean(iou)), 100 * float(np.nanmean(acc))
    return {"miou": miou, "macc": macc, "iou": iou, "acc": acc, "sums": sums, "counts": counts}


def largest_intersection_coverage(
    pred_instance: np.ndarray, gt_semantic: np.ndarray, gt_instance: np.ndarray, thing_classes: Iterable[int]
) -> dict:
    """mCov and mWCov by the paper's rules (module docstring). Returns {"mcov", "mwcov",
    "instances", "per_class": {class: mcov}}."""
    pi, gs, gi = (a.reshape(-1) for a in _views(pred=pred_instance, gt_semantic=gt_semantic, gt_instance=gt_instance))
    labelled = gi != 0
    gt_ids, gt_inv, gt_area = np.unique(gi[labelled], return_inverse=True, return_counts=True)
    if not len(gt_ids):
        return {"mcov": 0.0, "mwcov": 0.0, "instances": 0, "per_class": {}}
    num_classes = int(gs.max()) + 1
    votes = np.bincount(gt_inv * num_classes + gs[labelled], minlength=len(gt_ids) * num_classes)
    gt_class = votes.reshape(len(gt_ids), num_classes).argmax(1)  # argmax takes the smaller class on ties
    pred_ids, pred_inv, pred_area = np.unique(pi, return_inverse=True, return_counts=True)
    inter = np.zeros((len(gt_ids), len(pred_ids)), np.int64)
    np.add.at(inter, (gt_inv, pred_inv[labelled]), 1)
    chosen = inter.argmax(1)  # ids are sorted, so ties take the smaller id
    rows = np.arange(len(gt_ids))
    iou = inter[rows, chosen] / (gt_area + pred_area[chosen] - inter[rows, chosen])
    thing = np.isin(gt_class, np.asarray(list(thing_classes), dtype=np.int64))
    if not thing.any():
        return {"mcov": 0.0, "mwcov": 0.0, "instances": 0, "per_class": {}}
    best, area, cls = iou[thing], gt_area[thing], gt_class[thing]
    return {
        "mcov": 100 * float(best.mean()),
        "mwcov": 100 * float((best * area).sum() / area.sum()),
        "instances": int(thing.sum()),
        "per_class": {int(c): 100 * float(best[cls == c].mean()) for c in np.unique(cls)},
    }
