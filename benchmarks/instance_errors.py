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
from pvlff.inference.metrics import best_instance_matches
from pvlff.inference.trained_run import load_field

FRACTION = 0.7  # of the object a cluster holds (recall) or of the cluster that is the object (precision)


def kinds(precision: np.ndarray, recall: np.ndarray) -> dict[str, np.ndarray]:
    """[G] bool of each kind for the best clusters' precision and recall [G] (one kind each)."""
    cut, spill = recall < FRACTION, precision <= FRACTION
    return {"fragmented": cut & ~spill, "merged": spill & ~cut, "both": cut & spill, "covered": ~cut & ~spill}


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
    things = np.flatnonzero(scene.classes.thing_mask)
    m = best_instance_matches(segments, pts.semantic, pts.instance, things)
    return {
        "run": str(run),
        "gt_things": len(m["iou"]),
        "best_iou": round(float(m["iou"].mean()), 4),
        "precision": round(float(m["precision"].mean()), 4),
        "recall": round(float(m["recall"].mean()), 4),
        **{k: round(float(v.mean()), 4) for k, v in kinds(m["precision"], m["recall"]).items()},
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
