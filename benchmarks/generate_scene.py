"""Time the stages of built-in scene generation on the default config.

Usage: .venv/bin/python benchmarks/generate_scene.py [hydra overrides...]
Prints a table and writes benchmarks/results/generate_scene.json.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from results_file import write_result

from data_modules.camera import PINHOLE, intrinsics_from_fov
from data_modules.classes import ClassSet
from data_modules.point_fusion import fuse_labelled_frames
from data_modules.procedural.generator import generate_scene, scene_rngs
from data_modules.procedural.layout import build_room
from data_modules.procedural.renderer import render_view
from data_modules.procedural.trajectory import sample_trajectory
from data_modules.readers.builtin import read_scene, write_scene
from pvlff.config import config_dir


def main(overrides: list[str]) -> dict:
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="generate", overrides=overrides)
    classes = ClassSet.from_config(cfg.classes)
    sc = cfg.scene
    w, h = sc.image.width, sc.image.height
    K = intrinsics_from_fov(w, h, sc.image.hfov_deg)
    timings = {}

    t = time.perf_counter()
    layout_rng, trajectory_rng = scene_rngs(cfg.seed)
    room = build_room(sc, classes, layout_rng)
    timings["layout"] = time.perf_counter() - t
    t = time.perf_counter()
    poses = sample_trajectory(room, K, (h, w), sc.num_views, classes.void_id, sc.trajectory, trajectory_rng)
    timings["trajectory"] = time.perf_counter() - t
    t = time.perf_counter()
    views = [render_view(room, K, PINHOLE, p, h, w, classes.void_id, sc.render) for p in poses]
    timings["render"] = time.perf_counter() - t
    t = time.perf_counter()
    stack = {k: np.stack([v[k] for v in views]) for k in views[0]}
    points = fuse_labelled_frames(
        stack["depth"], stack["rgb"], stack["semantic"], stack["instance"], K, PINHOLE, poses, sc.points.voxel_size
    )
    timings["points"] = time.perf_counter() - t

    t = time.perf_counter()
    scene = generate_scene(sc, classes, cfg.seed, False, cfg.sensor)
    timings["total_generate_scene"] = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        write_scene(scene, Path(tmp) / "s", {})
        timings["write"] = time.perf_counter() - t
        t = time.perf_counter()
        read_scene(Path(tmp) / "s")
        timings["read"] = time.perf_counter() - t

    result = {
        "overrides": overrides,
        "views": sc.num_views,
        "image": [w, h],
        "parts": len(room.boxes.parts),
        "objects": len(room.objects),
        "points": len(points.xyz),
        "seconds": {k: round(v, 3) for k, v in timings.items()},
        "seconds_per_view_render": round(timings["render"] / sc.num_views, 4),
    }
    print(f"{'stage':<22}{'seconds':>10}")
    for k, v in timings.items():
        print(f"{k:<22}{v:>10.2f}")
    print(
        f"{sc.num_views} views at {w}x{h}, {len(room.boxes.parts)} parts in {len(room.objects)} objects, "
        f"{len(points.xyz)} points; {result['seconds_per_view_render']:.3f} s per view"
    )
    return write_result("generate_scene", result)


if __name__ == "__main__":
    main(sys.argv[1:])
