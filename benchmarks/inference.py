"""Inference speed of a trained field: rendering and segmenting one view at 160x120 and at
480x320, HDBSCAN time against the number of clustered features, and querying the scene points.

Usage: .venv/bin/python benchmarks/inference.py [run folder] (default: the newest pvlff-train run)
Prints a table and writes benchmarks/results/inference.json.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from results_file import write_result

from pvlff.config import compose_stage
from pvlff.inference.clustering import fit_clusters
from pvlff.inference.prompts import prompt_set
from pvlff.inference.trained_run import load_field
from pvlff.runs import run_folder

CHUNK = compose_stage("eval", []).chunk  # rays a forward pass, as pvlff-eval renders


def segment_view(module, frame: int, size: tuple[int, int], chunk: int, prompts, clusters) -> float:
    """Seconds to render a view at `size` (`chunk` rays a pass) and give every pixel a class and an
    instance."""
    start = time.perf_counter()
    out = module.render_image(frame, size, chunk)
    prompts.classify(out["semantic"].numpy())
    clusters.assign(out["instance"].numpy())
    return time.perf_counter() - start


def view_segmenters(train_cfg, scene, module):
    """The first held-out view of a loaded field, the prompts of the scene's classes and the
    clusters of that view's instance features: what segmenting a view needs."""
    teacher = instantiate(train_cfg.teacher.vl)
    prompts = prompt_set("classes", scene.classes, None, [], None, len(scene.classes)).encode(teacher)
    frame = int(scene.split["test"][0])
    with torch.no_grad():
        feats = module.render_image(frame, scene.image_size, CHUNK)["instance"].numpy()
    clusters = fit_clusters(feats.reshape(-1, feats.shape[-1])[:10000], 100, 10, "leaf", 0.0, {})
    return frame, prompts, clusters


def view_seconds(train_cfg, scene, module) -> dict[str, float]:
    """Seconds to render and segment the first held-out view of a loaded field (on its device) at
    the scene's size and at 480x320 (the same camera resampled, then restored)."""
    frame, prompts, clusters = view_segmenters(train_cfg, scene, module)
    h, w, chunk = *scene.image_size, CHUNK
    rows = {f"render + segment one view, {w}x{h}": segment_view(module, frame, (h, w), chunk, prompts, clusters)}
    intrinsics = module.intrinsics.clone()
    module.intrinsics[0] *= 480 / w
    module.intrinsics[1] *= 320 / h
    rows["render + segment one view, 480x320"] = segment_view(module, frame, (320, 480), chunk, prompts, clusters)
    module.intrinsics.copy_(intrinsics)
    return rows


def main(run_dir: str) -> dict:
    run = run_folder(run_dir, Path("outputs/train"))
    train_cfg, scene, module, _ = load_field(run, "last.ckpt")
    rows = view_seconds(train_cfg, scene, module)
    rng = np.random.default_rng(0)
    renders = (module.render_image(int(f), scene.image_size, CHUNK) for f in scene.split["test"][:4])
    everything = np.concatenate([out["instance"].numpy().reshape(-1, train_cfg.model.instance_dim) for out in renders])
    for n in (5000, 10000, 20000, 40000):
        times = []
        for _ in range(3):  # median of three subsamples: HDBSCAN's time depends on the sample
            sample = everything[rng.choice(len(everything), n, replace=False)]
            start = time.perf_counter()
            fit_clusters(sample, 100, 10, "leaf", 0.0, {})
            times.append(time.perf_counter() - start)
        rows[f"HDBSCAN (min_cluster_size 100, min_samples 10), {n} features"] = float(np.median(times))
    if scene.points is not None:
        start = time.perf_counter()
        module.query_points(torch.from_numpy(scene.points.xyz).float(), 65536)
        rows[f"query {len(scene.points.xyz)} scene points"] = time.perf_counter() - start
    print(f"{'measure':<64}{'s':>8}")
    for k, v in rows.items():
        print(f"{k:<64}{v:>8.2f}")
    return write_result("inference", {"run": str(run), "seconds": {k: round(v, 3) for k, v in rows.items()}})


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "latest")
