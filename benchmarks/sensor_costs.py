"""What a real sensor costs the field and what the corrections recover: one table over suite runs
of one room seen by the sensors of conf/sensor/ (benchmarks/suite.py run --sensor NAME), each
row a run folder and the evaluation in it: PSNR, depth error (against the exact depth), PQ^scene
(views and points), PQ things, mIoU, mCov, and the cameras' median errors against the truth.

Usage: python benchmarks/sensor_costs.py [--outputs outputs] [--name sensor_costs]
ROW=<title>:<suite tag>/<scene folder>[:<evaluation folder, default eval>] ...
Prints the table and writes benchmarks/results/<name>.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from results_file import write_result

KEYS = ("pq_scene", "pq_things", "miou", "mcov")


def cameras(c: dict, which: str) -> str:
    return f"{c[f'{which}_cm']:.2f} cm, {c[f'{which}_deg']:.2f} deg" if f"{which}_cm" in c else "–"


def row(outputs: Path, spec: str) -> tuple[str, dict]:
    title, run, *rest = spec.split(":")
    folder = outputs / "suite" / run / "seed0"
    metrics = json.loads((folder / (rest[0] if rest else "eval") / "metrics.json").read_text())
    commits = folder / "suite_commits.json"
    return title, {
        "run": run,
        "evaluation": rest[0] if rest else "eval",
        "commits": json.loads(commits.read_text()) if commits.is_file() else None,
        "psnr": metrics["reconstruction"]["psnr"],
        "depth_l1_m": metrics["reconstruction"]["depth_l1"],
        **{k: metrics[k] for k in KEYS},
        "points_pq_scene": metrics["points"]["pq_scene"],
        "cameras": metrics.get("cameras", {}),
    }


def main(outputs: Path, specs: list[str], name: str) -> dict:
    rows = dict(row(outputs, s) for s in specs)
    lines = [
        "| sensor, training | PSNR | depth L1 (cm) | PQ^scene | PQ things | mIoU | mCov | PQ^scene, points "
        "| training cameras (handed over) | held-out cameras (handed over) |",
        "|---" * 10 + "|",
    ]
    for title, r in rows.items():
        c = r["cameras"]
        lines.append(
            f"| {title} | {r['psnr']:.2f} | {100 * r['depth_l1_m']:.1f} | {r['pq_scene']:.1f} | {r['pq_things']:.1f} "
            f"| {r['miou']:.1f} | {r['mcov']:.1f} | {r['points_pq_scene']:.1f} "
            f"| {cameras(c, 'refined_train')} ({cameras(c, 'handed_train')}) "
            f"| {cameras(c, 'refined_test')} ({cameras(c, 'handed_test')}) |"
        )
    print("\n".join(lines))
    return write_result(name, {"rows": rows})


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--outputs", type=Path, default=Path("outputs"))
    parser.add_argument("--name", default="sensor_costs")
    parser.add_argument("rows", nargs="+", help="title:tag/scene[:evaluation folder]")
    args = parser.parse_args()
    main(args.outputs, args.rows, args.name)
