"""How much of a VL teacher's features a k-dimensional semantic code keeps (data_modules.semantic_code):
per scene and teacher, the share of variance of the first k principal axes, and what matters for
the labels: each pixel's class read from the reconstructed features (mean + codes @ axes[:k])
against the full features' (agreement) and against ground truth (the teacher's own 2D mIoU, the
benchmark's rule, over every frame), with the bytes a frame's codes take beside its features.
Choose `model.semantic_code_dim` on dev rooms only.

Usage: .venv/bin/python benchmarks/semantic_code.py [--scenes room-s0 room-s1 room-s2]
[--teachers realistic_lseg simulated_lseg] [--dims 2 4 8 16 32 64] [--autoencoder-dims 8 16 32]
[--autoencoder-steps 1500] [--name NAME]
(entries computed on demand). Prints a table, writes benchmarks/results/semantic_code_<NAME>.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from results_file import write_result
from torch import nn

from data_modules.frame_store import open_scene
from data_modules.teacher_cache import FeatureCache, scene_fingerprint
from pvlff.config import config_dir
from pvlff.inference.metrics import semantic_scores
from pvlff.inference.prompts import prompt_set
from pvlff.inference.teacher_baseline import nearest_cells
from pvlff.teachers.precompute import run_teacher


def opened_entry(scene_name: str, teacher: str):
    """The scene, its VL teacher and that teacher's features entry (computed if missing)."""
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("precompute", [f"data.scene={scene_name}", f"teacher/vl={teacher}", "progress=false"])
    scene = open_scene(cfg.data.reader, cfg.data.frames, cfg.data.screening)
    path = run_teacher("features", cfg.teacher.vl, scene, scene_fingerprint(scene), Path(cfg.cache_root), False, 4)
    return scene, instantiate(cfg.teacher.vl), FeatureCache(path), cfg


def labels_of(features: np.ndarray, embeddings: np.ndarray, class_ids: np.ndarray) -> np.ndarray:
    """Class [N] of the prompt of highest cosine similarity of each feature [N, C]."""
    unit = features / np.maximum(np.linalg.norm(features, axis=1, keepdims=True), 1e-12)
    return class_ids[np.argmax(unit @ embeddings.T, axis=1)]


def pca_codec(code, k: int):
    return lambda features: code.decode(code.encode(features, k))


def autoencoder_codec(cache, k: int, steps: int, seed: int):
    """A small autoencoder (C -> 256 -> k -> 256 -> C, LangSplat's kind) fitted to every feature
    of the entry by L1 + cosine distance, as LangSplat fits its scene-wise one."""
    torch.manual_seed(seed)
    width = cache.shape[2]
    data = torch.from_numpy(
        np.concatenate([np.asarray(cache.frame(i), np.float32).reshape(-1, width) for i in range(len(cache))])
    )
    enc = nn.Sequential(nn.Linear(width, 256), nn.ReLU(), nn.Linear(256, k))
    dec = nn.Sequential(nn.Linear(k, 256), nn.ReLU(), nn.Linear(256, width))
    opt = torch.optim.Adam([*enc.parameters(), *dec.parameters()], lr=1e-3)
    for _ in range(steps):
        batch = data[torch.randint(len(data), (4096,))]
        out = dec(enc(batch))
        loss = (out - batch).abs().mean() + (1 - nn.functional.cosine_similarity(out, batch)).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    @torch.no_grad()
    def codec(features: np.ndarray) -> np.ndarray:
        return dec(enc(torch.from_numpy(np.asarray(features, np.float32)))).numpy()

    return codec


def measure(scene_name: str, teacher_name: str, dims: list[int], ae_dims: list[int], ae_steps: int) -> dict:
    scene, teacher, cache, _ = opened_entry(scene_name, teacher_name)
    names = prompt_set("classes", scene.classes, None, [], None, len(scene.classes))  # as pvlff-eval's default
    prompts = names.encode(teacher)
    code = cache.code()
    width = cache.shape[2]
    codecs = {("pca", k): pca_codec(code, k) for k in dims}
    codecs |= {("autoencoder", k): autoencoder_codec(cache, k, ae_steps, 0) for k in ae_dims}
    codecs[("full", width)] = lambda features: features
    rows = {key: {"pred": [], "same": 0, "residual": 0.0} for key in codecs}
    gt, pixels, spread = [], 0, 0.0
    for i in range(len(cache)):
        full = nearest_cells(cache.frame(i), scene.image_size).reshape(-1, width)
        reference = labels_of(full, prompts.embeddings, prompts.class_ids)
        gt.append(scene.semantic[i].reshape(-1))
        pixels += len(full)
        spread += float(((full - code.mean) ** 2).sum())
        for key, codec in codecs.items():
            coded = codec(full)
            pred = labels_of(coded, prompts.embeddings, prompts.class_ids)
            rows[key]["pred"].append(pred)
            rows[key]["same"] += int((pred == reference).sum())
            rows[key]["residual"] += float(((coded - full) ** 2).sum())
    gt = np.concatenate(gt)
    frame_bytes = cache.shape[0] * cache.shape[1] * 2  # float16, per channel
    out = []
    for (method, k), r in rows.items():
        scores = semantic_scores(np.concatenate(r["pred"]), gt, len(scene.classes), scene.classes.void_id)
        out.append(
            {
                "method": method,
                "code_dim": k,
                "explained_variance": 1.0 - r["residual"] / spread,  # at the pixels, nearest cells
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
    parser.add_argument("--autoencoder-dims", nargs="*", type=int, default=[8, 16, 32])
    parser.add_argument("--autoencoder-steps", type=int, default=1500)
    parser.add_argument("--name", default="dev")
    args = parser.parse_args()
    results = [
        measure(s, t, args.dims, args.autoencoder_dims, args.autoencoder_steps)
        for s in args.scenes
        for t in args.teachers
    ]
    print("| scene | teacher | code | code_dim | explained variance | labels as full | 2D mIoU | KB a frame |")
    print("|---|---|---|---|---|---|---|---|")
    for res in results:
        for r in res["rows"]:
            print(
                f"| {res['scene']} | {res['teacher']} | {r['method']} | {r['code_dim']} | "
                f"{100 * r['explained_variance']:.1f}% | "
                f"{100 * r['label_agreement']:.1f}% | {r['miou_2d']:.1f} | {r['bytes_per_frame'] / 1024:.0f} |"
            )
    write_result(f"semantic_code_{args.name}", {"results": results})


if __name__ == "__main__":
    main()
