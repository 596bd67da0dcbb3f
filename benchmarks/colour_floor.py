"""What `model.sampling.render_colour_min_weight` costs and buys: held-out PSNR and the seconds a
view takes (colour and depth only, as the held-out scores render; and with the feature heads, as
pvlff-eval renders), per floor, for trained runs, the floors interleaved in one process.

Usage: .venv/bin/python benchmarks/colour_floor.py RUN_DIR [RUN_DIR ...] [--floors null 1e-4 1e-3]
Prints a table and writes benchmarks/results/colour_floor.json.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import torch
from results_file import write_result

from pvlff.config import compose_stage
from pvlff.inference.reconstruction import reconstruction_scores
from pvlff.inference.trained_run import load_field


def _floor(text: str) -> float | None:
    return None if text == "null" else float(text)


def main(runs: list[str], floors: list[float | None]) -> dict:
    rows, chunk = [], compose_stage("eval", []).chunk  # as pvlff-eval renders
    for run in runs:
        _, scene, module, _ = load_field(Path(run), "last.ckpt")
        frames = scene.split["test"]
        seconds: dict[tuple, list[float]] = {}
        scores = {}
        for floor in floors:  # held-out PSNR over every test view
            module.sampling = dataclasses.replace(module.sampling, render_colour_min_weight=floor)
            with torch.no_grad():
                renders = [module.render_image(int(f), scene.image_size, chunk, False) for f in frames]
            scores[floor] = reconstruction_scores(scene, frames, renders)
        for _ in range(3):  # one view, interleaved
            for floor in floors:
                module.sampling = dataclasses.replace(module.sampling, render_colour_min_weight=floor)
                for features in (False, True):
                    start = time.perf_counter()
                    with torch.no_grad():
                        module.render_image(int(frames[0]), scene.image_size, chunk, features=features)
                    seconds.setdefault((floor, features), []).append(time.perf_counter() - start)
        for floor in floors:
            row = {
                "run": run,
                "floor": floor,
                "psnr": round(scores[floor]["psnr"], 3),
                "colour_view_s": round(float(np.median(seconds[(floor, False)])), 3),
                "full_view_s": round(float(np.median(seconds[(floor, True)])), 3),
            }
            rows.append(row)
            print(
                f"{run}  floor {floor}: PSNR {row['psnr']:.3f} dB, a view {row['colour_view_s']:.2f} s "
                f"(colour and depth), {row['full_view_s']:.2f} s (with the feature heads)",
                flush=True,
            )
    return write_result("colour_floor", {"rows": rows})


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="+")
    p.add_argument("--floors", nargs="+", type=_floor, default=[None, 1e-4])
    a = p.parse_args()
    main(a.runs, a.floors)
