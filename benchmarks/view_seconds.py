"""Seconds to render and segment one held-out view, several trained runs side by side in one
process (interleaved, the median of a few rounds), at the scene's size and at 480x320: what a
change of the field (a semantic code, a narrower head) buys a view.

Usage: .venv/bin/python benchmarks/view_seconds.py RUN_DIR [RUN_DIR ...] [--rounds 3] [--name NAME].
Prints a table and writes benchmarks/results/<NAME, default view_seconds>.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from inference import CHUNK, segment_view, view_segmenters
from results_file import write_result

from pvlff.inference.trained_run import load_field

SIZES = {"scene": None, "480x320": (320, 480)}


def main(runs: list[str], rounds: int, name: str) -> dict:
    loaded = []
    for run in runs:
        train_cfg, scene, module, _ = load_field(Path(run), "last.ckpt")
        loaded.append((run, scene, module, *view_segmenters(train_cfg, scene, module)))
    times: dict[tuple[str, str], list[float]] = {}
    for _ in range(rounds):
        for run, scene, module, frame, prompts, clusters in loaded:
            h, w = scene.image_size
            intrinsics = module.intrinsics.clone()
            for size_name, size in SIZES.items():
                size = size or (h, w)
                module.intrinsics[0] = intrinsics[0] * size[1] / w
                module.intrinsics[1] = intrinsics[1] * size[0] / h
                seconds = segment_view(module, frame, size, CHUNK, prompts, clusters)
                times.setdefault((run, size_name), []).append(seconds)
            module.intrinsics.copy_(intrinsics)
    rows = [
        {"run": run, "size": size, "seconds": round(float(np.median(v)), 3), "rounds": len(v)}
        for (run, size), v in times.items()
    ]
    print(f"{'run':<60}{'view':>10}{'s':>8}")
    for r in rows:
        print(f"{r['run'][-59:]:<60}{r['size']:>10}{r['seconds']:>8.2f}")
    return write_result(name, {"rows": rows})


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--name", default="view_seconds")
    args = parser.parse_args()
    main(args.runs, args.rounds, args.name)
