"""The stand-in teachers measured against what real ones are known to do, on the dev rooms:

- vision-language stand-ins: 2D mIoU on the test views (benchmark protocol, raw argmax over the
  class names; calibration band 50-60: MSeg's 45.6 and PVLFF's fused 67.4 on ScanNet bracket
  it), the cosine with the right prompt and its lead over the best wrong one (CLIP-family:
  0.2-0.35, a few hundredths), and how their errors repeat: of the surface points a view labels
  wrong, the share labelled wrong again by the views within 30 degrees that see them (>= 0.5);
- mask stand-ins: per-frame coverage of GT things (per frame, the mean over its visible GT thing
  instances of the best IoU of any mask; calibration band 0.55-0.70), masks per frame, and the
  share of masks that merge two objects, leak into a neighbour, or lie on stuff or clutter.

Usage: .venv/bin/python benchmarks/stand_in_teachers.py [scene folder ...] [--vl NAME ...]
[--instance NAME ...] [--overrides teacher.instance.KEY=VALUE ...] [--name NAME] (default: the six dev
rooms, outputs/scenes/room-s{0,1,2} and drawn-s{200,201,202}, made by `benchmarks/suite.py run` or
pvlff-generate with their conf/suite overrides). Prints a table, writes benchmarks/results/<name>.json
(stand_in_teachers_described.json by default, the calibration of the described stand-ins;
stand_in_teachers.json is the frozen one of the stand-ins before them), with the commit of the code
that made it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from results_file import write_result
from suite import commit

from data_modules.camera import backproject, project
from data_modules.readers.builtin import read_scene
from pvlff.config import config_dir
from pvlff.inference.metrics import semantic_scores
from pvlff.inference.prompts import prompt_set
from pvlff.inference.teacher_baseline import nearest_cells

DEV_ROOMS = [
    Path(f"outputs/scenes/{name}")
    for name in ("room-s0", "room-s1", "room-s2", "drawn-s200", "drawn-s201", "drawn-s202")
]
NEIGHBOUR_DEG = 30.0  # views this close in viewing direction are neighbours
DEPTH_TOLERANCE = 0.05  # metres: a reprojected point is seen by the other view within this


def teacher(role: str, option: str, overrides: list[str]):
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="precompute", overrides=[f"teacher/{role}={option}", *overrides])
    return instantiate(cfg.teacher[role])


def vl_row(scene, model) -> dict:
    model.prepare(scene)
    classes = scene.classes
    prompts = prompt_set("classes", classes, None, [], None, 1024).encode(model)
    labels, right, lead = [], [], []
    for i in range(scene.num_frames):
        arg, sims = prompts.classify(nearest_cells(model(scene.frame(i)), scene.image_size))
        labels.append(prompts.class_ids[arg])
        gt = scene.semantic[i].astype(np.int64)
        scored = gt != classes.void_id
        prompt_of_gt = np.searchsorted(prompts.class_ids, gt[scored])
        s = sims[scored]
        own = s[np.arange(len(s)), prompt_of_gt]
        s[np.arange(len(s)), prompt_of_gt] = -np.inf
        right.append(own)
        lead.append(own - s.max(-1))
    labels = np.stack(labels)
    test = scene.split["test"]
    miou = semantic_scores(labels[test], scene.semantic[test], len(classes), classes.void_id)["miou"]
    right, lead = np.concatenate(right), np.concatenate(lead)
    wrong = (labels != scene.semantic) & (scene.semantic != classes.void_id)
    return {
        "miou_2d_test_views": round(miou, 2),
        "pixel_accuracy": round(100 * float(1 - wrong.sum() / (scene.semantic != classes.void_id).sum()), 2),
        "right_cosine_mean": round(float(right.mean()), 4),
        "lead_median": round(float(np.median(lead)), 4),
        "lead_median_when_right": round(float(np.median(lead[lead > 0])), 4) if (lead > 0).any() else None,
        "wrong_again_within_30deg": round(repeat_share(scene, wrong), 4),
    }


def repeat_share(scene, wrong: np.ndarray) -> float:
    """Of the pixels a view labels wrong and another view within NEIGHBOUR_DEG sees (reprojected,
    depth within DEPTH_TOLERANCE), the share that view labels wrong too, over all such pairs."""
    axes = scene.poses[:, :3, 2]
    close = np.degrees(np.arccos(np.clip(axes @ axes.T, -1, 1))) < NEIGHBOUR_DEG
    h, w = scene.image_size
    again = total = 0
    for i in range(scene.num_frames):
        mask = wrong[i] & (scene.depth[i] > 0)
        if not mask.any():
            continue
        pts = backproject(scene.depth[i], scene.intrinsics, scene.ray_transform, scene.poses[i])[mask]
        for j in np.flatnonzero(close[i]):
            if j == i:
                continue
            uv, z = project(pts, scene.intrinsics, scene.ray_transform, scene.poses[j])
            u, v = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
            inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
            u, v, z = u[inside], v[inside], z[inside]
            seen = np.abs(scene.depth[j][v, u] - z) < DEPTH_TOLERANCE
            total += int(seen.sum())
            again += int(wrong[j][v[seen], u[seen]].sum())
    return again / total if total else float("nan")


def mask_row(scene, model) -> dict:
    model.prepare(scene)
    classes = scene.classes
    cover, counts = [], []
    kinds = {"merge": 0, "leak": 0, "stuff_or_clutter": 0}
    for i in range(scene.num_frames):
        frame = scene.frame(i)
        masks = model(frame).reshape(-1, frame.semantic.size)
        counts.append(len(masks))
        sem, inst = frame.semantic.ravel().astype(np.int64), frame.instance.ravel().astype(np.int64)
        thing = classes.thing_mask[sem] & (inst > 0)
        segment = np.where(thing, sem * 65536 + inst, -1 - sem)  # things by (class, id), stuff and void by class
        ids, inverse = np.unique(segment, return_inverse=True)
        best = []
        for g in np.flatnonzero(ids >= 0):
            gt = inverse == g
            inter, union = (masks & gt).sum(1), (masks | gt).sum(1)
            best.append(float((inter / np.maximum(union, 1)).max()) if len(masks) else 0.0)
        if best:
            cover.append(np.mean(best))
        for m in masks:
            share = np.bincount(inverse[m], minlength=len(ids)) / m.sum()
            order = np.argsort(-share)
            first, second = ids[order[0]], ids[order[1]] if len(ids) > 1 else -1
            s2 = share[order[1]] if len(ids) > 1 else 0.0
            if s2 >= 0.25 and first >= 0 and second >= 0:
                kinds["merge"] += 1
            elif s2 >= 0.05:
                kinds["leak"] += 1
            elif first < 0:
                kinds["stuff_or_clutter"] += 1
    n = max(sum(counts), 1)
    return {
        "thing_coverage_per_frame": round(float(np.mean(cover)), 4),
        "masks_per_frame": round(float(np.mean(counts)), 2),
        **{f"{k}_share": round(v / n, 4) for k, v in kinds.items()},
    }


def main(scenes: list[Path], vl: list[str], instance: list[str], overrides: list[str], name: str) -> dict:
    rows = []
    for path in scenes:
        scene = read_scene(path)
        for option in vl:
            rows.append({"scene": scene.name, "teacher": option, **vl_row(scene, teacher("vl", option, overrides))})
            print(rows[-1], flush=True)
        for option in instance:
            row = mask_row(scene, teacher("instance", option, overrides))
            rows.append({"scene": scene.name, "teacher": option, **row})
            print(rows[-1], flush=True)
    means = {}
    for option in [*vl, *instance]:
        mine = [r for r in rows if r["teacher"] == option]
        keys = [k for k in mine[0] if k not in ("scene", "teacher") and mine[0][k] is not None]
        means[option] = {k: round(float(np.mean([r[k] for r in mine])), 4) for k in keys}
    print(f"\n{'teacher':<18}" + "  ".join(f"{k}" for k in ("mean over rooms",)))
    for option, m in means.items():
        print(f"{option:<18}" + ", ".join(f"{k} {v}" for k, v in m.items()))
    figures = {
        "commit": commit(),
        "scenes": [str(s) for s in scenes],
        "overrides": overrides,
        "rows": rows,
        "means": means,
    }
    return write_result(name, figures)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenes", nargs="*", type=Path, default=DEV_ROOMS)
    parser.add_argument("--vl", nargs="*", default=["described_lseg", "realistic_lseg"])
    parser.add_argument("--instance", nargs="*", default=["image_sam", "realistic_sam"])
    parser.add_argument("--overrides", nargs="*", default=[], help="precompute overrides (teacher.instance.KEY=VALUE)")
    parser.add_argument("--name", default="stand_in_teachers_described", help="the results file's name")
    args = parser.parse_args()
    main(args.scenes, args.vl, args.instance, args.overrides, args.name)
