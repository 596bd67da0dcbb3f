"""How a trained field's instances miss the objects: for every GT thing instance at the scene's
labelled points, the cluster of best IoU (the finest level, the evaluation's clusters) and what
keeps it from the object: fragmented (the cluster lies within the object but holds less than
FRACTION of it: the object is cut into parts), merged (it holds the object but FRACTION or less of
it is the object: it reaches into a neighbour), both, or neither (a good cover).

Usage: .venv/bin/python benchmarks/instance_errors.py RUN [RUN ...] [--name NAME] (runs of
pvlff-train, e.g. outputs/suite/<tag>/room-s0/seed0). Prints a table, writes
benchmarks/results/<name>.json (instance_errors.json by default).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from results_file import write_result

from pvlff.config import config_dir
from pvlff.inference.clustering import clusters_file
from pvlff.inference.evaluation import clusters_of, render_views
from pvlff.inference.trained_run import load_field

FRACTION = 0.7  # of the object a cluster holds (recall) or of the cluster that is the object (precision)


def best_covers(segments: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """[G, 3] (IoU, precision, recall) of the best-IoU segment of each GT instance; segments and
    gt [N] ids, gt -1 where no thing instance."""
    sizes = dict(zip(*np.unique(segments, return_counts=True), strict=True))
    rows = []
    for g in np.unique(gt[gt >= 0]):
        inside = gt == g
        ids, inter = np.unique(segments[inside], return_counts=True)
        size = np.array([sizes[i] for i in ids])
        iou = inter / (inside.sum() + size - inter)
        b = int(iou.argmax())
        rows.append((iou[b], inter[b] / size[b], inter[b] / inside.sum()))
    return np.array(rows).reshape(-1, 3)


def run_errors(run: Path) -> dict:
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="eval", overrides=[f"run_dir={run}"])
    _, scene, module, caches = load_field(run, cfg.checkpoint)
    if scene.points is None:
        raise ValueError(f"{run}: its scene has no labelled points to score instances at")

    def features() -> np.ndarray:  # only where the run's clusters for these settings are not saved
        views = render_views(module, scene, scene.split[cfg.views], None, cfg.chunk)
        return np.concatenate([v["instance"].reshape(-1, v["instance"].shape[-1]) for v in views])

    clusters = clusters_of(cfg, clusters_file(caches["checkpoint"]), int(module.steps_trained), features)
    pts = scene.points
    queried = module.query_points(torch.from_numpy(pts.xyz).float(), cfg.chunk)
    segments = clusters.segments(clusters.assign(queried["instance"].numpy()), 0)
    known = pts.semantic >= 0
    thing = known & scene.classes.thing_mask[np.where(known, pts.semantic, 0)] & (pts.instance > 0)
    gt = np.where(thing, pts.semantic.astype(np.int64) * 65536 + pts.instance, -1)  # (class, id)
    iou, precision, recall = best_covers(segments, gt).T
    cut, spill = recall < FRACTION, precision <= FRACTION
    return {
        "run": str(run),
        "gt_things": len(iou),
        "best_iou": round(float(iou.mean()), 4),
        "precision": round(float(precision.mean()), 4),
        "recall": round(float(recall.mean()), 4),
        "fragmented": round(float((cut & ~spill).mean()), 4),
        "merged": round(float((spill & ~cut).mean()), 4),
        "both": round(float((cut & spill).mean()), 4),
        "covered": round(float((~cut & ~spill).mean()), 4),
    }


def main(runs: list[Path], name: str) -> dict:
    rows = [run_errors(r) for r in runs]
    keys = [k for k in rows[0] if k != "run"]
    print("| run | " + " | ".join(keys) + " |\n" + "|---" * (len(keys) + 1) + "|")
    for r in rows:
        print(f"| {r['run']} | " + " | ".join(str(r[k]) for k in keys) + " |")
    return write_result(name, {"fraction": FRACTION, "rows": rows})


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--name", default="instance_errors", help="the results file's name")
    args = parser.parse_args()
    main(args.runs, args.name)
