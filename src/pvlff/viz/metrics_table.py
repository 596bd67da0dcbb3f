"""Markdown tables of evaluation metrics."""

from __future__ import annotations

COLUMNS = (
    ("pq_scene", "PQ^scene"),
    ("pq_scene_filtered", "PQ^scene (filtered)"),
    ("pq_things", "PQ things"),
    ("pq_stuff", "PQ stuff"),
    ("pq_frame", "PQ per frame"),
    ("sq", "SQ"),
    ("rq", "RQ"),
    ("miou", "mIoU"),
    ("miou_denoised", "mIoU*"),
    ("macc", "mAcc"),
    ("macc_denoised", "mAcc*"),
    ("mcov", "mCov"),
    ("mwcov", "mWCov"),
)
ROWS = ((None, "3D field, rendered views"), ("points", "3D field, scene points"), ("baseline_2d", "2D teachers alone"))
CLASS_COLUMNS = (("pq", "PQ"), ("sq", "SQ"), ("rq", "RQ"), ("tp", "TP"), ("fp", "FP"), ("fn", "FN"), ("iou", "IoU"),
                 ("iou_denoised", "IoU*"), ("mcov", "mCov"))  # fmt: skip


def _cell(value) -> str:
    if value is None:
        return "–"
    return str(value) if isinstance(value, int) else f"{value:.1f}"


def metrics_table(metrics: dict) -> str:
    """One row per prediction in `metrics` (an eval stage's metrics.json), one column per score;
    * = denoised inside instances, – = not predicted by that configuration."""
    lines = ["| | " + " | ".join(title for _, title in COLUMNS) + " |", "|---" * (len(COLUMNS) + 1) + "|"]
    for key, title in ROWS:
        scores = metrics if key is None else metrics.get(key)
        if scores is not None:
            lines.append(f"| {title} | " + " | ".join(_cell(scores.get(k)) for k, _ in COLUMNS) + " |")
    return "\n".join(lines)


def per_class_table(scores: dict) -> str:
    """One row per class of one prediction's `per_class` scores (PQ^scene's per class terms, the
    raw and denoised IoU and, for things, mCov), and the thing segments predicted against the GT's."""
    lines = ["| class | " + " | ".join(t for _, t in CLASS_COLUMNS) + " |", "|---" * (len(CLASS_COLUMNS) + 1) + "|"]
    for name, values in scores.get("per_class", {}).items():
        lines.append(f"| {name} | " + " | ".join(_cell(values.get(k)) for k, _ in CLASS_COLUMNS) + " |")
    counts = scores.get("thing_instances")
    if counts:
        lines.append(f"\nThing instances: {counts['predicted']} predicted, {counts['gt']} in the ground truth.")
    return "\n".join(lines)


def reconstruction_line(scores: dict, views: str) -> str:
    """The rendered views' colour and depth error (pvlff.inference.reconstruction) in words:
    "20 test views: PSNR 28.41 dB, depth L1 0.022 m"."""
    depth = "no depth" if scores["depth_l1"] is None else f"depth L1 {scores['depth_l1']:.3f} m"
    return f"{scores['views']} {views} views: PSNR {scores['psnr']:.2f} dB, {depth}"
