"""Markdown tables of evaluation metrics."""

from __future__ import annotations

COLUMNS = (
    ("pq_scene", "PQ^scene"),
    ("pq_scene_filtered", "PQ^scene (filtered)"),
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


def _cell(value) -> str:
    return "–" if value is None else f"{value:.1f}"


def metrics_table(metrics: dict) -> str:
    """One row per prediction in `metrics` (an eval stage's metrics.json), one column per score;
    * = denoised inside instances, – = not predicted by that configuration."""
    lines = ["| | " + " | ".join(title for _, title in COLUMNS) + " |", "|---" * (len(COLUMNS) + 1) + "|"]
    for key, title in ROWS:
        scores = metrics if key is None else metrics.get(key)
        if scores is not None:
            lines.append(f"| {title} | " + " | ".join(_cell(scores.get(k)) for k, _ in COLUMNS) + " |")
    return "\n".join(lines)
