"""Whole training runs of the built-in scene side by side: held-out PSNR, depth error, samples per
ray and wall time of each variant, and with --evaluate the semantic scores of pvlff-eval.

Comparisons (each a list of variants, a variant a list of pvlff-train overrides):
  sampling            the occupancy grid (the default) against dense stratified samples all along
  semantic_rendering  deferred (the default) against per_sample, the paper's way

Usage: .venv/bin/python benchmarks/training_runs.py COMPARISON [--evaluate] [overrides for every run ...]
(default: experiment=builtin_cpu on outputs/scenes/room-s0 with its precomputed teachers).
Runs go to outputs/benchmarks/<comparison>/<variant>/; prints a table and writes
benchmarks/results/training_<comparison>.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from omegaconf import OmegaConf
from results_file import write_result

DENSE = 64  # stratified samples a ray, in training and in rendering
COMPARISONS = {
    "sampling": {
        "occupancy": [],
        "dense": [
            f"model.sampling.dense_samples={DENSE}",
            "model.sampling.warmup_steps=1000000000",  # the warm-up never ends: no occupancy sampling
        ],
    },
    "semantic_rendering": {
        "deferred": ["model.semantic_rendering=deferred"],
        "per_sample": ["model.semantic_rendering=per_sample"],
    },
}
EVAL = ["panels=false", "points=false"]


def mean_samples_per_ray(run: Path) -> float:
    """Mean samples a ray over the run's logged training steps after its warm-up."""
    warmup = OmegaConf.load(run / ".hydra" / "config.yaml").model.sampling.warmup_steps
    with (run / "csv" / "metrics.csv").open(newline="") as f:
        rows = [row for row in csv.DictReader(f) if row["train/samples_per_ray"]]
    after = [float(row["train/samples_per_ray"]) for row in rows if int(row["step"]) >= warmup]
    return sum(after) / len(after) if after else float(rows[-1]["train/samples_per_ray"])


def run_variant(out: Path, overrides: list[str], evaluate: bool) -> dict:
    shutil.rmtree(out, ignore_errors=True)  # this benchmark's own folder: a fresh run each time
    args = ["experiment=builtin_cpu", *overrides, f"hydra.run.dir={out}"]
    if evaluate:
        args += ["evaluate_after=true", f"eval_overrides=[{','.join(repr(o) for o in EVAL)}]"]
    start = time.perf_counter()
    subprocess.run([str(Path(sys.executable).parent / "pvlff-train"), *args], check=True)
    figures = {"seconds": time.perf_counter() - start, **json.loads((out / "metrics.json").read_text())}
    figures["samples_per_ray"] = mean_samples_per_ray(out)
    if evaluate:
        scores = json.loads((out / "eval" / "metrics.json").read_text())
        figures.update({k: scores[k] for k in ("miou", "macc", "pq_scene", "mcov") if k in scores})
    return figures


def main(argv: list[str]) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("comparison", choices=sorted(COMPARISONS))
    parser.add_argument("--evaluate", action="store_true", help="also run pvlff-eval on each run")
    parser.add_argument(
        "--only", action="append", help="run this variant (repeatable); the others keep their recorded rows"
    )
    args, overrides = parser.parse_known_args(argv)
    root = Path("outputs/benchmarks") / args.comparison
    name = f"training_{args.comparison}"
    recorded = Path(__file__).parent / "results" / f"{name}.json"
    rows = json.loads(recorded.read_text())["runs"] if args.only and recorded.is_file() else {}
    for variant, variant_overrides in COMPARISONS[args.comparison].items():
        if not args.only or variant in args.only:
            rows[variant] = run_variant(root / variant, [*variant_overrides, *overrides], args.evaluate)
    keys = [
        k
        for k in ("psnr", "depth_l1", "samples_per_ray", "miou", "macc", "pq_scene", "seconds")
        if k in rows[next(iter(rows))]
    ]
    print(f"| variant | {' | '.join(keys)} |\n|---|{'---|' * len(keys)}")
    for variant, figures in rows.items():
        print(f"| {variant} | " + " | ".join(f"{figures[k]:.3f}" for k in keys) + " |")
    return write_result(name, {"overrides": overrides, "runs": rows})


if __name__ == "__main__":
    main(sys.argv[1:])
