"""How much of a VL teacher's features a k-dimensional semantic code keeps (data_modules.semantic_code):
per scene and teacher, the share of variance of the first k principal axes, and what matters for
the labels: each pixel's class read from the reconstructed features (mean + codes @ axes[:k])
against the full features' (agreement) and against ground truth (the teacher's own 2D mIoU, the
benchmark's rule, over every frame), with the bytes a frame's codes take beside its features.
Choose `model.semantic_code_dim` on dev rooms only.

Usage: .venv/bin/python benchmarks/semantic_code.py [--scenes room-s0 room-s1 room-s2]
[--teachers realistic_lseg simulated_lseg] [--dims 2 4 8 16 32 64] [--name NAME]
(entries computed on demand). Prints a table, writes benchmarks/results/semantic_code_<NAME>.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from results_file import write_result

from data_modules.teacher_cache import FeatureCache, scene_fingerprint
from pvlff.config import config_dir
from pvlff.inference.metrics import semantic_scores
from pvlff.inference.prompts import prompt_set
from pvlff.inference.teacher_baseline import nearest_cells
from pvlff.stages.precompute import run_teacher


def teacher_entry(scene_name: str, teacher: str):
    """The scene, its VL teacher and that teacher's features entry (computed if missing)."""
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("precompute", [f"data.scene={scene_name}", f"teacher/vl={teacher}", "progress=false"])
    scene = instantiate(cfg.data.reader)
    path = run_teacher("features", cfg.teacher.vl, scene, scene_fingerprint(scene), Path(cfg.cache_root), False, 4)
    return scene, instantiate(cfg.teacher.vl), FeatureCache(path), cfg


def labels_of(features: np.ndarray, embeddings: np.ndarray, class_ids: np.ndarray) -> np.ndarray:
    """Class [N] of the prompt of highest cosine similarity of each feature [N, C]."""
    unit = features / np.maximum(np.linalg.norm(features, axis=1, keepdims=True), 1e-12)
    return class_ids[np.argmax(unit @ embeddings.T, axis=1)]


def measure(scene_name: str, teacher_name: str, dims: list[int]) -> dict:
    scene, teacher, cache, _ = teacher_entry(scene_name, teacher_name)
    names = prompt_set("classes", scene.classes, None, [], None, len(scene.classes))  # as pvlff-eval's default
    prompts = names.encode(teacher)
    code = cache.code()
    width = cache.shape[2]
    rows = {k: {"pred": [], "same": 0} for k in [*dims, width]}
    gt, pixels = [], 0
    for i in range(len(cache)):
        full = nearest_cells(cache.frame(i), scene.image_size).reshape(-1, width)
        reference = labels_of(full, prompts.embeddings, prompts.class_ids)
        gt.append(scene.semantic[i].reshape(-1))
        pixels += len(full)
        for k in rows:
            coded = code.decode(code.encode(full, k))
            pred = reference if k == width else labels_of(coded, prompts.embeddings, prompts.class_ids)
            rows[k]["pred"].append(pred)
            rows[k]["same"] += int((pred == reference).sum())
    gt = np.concatenate(gt)
    frame_bytes = cache.shape[0] * cache.shape[1] * 2  # float16, per channel
    out = []
    for k, r in rows.items():
        scores = semantic_scores(np.concatenate(r["pred"]), gt, len(scene.classes), scene.classes.void_id)
        out.append(
            {
                "code_dim": k if k != width else None,
                "explained_variance": code.explained(k),
                "label_agreement": r["same"] / pixels,
                "miou_2d": scores["miou"],
                "bytes_per_frame": frame_bytes * k,
            }
        )
    return {"scene": scene_name, "teacher": teacher_name, "width": width, "frames": len(cache), "rows": out}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", nargs="+", default=["room-s0", "room-s1", "room-s2"])
    parser.add_argument("--teachers", nargs="+", default=["realistic_lseg", "simulated_lseg"])
    parser.add_argument("--dims", nargs="+", type=int, default=[2, 4, 8, 16, 32, 64])
    parser.add_argument("--name", default="dev")
    args = parser.parse_args()
    results = [measure(s, t, args.dims) for s in args.scenes for t in args.teachers]
    print("| scene | teacher | code_dim | explained variance | labels as full | 2D mIoU | KB a frame |")
    print("|---|---|---|---|---|---|---|")
    for res in results:
        for r in res["rows"]:
            dim = r["code_dim"] or f"full ({res['width']})"
            print(
                f"| {res['scene']} | {res['teacher']} | {dim} | {100 * r['explained_variance']:.1f}% | "
                f"{100 * r['label_agreement']:.1f}% | {r['miou_2d']:.1f} | {r['bytes_per_frame'] / 1024:.0f} |"
            )
    write_result(f"semantic_code_{args.name}", {"results": results})


if __name__ == "__main__":
    main()
