"""The hash grid's backends over seeds: the two-chair scene of tests/touching_chairs.py trained
once per (backend, seed), each scored by pvlff-eval; the chair mCov (the slow test's measure),
predicted chair instances, PSNR, mIoU and PQ^scene of each run, and each backend's mean and spread.
Backends whose values and gradients agree (tests/test_encoding.py) should give the same spread.

Usage: .venv/bin/python benchmarks/backend_seeds.py [--backends torch cpp] [--seeds 0 1 2 3 4]
    [--name NAME] [pvlff-train overrides for every run ...]
Runs go to a temporary folder; prints a table and writes benchmarks/results/<NAME>.json
(backend_seeds by default).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from results_file import write_result

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from touching_chairs import make_scene, train_and_score  # noqa: E402

COLUMNS = ("chair_mcov", "chairs_predicted", "psnr", "miou", "pq_scene", "minutes")


def scores(run: Path, metrics: dict, minutes: float) -> dict:
    """The run's figures from pvlff-eval's metrics and its held-out PSNR (<run>/metrics.json)."""
    chair = metrics["per_class"]["chair"]
    figures = {
        "chair_mcov": chair["mcov"],
        "psnr": json.loads((run / "metrics.json").read_text())["psnr"],
        "miou": metrics["miou"],
        "pq_scene": metrics["pq_scene"],
        "minutes": minutes,
    }
    return {"chairs_predicted": chair["tp"] + chair["fp"], **{k: round(v, 2) for k, v in figures.items()}}


def main(argv: list[str]) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backends", nargs="+", default=["torch", "cpp"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--name", default="backend_seeds")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        scene_dir, cache = make_scene(Path(tmp))
        for seed in args.seeds:
            for backend in args.backends:
                start = time.perf_counter()
                run = Path(tmp) / f"{backend}-{seed}"
                metrics = train_and_score(
                    scene_dir, cache, run, [*args.overrides, f"model.hash_backend={backend}", f"seed={seed}"], []
                )  # the evaluation's own clustering, as in the runs recorded in RESULTS.md
                minutes = (time.perf_counter() - start) / 60
                runs.append({"backend": backend, "seed": seed, **scores(run, metrics, minutes)})
                print(runs[-1], flush=True)
    summary = {}
    for backend in args.backends:
        values = {c: [r[c] for r in runs if r["backend"] == backend] for c in COLUMNS if c != "chairs_predicted"}
        summary[backend] = {c: {"mean": float(np.mean(v)), "std": float(np.std(v))} for c, v in values.items()}
    print(f"{'backend':<8}{'seed':>5}" + "".join(f"{c:>18}" for c in COLUMNS))
    for r in runs:
        print(f"{r['backend']:<8}{r['seed']:>5}" + "".join(f"{r[c]!s:>18}" for c in COLUMNS))
    for backend, s in summary.items():
        print(
            f"{backend:<8}{'mean':>5}"
            + "".join(f"{s[c]['mean']:>11.1f} ± {s[c]['std']:<4.1f}" if c in s else f"{'':>18}" for c in COLUMNS)
        )
    figures = {"seeds": args.seeds, "overrides": args.overrides, "runs": runs, "summary": summary}
    return write_result(args.name, figures)


if __name__ == "__main__":
    main(sys.argv[1:])
