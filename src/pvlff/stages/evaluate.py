"""The eval stage: load a trained field, render and segment views (and query the scene's points),
score them like the peers, and score the 2D teachers alone as the baseline to beat."""

from __future__ import annotations

import json
import logging
import pickle
from functools import partial
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from data_modules.atomic import atomic_file
from data_modules.classes import ClassSet
from data_modules.frame_store import open_scene
from data_modules.label_colors import class_colors, instance_colors
from data_modules.ply import write_ply
from data_modules.scene import Scene
from data_modules.teacher_cache import scene_fingerprint
from pvlff.inference.clustering import InstanceClusters, TreeEpsilon, fit_clusters
from pvlff.inference.panoptic import Denoising, PanopticPrediction, fuse, predict_labels
from pvlff.inference.prompts import Prompts, leave_out_unscored, prompt_set
from pvlff.inference.reconstruction import reconstruction_scores
from pvlff.inference.scoring import score
from pvlff.inference.teacher_baseline import teacher_prediction
from pvlff.model.build import open_teachers
from pvlff.model.module import PanopticFieldModule
from pvlff.runs import run_folder
from pvlff.viz.evaluation import write_panels
from pvlff.viz.features import pca_basis, pca_rgb
from pvlff.viz.metrics_table import metrics_table, per_class_table, reconstruction_line

log = logging.getLogger(__name__)


class CheckpointError(ValueError):
    """A checkpoint that does not belong to the run's scene or configuration."""


def train_overrides(run: Path) -> list[str] | None:
    """The command-line overrides of a pvlff-train run (what its experiment changed)."""
    path = run / ".hydra" / "overrides.yaml"
    return [str(o) for o in OmegaConf.load(path)] if path.is_file() else None


def load_field(run: Path, checkpoint: str) -> tuple[DictConfig, Scene, PanopticFieldModule, dict]:
    """The run's training config, scene, the module its checkpoint rebuilds, and the teacher caches
    (for the 2D baseline)."""
    train_cfg = OmegaConf.load(run / ".hydra" / "config.yaml")
    ckpt_path = Path(checkpoint) if Path(checkpoint).is_absolute() else run / "checkpoints" / checkpoint
    if not ckpt_path.is_file():
        raise FileNotFoundError(f"{ckpt_path}: no such checkpoint")
    scene: Scene = open_scene(train_cfg.data.reader, train_cfg.data.get("frames"))  # null in runs older than the store
    fingerprint = scene_fingerprint(scene)
    try:
        # tensors and plain values only: a checkpoint from elsewhere cannot run code when loaded
        module = PanopticFieldModule.load_from_checkpoint(ckpt_path, map_location="cpu", weights_only=True)
    except (RuntimeError, KeyError, TypeError, pickle.UnpicklingError) as err:
        raise CheckpointError(f"{ckpt_path}: not a checkpoint of this version of pvlff-train: {err}") from err
    if module.scene_fingerprint != fingerprint:
        raise CheckpointError(f"{ckpt_path}: trained on another scene (or another version of {scene.name!r})")
    module.eval()
    features, masks = open_teachers(train_cfg, scene, fingerprint)
    return train_cfg, scene, module, {"vl": features, "instance": masks, "checkpoint": ckpt_path}


def open_run(cfg: DictConfig) -> tuple[Path, DictConfig, Scene, PanopticFieldModule, dict]:
    """The run of `cfg.run_dir` (a folder, a .ckpt or latest) and `load_field` of its checkpoint."""
    run = run_folder(cfg.run_dir, Path(cfg.train_dir))
    checkpoint = str(Path(cfg.run_dir).resolve()) if cfg.run_dir.endswith(".ckpt") else cfg.checkpoint
    return (run, *load_field(run, checkpoint))


def check_views_in_bounds(module: PanopticFieldModule, scene: Scene, frames: np.ndarray) -> None:
    centres = module.cube.to_unit(torch.from_numpy(scene.poses[frames, :3, 3]).float())
    outside = ((centres < 0) | (centres > 1)).any(-1).numpy()
    if outside.any():
        names = [scene.frame_ids[i] for i in frames[outside]]
        raise ValueError(f"views {names} of {scene.name!r} lie outside the scene bounds of the field")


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


def cluster_settings(cfg: DictConfig, step: int) -> dict:
    """What saved clusters must have been fitted with to be reused (the instances settings, the
    views, the checkpoint step and the seed)."""
    c = cfg.instances
    return {
        "step": step,
        "views": cfg.views,
        "sample": int(c.sample),
        "min_cluster_size": int(c.min_cluster_size),
        "min_samples": int(c.min_samples),
        "selection": str(c.selection),
        "epsilon": c.epsilon if c.epsilon == "tree" else float(c.epsilon),
        "epsilon_quantile": float(c.epsilon_quantile),
        "seed": int(cfg.seed),
    }


def saved_clusters(cfg: DictConfig, path: Path, step: int) -> InstanceClusters | None:
    """The clusters at `path` where they were fitted with these settings (and refit is off)."""
    return None if cfg.instances.refit else InstanceClusters.load(path, cluster_settings(cfg, step))


def cluster_instances(cfg: DictConfig, features: np.ndarray, path: Path, step: int) -> InstanceClusters:
    """HDBSCAN clusters of a random subsample of unit features [N, D], reused from `path` when
    it holds clusters of the same checkpoint step and settings."""
    c, settings = cfg.instances, cluster_settings(cfg, step)
    saved = saved_clusters(cfg, path, step)
    if saved is not None:
        log.info("instance clusters reused from %s", path)
        return saved
    rng = np.random.default_rng(cfg.seed)
    sample = features[rng.choice(len(features), min(len(features), c.sample), replace=False)]
    epsilon = TreeEpsilon(float(c.epsilon_quantile)) if c.epsilon == "tree" else float(c.epsilon)
    clusters = fit_clusters(sample, c.min_cluster_size, c.min_samples, c.selection, epsilon, settings)
    clusters.save(path)
    log.info(
        "%d instance clusters (%d levels, selection epsilon %.4f) from %d features -> %s",
        len(clusters.centres),
        clusters.levels,
        clusters.epsilon,
        len(sample),
        path,
    )
    return clusters


def labels(cfg: DictConfig, prompts: Prompts | None, similarity, segments, classes: ClassSet) -> PanopticPrediction:
    """`predict_labels` with the evaluation's denoising settings."""
    denoising = Denoising(
        cfg.denoise, cfg.denoise_scope, cfg.denoise_min_share, cfg.denoise_stuff_margin, cfg.denoise_stuff_margin_unit
    )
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
        clusters = cluster_instances(cfg, feats.reshape(-1, feats.shape[-1]), clusters_path, step)
        leaf = clusters.assign(feats)
        segments = clusters.segments(leaf, min(cfg.instances.level, clusters.levels - 1))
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
    prompts = semantic_prompts(cfg, train_cfg, scene)
    views = render_views(module, scene, frames, prompts, cfg.chunk)
    check_finite(views, caches["checkpoint"])
    gt = leave_out_unscored(scene.semantic[frames], scene.instance[frames], prompts, scene.classes.void_id)
    scoring = {
        "min_class_fraction": cfg.min_class_fraction,
        "panoptic_classes": cfg.panoptic_classes,
        "protocol": cfg.protocol,
    }

    clusters_path = caches["checkpoint"].with_suffix(".clusters.npz")
    pred, clusters, leaf = segment_views(cfg, views, prompts, clusters_path, step, scene.classes)

    metrics = score(pred, *gt, scene.classes, **scoring)
    metrics["reconstruction"] = reconstruction_scores(scene, frames, views)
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
        "instance_clusters": len(clusters.centres) if clusters is not None else 0,
        "instance_epsilon": clusters.epsilon
        if clusters is not None
        else None,  # the one used (instances.epsilon: tree reads it)
        "instance_segments": int(len(np.unique(pred.segments)))
        if pred.segments is not None
        else 0,  # at the level used
        "denoise": cfg.denoise,
        "denoise_scope": cfg.denoise_scope,
        "denoise_min_share": cfg.denoise_min_share,
        "denoise_stuff_margin": cfg.denoise_stuff_margin,
        "denoise_stuff_margin_unit": cfg.denoise_stuff_margin_unit,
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


def score_points(cfg, module, scene: Scene, prompts: Prompts | None, clusters, out_dir: Path) -> dict:
    """Query the field at the scene's labelled points, score them, and write the panoptic point
    clouds (coloured by class and by instance) as PLY."""
    pts = scene.points
    out = {k: v.numpy() for k, v in module.query_points(torch.from_numpy(pts.xyz).float(), cfg.chunk).items()}
    segments = similarity = None
    if clusters is not None and "instance" in out:
        segments = clusters.segments(clusters.assign(out["instance"]), min(cfg.instances.level, clusters.levels - 1))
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
