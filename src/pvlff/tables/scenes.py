"""The layout of the paper's Tables I and II for a grid swept over `data.scene`: one row per
method (the grid's configurations, the scene left out), for each scene PQ^scene, mIoU and mAcc
(means over seeds), then their mean over the scenes."""

from __future__ import annotations

import numpy as np

SCORES = (("PQ^scene", "pq_scene"), ("mIoU", "miou"), ("mAcc", "macc"))
SCENE = "data.scene="  # the override left out of a method's name


def per_scene(methods: list[dict]) -> tuple[list[str], list[dict[str, list[dict]]]]:
    """The scenes in the order swept, and for each method (a row of the grid with the scene left
    out) the finished jobs' metrics of each scene."""
    scenes = list(dict.fromkeys(j["scene"] for m in methods for j in m["jobs"]))
    grouped = []
    for method in methods:
        metrics: dict[str, list[dict]] = {}
        for job in method["jobs"]:
            metrics.setdefault(job["scene"], []).extend([job["metrics"]] if job["metrics"] is not None else [])
        grouped.append(metrics)
    return scenes, grouped


def _mean(metrics: list[dict], key: str) -> float | None:
    values = [m.get(key) for m in metrics]
    return float(np.mean(values)) if values and all(v is not None for v in values) else None


def lines(methods: list[dict]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the per-scene table of the grid's rows with the scene left out (a scene
    without a finished job: '–'; the mean only over a method that has every scene)."""
    scenes, grouped = per_scene(methods)
    head = ["Method"] + [f"{s} {title}" for s in scenes for title, _ in SCORES] + [f"mean {t}" for t, _ in SCORES]
    out = []
    for method, metrics in zip(methods, grouped, strict=True):
        means = {s: {k: _mean(metrics.get(s, []), k) for _, k in SCORES} for s in scenes}
        cells = [method["name"]] + [_fmt(means[s][k]) for s in scenes for _, k in SCORES]
        for _, k in SCORES:
            column = [means[s][k] for s in scenes]
            cells.append(_fmt(float(np.mean(column)) if all(v is not None for v in column) else None))
        out.append(cells)
    return head, out


def _fmt(value: float | None) -> str:
    return "–" if value is None else f"{value:.1f}"
