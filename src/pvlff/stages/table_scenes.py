"""The layout of the paper's Tables I and II for a grid swept over `data.scene`: one row per
method (the grid's configurations, the scene left out), for each scene PQ^scene, mIoU and mAcc
(means over seeds), then their mean over the scenes."""

from __future__ import annotations

import numpy as np

SCORES = (("PQ^scene", "pq_scene"), ("mIoU", "miou"), ("mAcc", "macc"))
SCENE = "data.scene="


def methods(jobs: list[dict]) -> tuple[list[str], dict[str, dict[str, list[dict]]]]:
    """The scenes in the order swept, and for each method (its overrides but the scene and those
    all jobs share) the finished jobs' metrics of each scene."""
    common = set.intersection(*(set(j["overrides"]) for j in jobs))
    scenes: list[str] = []
    grouped: dict[str, dict[str, list[dict]]] = {}
    for job in jobs:
        scenes += [] if job["scene"] in scenes else [job["scene"]]
        name = ",".join(o for o in job["overrides"] if o not in common and not o.startswith(SCENE)) or "defaults"
        per_scene = grouped.setdefault(name, {})
        per_scene.setdefault(job["scene"], []).extend([job["metrics"]] if job["metrics"] is not None else [])
    return scenes, grouped


def _mean(metrics: list[dict], key: str) -> float | None:
    values = [m.get(key) for m in metrics]
    return float(np.mean(values)) if values and all(v is not None for v in values) else None


def lines(jobs: list[dict]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-scene table (a scene without a finished job: '–'; the mean only
    over a method that has every scene)."""
    scenes, grouped = methods(jobs)
    head = ["Method"] + [f"{s} {title}" for s in scenes for title, _ in SCORES] + [f"mean {t}" for t, _ in SCORES]
    out = []
    for name, per_scene in grouped.items():
        means = {s: {k: _mean(per_scene.get(s, []), k) for _, k in SCORES} for s in scenes}
        cells = [name] + [_fmt(means[s][k]) for s in scenes for _, k in SCORES]
        for _, k in SCORES:
            column = [means[s][k] for s in scenes]
            cells.append(_fmt(float(np.mean(column)) if all(v is not None for v in column) else None))
        out.append(cells)
    return head, out


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.1f}"
