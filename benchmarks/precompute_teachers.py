"""Precompute time per frame and cache bytes per frame of each offline teacher on the built-in
scene, and the mean coverage of the class-agnostic masks (best IoU per GT instance).

Usage: .venv/bin/python benchmarks/precompute_teachers.py [scene folder]
(default: outputs/scenes/room-s0, made by `make demo`). Prints a table and writes
benchmarks/results/precompute_teachers.json.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from results_file import write_result

from data_modules.readers.builtin import read_scene
from data_modules.teacher_cache import MaskCache, scene_fingerprint
from pvlff.config import config_dir
from pvlff.teachers.precompute import ROLES, run_teacher

TEACHERS = [("vl", "simulated_lseg"), ("vl", "random_conv"), ("instance", "multiscale"), ("instance", "simulated_sam")]


def mask_coverage(scene, masks: MaskCache) -> dict:
    """Mean over GT instances (per frame, void and structure included) of the best IoU with any mask."""
    best, weights = [], []
    for i in range(scene.num_frames):
        m = masks.frame(i)
        m = m.reshape(len(m), -1)
        inst = scene.instance[i].ravel()
        for g in np.unique(inst[inst > 0]):
            gt = inst == g
            inter = (m & gt).sum(1)
            union = (m | gt).sum(1)
            best.append((inter / union).max())
            weights.append(gt.sum())
    best, weights = np.array(best), np.array(weights)
    return {"mcov": float(best.mean()), "mwcov": float((best * weights).sum() / weights.sum())}


def main(scene_dir: Path) -> dict:
    scene = read_scene(scene_dir)
    fingerprint = scene_fingerprint(scene)
    rows = []
    with tempfile.TemporaryDirectory() as tmp, initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        for role, option in TEACHERS:
            cfg = compose(
                config_name="precompute", overrides=[f"teacher/{role}={option}", f"cache_root={tmp}", "progress=false"]
            )
            start = time.perf_counter()
            path = run_teacher(
                ROLES[role], cfg.teacher[role], scene, fingerprint, cfg.cache_root, False, cfg.preview_frames
            )
            total = time.perf_counter() - start
            meta = json.loads((path / "meta.json").read_text())
            size = sum(p.stat().st_size for p in (path / "frames").iterdir())
            row = {
                "teacher": option,
                "kind": ROLES[role],
                "seconds_per_frame": round(meta["seconds_per_frame"], 4),
                "seconds_total_with_setup_and_preview": round(total, 2),
                "bytes_per_frame": int(size / scene.num_frames),
            }
            if ROLES[role] == "masks":
                row["masks_per_frame"] = float(np.mean(meta["masks_per_frame"]))
                row.update({k: round(v, 4) for k, v in mask_coverage(scene, MaskCache(path)).items()})
            else:
                row["shape"] = meta["shape"]
            rows.append(row)
    print(f"{'teacher':<16}{'kind':<10}{'s/frame':>9}{'bytes/frame':>13}  extra")
    for r in rows:
        extra = {k: v for k, v in r.items() if k not in ("teacher", "kind", "seconds_per_frame", "bytes_per_frame")}
        print(f"{r['teacher']:<16}{r['kind']:<10}{r['seconds_per_frame']:>9.4f}{r['bytes_per_frame']:>13}  {extra}")
    figures = {"scene": str(scene_dir), "frames": scene.num_frames, "image": list(scene.image_size), "teachers": rows}
    return write_result("precompute_teachers", figures)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "outputs/scenes/room-s0"))
