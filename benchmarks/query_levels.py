"""Query-dependent instance granularity, measured: for every thing class in a run's held-out
views, the hierarchy level pvlff-query picks for the class name (at the scene's points), and the
class's PQ on the rendered held-out views (as pvlff-eval scores it) with the instances taken at
that level, against level 0 (the leaves, the fixed level pvlff-eval uses).

Usage: .venv/bin/python benchmarks/query_levels.py RUN_DIR [--name NAME] [pvlff-query overrides ...]
(instances.* overrides apply to the clusters of both). Clusters go to RUN_DIR/query_levels/;
prints a table and writes benchmarks/results/query_levels_<NAME>.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from results_file import write_result

from pvlff.config import config_dir
from pvlff.inference.evaluation import labels, render_views, segment_views, semantic_prompts
from pvlff.inference.phrase_query import by_level, embed, scene_points, text_teacher
from pvlff.inference.relevancy import best_level, match_levels, relevancy, relevancy_scale
from pvlff.inference.scoring import score
from pvlff.inference.trained_run import load_field


def class_pqs(cfg, prompts, similarity, segments, gt, classes) -> dict[str, float]:
    """PQ of every class (by name) of the prediction with the instances `segments`."""
    pred = labels(cfg, prompts, similarity, segments, classes)
    fusion = {
        "min_class_fraction": cfg.min_class_fraction,
        "panoptic_classes": cfg.panoptic_classes,
        "protocol": cfg.protocol,
    }
    per_class = score(pred, *gt, classes, **fusion)["per_class"]
    return {name: c["pq"] for name, c in per_class.items() if "pq" in c}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--name", default="run")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_intermixed_args()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        shared = [f"run_dir={args.run_dir}", "output_dir=unused"]
        qcfg = compose(config_name="query", overrides=[*shared, "phrases=[unused]", *args.overrides])
        instances = [o for o in args.overrides if o.startswith("instances.")]  # the clusters of both
        ecfg = compose(config_name="eval", overrides=[*shared, *instances])
    train_cfg, scene, module, _ = load_field(args.run_dir, ecfg.checkpoint)
    frames = scene.split[ecfg.views]
    prompts = semantic_prompts(ecfg, train_cfg, scene)
    views = render_views(module, scene, frames, prompts, ecfg.chunk)
    path = Path(args.run_dir) / "query_levels" / f"{args.name}.clusters.npz"  # the run's own are left alone
    path.parent.mkdir(exist_ok=True)
    _, clusters, leaf = segment_views(ecfg, views, prompts, path, int(module.steps_trained), scene.classes)
    similarity = np.stack([v["similarity"] for v in views])
    gt = (scene.semantic[frames], scene.instance[frames])

    xyz, _ = scene_points(scene, qcfg.points_voxel_m)
    with torch.no_grad():
        at_points = {k: v.numpy() for k, v in module.query_points(torch.from_numpy(xyz).float(), qcfg.chunk).items()}
    point_levels = by_level(clusters, clusters.assign(at_points["instance"]))
    present = set(np.unique(gt[0]).tolist())
    things = [scene.classes.names[c] for c in scene.classes.thing_ids if c in present]
    emb = embed(text_teacher(train_cfg, args.run_dir), things + list(qcfg.relevancy.negatives))
    pq_at: dict[int, dict] = {}  # level -> class -> PQ, scored once a level
    rows = {}
    negatives = emb[len(things) :]
    scale = relevancy_scale(qcfg.relevancy.scale, at_points["semantic"], negatives)
    for name, q in zip(things, emb[: len(things)], strict=True):
        rel = relevancy(at_points["semantic"], q, negatives, qcfg.relevancy.temperature, scale)
        chosen = best_level(match_levels(point_levels, rel >= qcfg.relevancy.threshold, qcfg.match.min_share))
        for level in {0, chosen.level}:
            if level not in pq_at:
                segments = clusters.segments(leaf, level)
                pq_at[level] = class_pqs(ecfg, prompts, similarity, segments, gt, scene.classes)
        gt_instances = len(np.unique(gt[1][gt[0] == scene.classes.id_of(name)]))
        rows[name] = {
            "level": chosen.level,
            "instances": len(chosen.segments),
            "gt_instances": gt_instances,
            "iou_at_points": round(chosen.iou, 4),
            "pq_level_0": pq_at[0].get(name),
            "pq_chosen": pq_at[chosen.level].get(name),
        }
    head = ["class", "level", "instances (GT)", "IoU at points", "PQ level 0", "PQ chosen level"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for name, r in rows.items():
        cells = [name, str(r["level"]), f"{r['instances']} ({r['gt_instances']})", f"{r['iou_at_points']:.2f}"]
        cells += [f"{r['pq_level_0']:.1f}", f"{r['pq_chosen']:.1f}"]
        print("| " + " | ".join(cells) + " |")
    mean0 = float(np.mean([r["pq_level_0"] for r in rows.values()]))
    mean_chosen = float(np.mean([r["pq_chosen"] for r in rows.values()]))
    print(f"| mean | | | | {mean0:.1f} | {mean_chosen:.1f} |")
    write_result(
        f"query_levels_{args.name}",
        {"run_dir": str(args.run_dir), "classes": rows, "mean_pq_level_0": mean0, "mean_pq_chosen": mean_chosen},
    )


if __name__ == "__main__":
    main()
