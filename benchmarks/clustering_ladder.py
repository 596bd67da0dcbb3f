"""The clustering rungs of the instance oracle ladder: one trained run's held-out views rendered
once, then clustered under each HDBSCAN setting in turn and scored under each way of fusing
classes with the instances (nothing retrained), to see what the clustering and the fusion alone
cost or gain.

Each rung and each fusion is a list of pvlff-eval overrides.
Columns: the clusters found, predicted and GT thing instances, mCov, mWCov, PQ^scene (things,
stuff), mIoU, mIoU* (denoised) and the seconds the clustering and scoring took.

Usage: .venv/bin/python benchmarks/clustering_ladder.py RUN_DIR [overrides for every rung ...]
    [--name NAME] [--rungs 0,1,...] [--fusions raw,denoised,...]
Clusters go to RUN_DIR/clustering_ladder/ (the run's own saved clusters are left alone); prints a
table and writes benchmarks/results/clustering_ladder_<NAME>.json.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from results_file import write_result

from pvlff.config import config_dir
from pvlff.inference.evaluation import render_views, segment_views, semantic_prompts
from pvlff.inference.scoring import score
from pvlff.inference.trained_run import load_field

TWENTY_K = [  # the clustering until issue 15
    "instances.sample=20000",
    "instances.selection=leaf",
    "instances.epsilon=0",
    "instances.min_samples=10",
    "instances.min_cluster_size=100",
]
PUBLISHED = ["instances.selection=eom", "instances.min_samples=100"]
EPSILONS = (0.01, 0.015, 0.02, 0.03)
QUANTILES = (0.1, 0.13, 0.2, 0.3, 0.4, 0.5)
RUNGS = {  # each spelt out, whatever conf/eval.yaml's defaults
    "leaf, min_samples 10, 20k pixels": TWENTY_K,
    "100k pixels": [*TWENTY_K, "instances.sample=100000"],
    "min_samples 100": [*TWENTY_K, "instances.min_samples=100"],
    "published (eom, min_samples 100, 20k)": [*TWENTY_K, *PUBLISHED],
    "published, 100k pixels": [*TWENTY_K, *PUBLISHED, "instances.sample=100000"],
    "min_cluster_size 30": [*TWENTY_K, "instances.min_cluster_size=30"],
    "200k pixels": [*TWENTY_K, "instances.sample=200000"],
    "eom, 100k pixels": [*TWENTY_K, "instances.sample=100000", "instances.selection=eom"],
    "100k pixels, level 1": [*TWENTY_K, "instances.sample=100000", "instance_level=1"],
    **{f"100k pixels, epsilon {e}": [*TWENTY_K, "instances.sample=100000", f"instances.epsilon={e}"] for e in EPSILONS},
    **{
        f"100k pixels, epsilon from the tree, quantile {q}": [
            *TWENTY_K,
            "instances.sample=100000",
            "instances.epsilon=tree",
            f"instances.epsilon_quantile={q}",
        ]
        for q in QUANTILES
    },
}
MARGINS = (0.05, 0.1, 0.2, 0.3)
MARGIN_QUANTILES = (0.25, 0.5, 0.75, 0.9)
PUBLISHED_VOTE = [
    "denoise.method=majority",
    "denoise.scope=all",
    "denoise.min_share=1",
    "denoise.stuff_margin=null",
    "denoise.stuff_margin_unit=cosine",
]
VOTE = ["panoptic_classes=denoised", *PUBLISHED_VOTE]
FUSIONS = {  # the classes fused with the instances for PQ, and how they are denoised
    "raw": ["panoptic_classes=raw", *PUBLISHED_VOTE],
    "denoised": VOTE,
    "denoised things": [*VOTE, "denoise.scope=things"],
    "similarity things": [*VOTE, "denoise.scope=things", "denoise.method=similarity"],
    **{f"denoised share {s}": [*VOTE, f"denoise.min_share={s}"] for s in (0.1, 0.2, 0.3, 0.4)},
    **{f"denoised stuff margin {m}": [*VOTE, f"denoise.stuff_margin={m}"] for m in MARGINS},
    **{
        f"denoised share 0.1 + stuff margin {m}": [*VOTE, "denoise.min_share=0.1", f"denoise.stuff_margin={m}"]
        for m in MARGINS
    },
    **{
        f"denoised share 0.1 + stuff margin quantile {q}": [
            *VOTE,
            "denoise.min_share=0.1",
            "denoise.stuff_margin_unit=quantile",
            f"denoise.stuff_margin={q}",
        ]
        for q in MARGIN_QUANTILES
    },
}
COLUMNS = ("mcov", "mwcov", "pq_scene", "pq_things", "pq_stuff", "miou", "miou_denoised")


def eval_config(run_dir: Path, overrides: list[str]):
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        return compose(config_name="eval", overrides=[f"run_dir={run_dir}", "output_dir=.", *overrides])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--name", default="default")
    parser.add_argument("--rungs", default=",".join(map(str, range(len(RUNGS)))), help="rung indices")
    parser.add_argument("--fusions", default=",".join(FUSIONS), help="fusion names")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    rungs = [list(RUNGS)[int(i)] for i in args.rungs.split(",")]
    fusions = args.fusions.split(",")
    unknown = set(fusions) - set(FUSIONS)
    if unknown:
        parser.error(f"unknown fusions {sorted(unknown)}; choose from {list(FUSIONS)}")
    base = eval_config(args.run_dir, args.overrides)
    train_cfg, scene, module, caches = load_field(args.run_dir, base.checkpoint)
    frames = scene.split[base.views]
    prompts = semantic_prompts(base, train_cfg, scene)
    views = render_views(module, scene, frames, prompts, base.chunk)
    gt = (scene.semantic[frames], scene.instance[frames])
    out = args.run_dir / "clustering_ladder"
    out.mkdir(exist_ok=True)
    rows = {}
    for rung in rungs:
        path = out / f"rung-{list(RUNGS).index(rung)}.clusters.npz"
        for j, fusion in enumerate(fusions):
            refit = "instances.refit=true" if j == 0 else "instances.refit=false"  # one fit a rung
            cfg = eval_config(args.run_dir, [*args.overrides, *RUNGS[rung], *FUSIONS[fusion], refit])
            start = time.perf_counter()
            pred, clusters, _ = segment_views(cfg, views, prompts, path, int(module.steps_trained), scene.classes)
            metrics = score(pred, *gt, scene.classes, min_class_fraction=cfg.min_class_fraction,
                            panoptic_classes=cfg.panoptic_classes, protocol=cfg.protocol)  # fmt: skip
            row = {k: metrics[k] for k in COLUMNS}
            row.update(
                clusters=len(clusters.centres),
                epsilon=round(clusters.epsilon, 5),
                things_predicted=metrics["thing_instances"]["predicted"],
                things_gt=metrics["thing_instances"]["gt"],
                seconds=round(time.perf_counter() - start, 1),
                overrides=[*RUNGS[rung], *FUSIONS[fusion]],
                per_class=metrics["per_class"],
            )
            rows[f"{rung}, {fusion}"] = row
    head = ["rung", "clusters", "things pred / GT", *COLUMNS, "s"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for rung, r in rows.items():
        cells = [rung, str(r["clusters"]), f"{r['things_predicted']} / {r['things_gt']}"]
        cells += [f"{r[k]:.1f}" for k in COLUMNS] + [f"{r['seconds']:.0f}"]
        print("| " + " | ".join(cells) + " |")
    write_result(f"clustering_ladder_{args.name}", {"run_dir": str(args.run_dir), "rungs": rows})


if __name__ == "__main__":
    main()
