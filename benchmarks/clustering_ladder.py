"""The clustering rungs of the instance oracle ladder: one trained run evaluated with each
HDBSCAN setting in turn (nothing retrained), to see what the clustering alone costs or gains.

Each rung is a list of pvlff-eval overrides; the first is the default evaluation. Columns: the
clusters found, predicted and GT thing instances, mCov, mWCov, PQ^scene (things, stuff), mIoU,
mIoU* (denoised) and the seconds of the evaluation.

Usage: .venv/bin/python benchmarks/clustering_ladder.py RUN_DIR [--name NAME] [overrides for every rung ...]
Evaluations go to RUN_DIR/clustering_ladder/<rung>/; prints a table and writes
benchmarks/results/clustering_ladder_<NAME>.json.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hydra import compose, initialize_config_dir
from results_file import write_result

from pvlff.config import config_dir
from pvlff.stages.evaluate import evaluate

RUNGS = {
    "default (leaf, min_samples 10, 20k)": [],
    "100k pixels": ["instances.sample=100000"],
    "min_samples 100": ["instances.min_samples=100"],
    "published (eom, min_samples 100, 20k)": ["instances.selection=eom", "instances.min_samples=100"],
    "published, 100k pixels": ["instances.selection=eom", "instances.min_samples=100", "instances.sample=100000"],
    "min_cluster_size 30": ["instances.min_cluster_size=30"],
}
COLUMNS = ("mcov", "mwcov", "pq_scene", "pq_things", "pq_stuff", "miou", "miou_denoised")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--name", default="default")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    rows = {}
    for rung, overrides in RUNGS.items():
        out = args.run_dir / "clustering_ladder" / rung.split(" (")[0].replace(" ", "_").replace(",", "")
        settings = [f"run_dir={args.run_dir}", f"output_dir={out}", "panels=false", "points=false"]
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose(
                config_name="eval", overrides=[*settings, "instances.refit=true", *overrides, *args.overrides]
            )
        start = time.perf_counter()
        metrics = evaluate(cfg)
        rows[rung] = {k: metrics[k] for k in COLUMNS}
        rows[rung].update(
            clusters=metrics["settings"]["instance_clusters"],
            things_predicted=metrics["thing_instances"]["predicted"],
            things_gt=metrics["thing_instances"]["gt"],
            seconds=round(time.perf_counter() - start, 1),
            overrides=overrides,
        )
    head = ["rung", "clusters", "things pred / GT", *COLUMNS, "s"]
    print("| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    for rung, r in rows.items():
        cells = [rung, str(r["clusters"]), f"{r['things_predicted']} / {r['things_gt']}"]
        cells += [f"{r[k]:.1f}" for k in COLUMNS] + [f"{r['seconds']:.0f}"]
        print("| " + " | ".join(cells) + " |")
    write_result(f"clustering_ladder_{args.name}", {"run_dir": str(args.run_dir), "rungs": rows})


if __name__ == "__main__":
    main()
