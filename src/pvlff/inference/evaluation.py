"""Evaluating a trained field: render and segment views (and query the scene's points), score
them like the peers, and score the 2D teachers alone as the baseline to beat."""

from __future__ import annotations

import json
import logging
from functools import partial
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from data_modules.atomic import atomic_file
from data_modules.classes import ClassSet
from data_modules.label_colors import class_colors, instance_colors
from data_modules.ply import write_ply
from data_modules.readers.nerfstudio import write_refined_transforms
from data_modules.scene import Scene
from pvlff.inference.camera_alignment import align_if_due, camera_report
from pvlff.inference.clustering import ClusterSettings, InstanceClusters, clusters_file, run_clusters
from pvlff.inference.panoptic import Denoising, PanopticPrediction, fuse, predict_labels
from pvlff.inference.prompts import Prompts, leave_out_unscored, prompt_set
from pvlff.inference.reconstruction import reconstruction_scores
from pvlff.inference.scoring import score
from pvlff.inference.teacher_baseline import teacher_prediction
from pvlff.inference.trained_run import check_views_in_bounds, open_run, train_overrides
from pvlff.model.module import PanopticFieldModule
from pvlff.model.settings import from_mapping
from pvlff.viz.evaluation import write_panels
from pvlff.viz.features import pca_basis, pca_rgb
from pvlff.viz.metrics_table import metrics_table, per_class_table, reconstruction_line

log = logging.getLogger(__name__)


def semantic_prompts(cfg: DictConfig, train_cfg: DictConfig, scene: Scene) -> Prompts | None:
    """The prompts to query, or None where semantics are off (cfg.semantics false, or auto on a
    run without a text-aligned teacher)."""
    vl = train_cfg.teacher.get("vl")
    if cfg.semantics is False:
        return None
    if vl is None:
        if cfg.semantics == "auto":
            log.info("the run has no semantic teacher: scoring instances only")
            return None
        raise ValueError("semantics=true, but the run was trained without a semantic teacher (teacher/vl=null)")
    teacher = instantiate(vl)
    if not teacher.has_text and cfg.semantics == "auto":
        log.info("teacher %r has no text side: scoring instances only", teacher.name)
        return None
    p = cfg.prompts
    class_map = p.class_map or train_cfg.data.reader.get("class_map")
    return prompt_set(p.source, scene.classes, p.file, list(p.words), class_map, p.max).encode(teacher)


def scored_classes(prompts: Prompts | None, classes: ClassSet) -> list[str] | None:
    """The class names a prompt set scores (None: every class but void, or no semantics)."""
    if prompts is None or prompts.evaluated is None:
        return None
    return [n for n, scored in zip(classes.names, prompts.evaluated, strict=True) if scored]


def render_views(module: PanopticFieldModule, scene: Scene, frames: np.ndarray, prompts: Prompts | None, chunk: int):
    """Per view: rendered rgb, depth, prompt similarities [H, W, P], unit F_I [H, W, D] and a
    PCA picture of F_S (one basis for all views)."""
    views, basis = [], None
    for frame in tqdm(frames, desc="render views", unit="view"):
        out = {k: v.numpy() for k, v in module.render_image(int(frame), scene.image_size, chunk).items()}
        view = {"rgb": out["rgb"], "depth": out["depth"]}
        if "semantic" in out:
            basis = basis or pca_basis(out["semantic"], 20000, 0)
            view["semantic_pca"] = pca_rgb(out["semantic"], basis)
            if prompts is not None:
                view["similarity"] = prompts.classify(out["semantic"])[1]
        if "instance" in out:
            view["instance"] = out["instance"]
        views.append(view)
    return views


def check_finite(views: list[dict], checkpoint: Path) -> None:
    """Refuse rendered features [H, W, C] that hold NaN or inf, before anything is clustered or
    written: a field that diverged, or a damaged checkpoint."""
    for key, what in (("instance", "instance features F_I"), ("similarity", "prompt similarities of F_S")):
        if key not in views[0]:
            continue
        bad = sum(int((~np.isfinite(v[key])).any(-1).sum()) for v in views)
        if bad:
            total = sum(v[key].shape[0] * v[key].shape[1] for v in views)
            raise ValueError(
                f"{checkpoint}: the rendered {what} are NaN or inf at {bad} of {total} pixels "
                f"(the field diverged, or the checkpoint is damaged); nothing was written"
            )


def clusters_of(cfg: DictConfig, path: Path, step: int, features) -> InstanceClusters:
    """The instance clusters of a checkpoint of step `step` for the settings of `cfg` (an eval,
    query or view config): saved at `path`, or fitted on features() [N, D] and saved there."""
    settings = from_mapping(ClusterSettings, cfg.instances, "instances")
    return run_clusters(settings, path, settings.identity(step, cfg.views, cfg.seed), cfg.seed, features)


def labels(cfg: DictConfig, prompts: Prompts | None, similarity, segments, classes: ClassSet) -> PanopticPrediction:
    """`predict_labels` with the evaluation's denoising settings."""
    denoising = from_mapping(Denoising, cfg.denoise, "denoise")
    return predict_labels(prompts, similarity, segments, denoising, classes.void_id, classes.thing_mask)


def segment_views(
    cfg: DictConfig, views: list[dict], prompts: Prompts | None, clusters_path: Path, step: int, classes: ClassSet
):
    """The panoptic prediction of rendered views (`render_views`): instances clustered from their
    F_I (clusters saved at, or reused from, `clusters_path`), classes from the prompt similarities,
    denoised inside the instances. Returns the prediction, the clusters and the leaf of every pixel
    [V, H, W] (None without an instance head)."""
    clusters = leaf = segments = None
    if "instance" in views[0]:
        feats = np.stack([v["instance"] for v in views])  # [V, H, W, D]
        clusters = clusters_of(cfg, clusters_path, step, lambda: feats.reshape(-1, feats.shape[-1]))
        leaf = clusters.assign(feats)
        segments = clusters.segments(leaf, min(cfg.instance_level, clusters.levels - 1))
    similarity = np.stack([v["similarity"] for v in views]) if prompts is not None else None
    return labels(cfg, prompts, similarity, segments, classes), clusters, leaf


def evaluate(cfg: DictConfig) -> dict:
    """Score a trained field (and the 2D teachers) and write metrics.json, metrics.md, panels,
    the hierarchy figure and the panoptic point clouds into the run folder of this stage."""
    out_dir = Path(cfg.output_dir)
    out_dir.mkdir(parents=True, exist_ok=True)  # the point clouds are written before the metrics
    run, train_cfg, scene, module, caches = open_run(cfg)
    step = int(module.steps_trained)
    if scene.semantic is None or scene.instance is None:
        raise ValueError(
            f"scene {scene.name!r} has no ground-truth labels to evaluate against "
            "(pvlff-query and pvlff-view work on it without)"
        )
    if cfg.views not in scene.split:
        raise ValueError(f"views must be one of {sorted(scene.split)}, got {cfg.views!r}")
    frames = scene.split[cfg.views]
    check_views_in_bounds(module, scene, frames)
    alignment = align_if_due(cfg, module, scene, frames)
    prompts = semantic_prompts(cfg, train_cfg, scene)
    views = render_views(module, scene, frames, prompts, cfg.chunk)
    check_finite(views, caches["checkpoint"])
    gt = leave_out_unscored(scene.semantic[frames], scene.instance[frames], prompts, scene.classes.void_id)
    scoring = {
        "min_class_fraction": cfg.min_class_fraction,
        "panoptic_classes": cfg.panoptic_classes,
        "protocol": cfg.protocol,
    }

    clusters_path = clusters_file(caches["checkpoint"])
    pred, clusters, leaf = segment_views(cfg, views, prompts, clusters_path, step, scene.classes)

    metrics = score(pred, *gt, scene.classes, **scoring)
    metrics["reconstruction"] = reconstruction_scores(scene, frames, views)
    metrics["cameras"] = camera_report(module, scene, frames, alignment is not None)
    if alignment is not None:
        metrics["cameras"] |= {k: float(np.median(v)) for k, v in alignment.items()}
    write_cameras(out_dir, train_cfg, scene, module, frames)
    if cfg.points and scene.points is not None:
        metrics["points"] = score_points(cfg, module, scene, prompts, clusters, out_dir)
    teacher_labels = partial(labels, cfg, prompts, classes=scene.classes)
    baseline = teacher_prediction(scene, frames, caches["vl"], caches["instance"], prompts, teacher_labels)
    metrics["baseline_2d"] = score(baseline, *gt, scene.classes, **scoring)
    metrics["settings"] = {
        "run_dir": str(run),
        "checkpoint": str(caches["checkpoint"]),
        "step": step,
        "scene": scene.name,
        "views": cfg.views,
        "num_views": len(frames),
        "prompts": prompts.words if prompts is not None else None,
        "scored_classes": scored_classes(prompts, scene.classes),
        "instances": OmegaConf.to_container(cfg.instances),
        "instance_level": cfg.instance_level,
        "instance_clusters": len(clusters.centres) if clusters is not None else 0,
        "instance_epsilon": clusters.epsilon
        if clusters is not None
        else None,  # the one used (instances.epsilon: tree reads it)
        "instance_segments": int(len(np.unique(pred.segments)))
        if pred.segments is not None
        else 0,  # at the level used
        "denoise": OmegaConf.to_container(cfg.denoise),
        "panoptic_classes": cfg.panoptic_classes,
        "min_class_fraction": cfg.min_class_fraction,
        "protocol": cfg.protocol,
        "train_overrides": train_overrides(run),
    }
    table = metrics_table(metrics)
    per_class = f"Per class, rendered views (PQ^scene unfiltered):\n\n{per_class_table(metrics)}"
    rendering = f"Rendering, {reconstruction_line(metrics['reconstruction'], cfg.views)}."
    (out_dir / "metrics.md").write_text(f"{table}\n\n{per_class}\n\n{rendering}\n")
    print(f"{table}\n{rendering}")
    if cfg.panels:
        write_panels(out_dir, scene, frames, views, pred, clusters, leaf)
    with atomic_file(out_dir / "metrics.json") as tmp:  # last: an evaluation with metrics.json is complete
        tmp.write_text(json.dumps(metrics, indent=1))
    log.info("metrics of %s (%d %s views) in %s", scene.name, len(frames), cfg.views, out_dir / "metrics.md")
    return metrics


def write_cameras(out_dir: Path, train_cfg: DictConfig, scene: Scene, module: PanopticFieldModule, scored) -> None:
    """cameras.json: per frame its pose as handed over and as the field used it (refined, or aligned
    where held out and scored), camera-to-world in OpenCV axes; for a run that refined its cameras,
    the used poses in the capture's own format too: transforms.json for a nerfstudio capture, else
    poses/<id>.txt (4x4 text, the built-in and ScanNet layout)."""
    used = module.corrected_poses().double().cpu().numpy()
    scored = set(np.asarray(scored).tolist())
    record = {
        fid: {"handed": scene.poses[i].tolist(), "used": used[i].tolist(), "scored": i in scored}
        for i, fid in enumerate(scene.frame_ids)
    }
    with atomic_file(out_dir / "cameras.json") as tmp:
        tmp.write_text(json.dumps(record))
    if module.camera.mode == "off":
        return
    reader = train_cfg.data.reader
    if reader._target_.endswith("read_nerfstudio"):
        write_refined_transforms(reader.path, scene, used, out_dir / "transforms.json")
        return
    (out_dir / "poses").mkdir(exist_ok=True)
    for i, fid in enumerate(scene.frame_ids):
        with atomic_file(out_dir / "poses" / f"{fid}.txt") as tmp:
            np.savetxt(tmp, used[i], fmt="%.10f")


def score_points(cfg, module, scene: Scene, prompts: Prompts | None, clusters, out_dir: Path) -> dict:
    """Query the field at the scene's labelled points, score them, and write the panoptic point
    clouds (coloured by class and by instance) as PLY."""
    pts = scene.points
    out = {k: v.numpy() for k, v in module.query_points(torch.from_numpy(pts.xyz).float(), cfg.chunk).items()}
    segments = similarity = None
    if clusters is not None and "instance" in out:
        segments = clusters.segments(clusters.assign(out["instance"]), min(cfg.instance_level, clusters.levels - 1))
    if prompts is not None and "semantic" in out:
        similarity = prompts.classify(out["semantic"])[1]
    classes = scene.classes
    pred = labels(cfg, prompts, similarity, segments, classes)
    label = pred.denoised if pred.denoised is not None else pred.semantic
    pred_sem = label if label is not None else np.full(len(pts.xyz), classes.void_id, np.int64)
    pred_inst = fuse(pred_sem, segments, classes.thing_mask) if segments is not None else np.zeros_like(pred_sem)
    by_class = class_colors(len(classes), classes.void_id)[pred_sem]
    by_instance = instance_colors(segments if segments is not None else pred_inst)
    for name, colours in (("class", by_class), ("instance", by_instance)):
        write_ply(
            out_dir / f"panoptic_points_by_{name}.ply",
            {
                "x": pts.xyz[:, 0],
                "y": pts.xyz[:, 1],
                "z": pts.xyz[:, 2],
                "red": colours[:, 0],
                "green": colours[:, 1],
                "blue": colours[:, 2],
                "semantic": pred_sem.astype(np.int32),
                "instance": pred_inst.astype(np.int32),
            },
        )
    return score(
        pred,
        *leave_out_unscored(pts.semantic, pts.instance, prompts, classes.void_id),
        classes,
        min_class_fraction=cfg.min_class_fraction,
        panoptic_classes=cfg.panoptic_classes,
        protocol=cfg.protocol,
    )
