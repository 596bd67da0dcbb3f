"""Every metric of one panoptic prediction against the ground truth (pvlff.inference.metrics has
the rules of each)."""

from __future__ import annotations

import numpy as np

from data_modules.classes import ClassSet
from pvlff.inference.metrics import (
    instance_coverage,
    per_frame_panoptic_quality,
    scene_panoptic_quality,
    semantic_scores,
)
from pvlff.inference.panoptic import PanopticPrediction, fuse
from pvlff.inference.paper_protocol import largest_intersection_coverage, per_view_semantic_scores

KEYS = (
    "pq_scene",
    "pq_scene_filtered",
    "pq_things",
    "pq_stuff",
    "pq_frame",
    "sq",
    "rq",
    "miou",
    "macc",
    "miou_denoised",
    "macc_denoised",
    "mcov",
    "mwcov",
)
# mIoU / mAcc and mCov / mWCov under each protocol (pvlff.inference.paper_protocol has the paper's)
PROTOCOLS = {
    "benchmark": (semantic_scores, instance_coverage),
    "pvlff": (per_view_semantic_scores, largest_intersection_coverage),
}


def thing_segments(semantic: np.ndarray, instance: np.ndarray, thing_mask: np.ndarray) -> int:
    """How many (thing class, instance id) segments a labelling [...] has over all its views."""
    is_thing = thing_mask[semantic]
    return len(np.unique(np.stack([semantic[is_thing], instance[is_thing]]), axis=1).T)


def score(
    pred: PanopticPrediction,
    gt_semantic: np.ndarray,
    gt_instance: np.ndarray,
    classes: ClassSet,
    *,
    min_class_fraction: float,
    panoptic_classes: str,
    protocol: str,
) -> dict:
    """The metric keys (0-100) of a prediction of the same shape as the GT [...]: PQ^scene of the
    raw or denoised classes (`panoptic_classes`) fused with the instances, without and with the
    `min_class_fraction` filter, over things and stuff apart too, and per-frame PQ (views [V, H, W]
    only); mIoU and mAcc raw and denoised; mCov and mWCov. PQ follows the benchmark's rules, the
    others `protocol`'s (benchmark or pvlff: the paper's evaluator). None where the prediction lacks
    what a key needs. Where the error is: `per_class` (by class name: PQ, SQ, RQ, TP, FP, FN, raw
    and denoised IoU, mCov of things) and `thing_instances` (predicted and GT thing segments, on
    pixels with a GT label). Under the pvlff protocol, `semantic_totals` holds the per-class
    sums and view counts of mIoU / mAcc (raw and denoised) that scenes are totalled by."""
    if panoptic_classes not in ("raw", "denoised"):
        raise ValueError(f"panoptic_classes must be raw or denoised, got {panoptic_classes!r}")
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {sorted(PROTOCOLS)}, got {protocol!r}")
    semantic_of, coverage_of = PROTOCOLS[protocol]
    n, void = len(classes), classes.void_id
    out = dict.fromkeys(KEYS)
    per_class: dict[int, dict] = {}
    totals = None  # the pvlff protocol's per-class sums, which scenes are totalled by
    if pred.semantic is not None:
        raw = semantic_of(pred.semantic, gt_semantic, n, void)
        out["miou"], out["macc"] = raw["miou"], raw["macc"]
        totals = {"miou": totals_of(raw)} if "sums" in raw else None
        for c in np.flatnonzero(~np.isnan(raw["iou"])):
            per_class.setdefault(int(c), {})["iou"] = 100 * float(raw["iou"][c])
    if pred.denoised is not None:
        den = semantic_of(pred.denoised, gt_semantic, n, void)
        out["miou_denoised"], out["macc_denoised"] = den["miou"], den["macc"]
        if totals is not None:
            totals["miou_denoised"] = totals_of(den)
        for c in np.flatnonzero(~np.isnan(den["iou"])):
            per_class.setdefault(int(c), {})["iou_denoised"] = 100 * float(den["iou"][c])
        chosen = pred.semantic if panoptic_classes == "raw" else pred.denoised
        args = (chosen, fuse(chosen, pred.segments, classes.thing_mask), gt_semantic, gt_instance, classes.thing_ids)
        pq = scene_panoptic_quality(*args, void)
        out.update(pq_scene=pq["pq"], sq=pq["sq"], rq=pq["rq"], pq_things=pq["pq_things"], pq_stuff=pq["pq_stuff"])
        for c, stats in pq["per_class"].items():
            per_class.setdefault(c, {}).update(stats)
        labelled = gt_semantic != void
        out["thing_instances"] = {
            "predicted": thing_segments(chosen[labelled], args[1][labelled], classes.thing_mask),
            "gt": thing_segments(gt_semantic[labelled], gt_instance[labelled], classes.thing_mask),
        }
        out["pq_scene_filtered"] = scene_panoptic_quality(*args, void, min_class_fraction=min_class_fraction)["pq"]
        if gt_semantic.ndim == 3:
            out["pq_frame"] = per_frame_panoptic_quality(*args, void)
    if pred.segments is not None:
        cov = coverage_of(pred.segments, gt_semantic, gt_instance, classes.thing_ids)
        out["mcov"], out["mwcov"] = cov["mcov"], cov["mwcov"]
        for c, mcov in cov["per_class"].items():
            per_class.setdefault(c, {})["mcov"] = mcov
    if totals is not None:
        out["semantic_totals"] = totals
    out["per_class"] = {classes.names[c]: per_class[c] for c in sorted(per_class)}
    return out


def totals_of(scores: dict) -> dict:
    """The per-class sums and view counts of a per-view semantic score, as JSON lists."""
    return {"iou": scores["sums"]["iou"].tolist(), "acc": scores["sums"]["acc"].tolist(),
            "counts": scores["counts"].tolist()}  # fmt: skip
