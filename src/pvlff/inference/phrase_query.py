"""Where phrases apply in a trained field: per phrase, relevancy pictures of chosen views, the
scene points that match (PLY) and the instances that match, at the hierarchy level that fits
the phrase (JSON)."""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from data_modules.atomic import atomic_file
from data_modules.camera import project
from data_modules.classes import ClassSet
from data_modules.label_colors import instance_colors
from data_modules.ply import write_ply
from data_modules.point_fusion import fuse_labelled_frames
from data_modules.scene import Scene
from pvlff.inference.camera_alignment import align_if_due
from pvlff.inference.clustering import InstanceClusters, clusters_file
from pvlff.inference.evaluation import clusters_of, render_views
from pvlff.inference.prompts import prompt_set
from pvlff.inference.relevancy import (
    LevelMatch,
    PhraseRule,
    attribute_variants,
    best_level,
    match_levels,
    relevancy_scale,
    text_spread,
)
from pvlff.inference.trained_run import check_views_in_bounds, open_run
from pvlff.model.module import PanopticFieldModule
from pvlff.teachers.base import NoTextEncoderError
from pvlff.viz.figure import Picture, picture_grid, save_figure

log = logging.getLogger(__name__)


def check_phrases(phrases, limit: int) -> list[str]:
    """The phrases of the command line, refused when empty, blank, repeated (also up to case and
    punctuation, which their folders drop) or too many."""
    words = [str(p).strip() for p in ([phrases] if isinstance(phrases, str) else list(phrases))]
    if not words:
        raise ValueError("phrases: give at least one phrase, e.g. phrases='[sofa,\"the rug\"]'")
    if not all(words):
        raise ValueError(f"phrases: an empty phrase in {list(phrases)}")
    if len(words) > limit:
        raise ValueError(f"phrases: {len(words)} phrases, more than max_phrases={limit}")
    if len(set(words)) != len(words):
        raise ValueError(f"phrases: repeated phrases in {words}")
    if len({slug(w) for w in words}) != len(words):  # one output folder a phrase
        raise ValueError(f"phrases: {words} would share an output folder ({[slug(w) for w in words]})")
    return words


def text_teacher(train_cfg: DictConfig, run: Path):
    """The run's semantic teacher, refused unless it has a text side."""
    vl = train_cfg.teacher.get("vl")
    teacher = instantiate(vl) if vl is not None else None
    if teacher is None or not teacher.has_text:
        name = "none" if teacher is None else repr(teacher.name)
        raise NoTextEncoderError(
            f"{run}: its semantic teacher ({name}) has no text side, so phrases cannot be asked of it; "
            "query a run trained with a vision-language teacher (teacher/vl=lseg, openclip or the simulated lseg)"
        )
    return teacher


def embed(teacher, words: list[str]) -> np.ndarray:
    """Unit embeddings [P, C] of `words` through the teacher's text side."""
    if not words:
        return np.zeros((0, teacher.dim), np.float32)
    emb = np.asarray(teacher.encode_text(words), np.float32)
    return emb / np.maximum(np.linalg.norm(emb, axis=1, keepdims=True), 1e-12)


def attribute_groups(relevancy_cfg: DictConfig) -> dict[str, list[str]]:
    """`relevancy.attributes` as plain lists of lower-case words."""
    return {k: [str(w).lower() for w in v] for k, v in relevancy_cfg.attributes.items()}


def embed_variants(teacher, relevancy_cfg: DictConfig, phrase: str) -> np.ndarray:
    """[V, C] unit embeddings of a phrase's attribute variants (V = 0 without them, or with
    `relevancy.attribute_contrast` off)."""
    words = attribute_variants(phrase, attribute_groups(relevancy_cfg)) if relevancy_cfg.attribute_contrast else []
    return embed(teacher, words)


RULES = ("lerf", "vocabulary")


def check_rule(rule) -> None:
    if rule not in RULES:
        raise ValueError(f"relevancy.rule must be one of {', '.join(RULES)}, got {rule!r}")


def phrase_rule(relevancy_cfg: DictConfig, teacher, classes: ClassSet, features: np.ndarray) -> PhraseRule:
    """`relevancy` of conf/query.yaml as a rule, its scale read from the points' features [N, C]."""
    negatives = embed(teacher, list(relevancy_cfg.negatives))
    check_rule(relevancy_cfg.rule)
    vocabulary, meanings, spread = None, None, 1.0
    if relevancy_cfg.rule == "vocabulary":
        v = relevancy_cfg.vocabulary
        prompts = prompt_set(v.source, classes, v.file, list(v.words), None, v.max).encode(teacher)
        vocabulary, meanings, spread = prompts.embeddings, prompts.meanings, text_spread(prompts.embeddings)
    return PhraseRule(
        negatives=negatives,
        temperature=float(relevancy_cfg.temperature),
        scale=relevancy_scale(relevancy_cfg.scale, features, negatives),
        threshold=float(relevancy_cfg.threshold),
        vocabulary=vocabulary,
        meanings=meanings,
        own_margin=float(relevancy_cfg.vocabulary.own_margin),
        gate_margin=float(relevancy_cfg.vocabulary.gate_margin),
        spread=spread,
    )


def scene_points(scene: Scene, voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The points to query, xyz [N, 3] and rgb [N, 3] uint8: the scene's labelled point cloud, or
    its depth fused at `voxel_m`, or (a capture without depth) its sparse points, grey."""
    if scene.points is not None:
        return scene.points.xyz, scene.points.rgb
    if not scene.depth.any() and scene.sparse_points is not None:
        return scene.sparse_points, np.full(scene.sparse_points.shape, 128, np.uint8)
    none = np.zeros(scene.depth.shape, np.int64)
    fused = fuse_labelled_frames(
        scene.depth, scene.rgb, none, none, scene.intrinsics, scene.ray_transform, scene.poses, voxel_m
    )
    return fused.xyz, fused.rgb


def visible_points(xyz: np.ndarray, scene: Scene, frames: np.ndarray, tolerance_m: float) -> np.ndarray:
    """How many of the points [N, 3] each frame sees [F]: inside its image and within
    `tolerance_m` of its depth (not hidden behind a surface)."""
    h, w = scene.image_size
    counts = []
    for f in frames:
        uv, z = project(xyz, scene.intrinsics, scene.ray_transform, scene.poses[f])
        inside = (z > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        col, row = uv[inside].astype(np.int64).T
        counts.append(int((np.abs(scene.depth[f][row, col] - z[inside]) < tolerance_m).sum()))
    return np.array(counts, dtype=np.int64)


def picture_frames(cfg: DictConfig, scene: Scene, matching_xyz: np.ndarray) -> list[int]:
    """Frame indices to picture: the named frame ids, or the `count` views that see most of the
    matching points (the first views where none does)."""
    if cfg.pictures.frames:
        unknown = [f for f in cfg.pictures.frames if str(f) not in scene.frame_ids]
        if unknown:
            raise ValueError(
                f"pictures.frames: {unknown} are not frame ids of {scene.name!r} (e.g. {scene.frame_ids[0]!r})"
            )
        return [scene.frame_ids.index(str(f)) for f in cfg.pictures.frames]
    frames = scene.split[cfg.views]
    seen = visible_points(matching_xyz, scene, frames, cfg.pictures.depth_tolerance_m)
    order = np.argsort(-seen, kind="stable")[: cfg.pictures.count]
    return sorted(int(frames[i]) for i in order)


def slug(phrase: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", phrase.lower()).strip("_") or "phrase"


def check_level(level) -> None:
    if level != "auto" and (not isinstance(level, int) or level < 0):
        raise ValueError(f"match.level must be auto or a level >= 0, got {level!r}")


def chosen_match(cfg: DictConfig, matches: list[LevelMatch]) -> LevelMatch:
    """The level of `match.level`: the best one (auto) or the one named (clamped to the tree)."""
    if cfg.match.level == "auto":
        return best_level(matches)
    return matches[min(cfg.match.level, len(matches) - 1)]


def instance_records(match: LevelMatch, segments: np.ndarray, xyz: np.ndarray, relevant: np.ndarray) -> list[dict]:
    """Per matched segment: id, its points, how many match, and the 3D box (min, max corners) of
    those (a segment also holds stray points elsewhere, which would stretch a box of all)."""
    records = []
    for sid in match.segments:
        inside = segments == sid
        hits = xyz[inside & relevant]
        records.append(
            {
                "id": sid,
                "points": int(inside.sum()),
                "points_matching": len(hits),
                "bbox_min": hits.min(0).round(4).tolist(),
                "bbox_max": hits.max(0).round(4).tolist(),
            }
        )
    return records


def heat_over(rgb: np.ndarray, rel: np.ndarray, threshold: float) -> np.ndarray:
    """[H, W, 3] uint8: the image in grey, turbo heat where the relevancy [H, W] reaches `threshold`."""
    from matplotlib import colormaps

    grey = np.repeat(rgb.mean(-1, keepdims=True), 3, -1)
    heat = colormaps["turbo"](np.clip((rel - threshold) / max(1 - threshold, 1e-6), 0, 1))[..., :3] * 255
    out = np.where((rel >= threshold)[..., None], 0.35 * grey + 0.65 * heat, 0.6 * grey)
    return out.round().astype(np.uint8)


def phrase_picture(path: Path, phrase: str, views: list[dict], rels: list, match: LevelMatch, threshold: float) -> None:
    """One row per pictured view: the rendered image, its relevancy [H, W] heat map, the matched instances."""
    rows = []
    for v, rel in zip(views, rels, strict=True):
        rgb = (np.clip(v["rgb"], 0, 1) * 255).round().astype(np.uint8)
        picked = np.where(np.isin(v["segments"][match.level], match.segments), v["segments"][match.level], 0)
        painted = np.where((picked > 0)[..., None], 0.4 * rgb + 0.6 * instance_colors(picked), 0.5 * rgb)
        rows.append(
            [
                Picture(rgb, f"view {v['frame_id']}"),
                Picture(heat_over(rgb, rel, threshold), f"relevancy >= {threshold}"),
                Picture(painted.round().astype(np.uint8), f"{len(match.segments)} instances, level {match.level}"),
            ]
        )
    save_figure(picture_grid(rows, f"pvlff-query: {phrase!r}"), path)


def query(cfg: DictConfig) -> dict:
    """Answer every phrase; write query.json, <phrase>/points.ply and <phrase>/relevancy.png into
    the output folder, and return what query.json holds."""
    words = check_phrases(cfg.phrases, cfg.max_phrases)
    check_level(cfg.match.level)  # before minutes of loading
    check_rule(cfg.relevancy.rule)
    out_dir = Path(cfg.output_dir)
    run, train_cfg, scene, module, caches = open_run(cfg)
    teacher = text_teacher(train_cfg, run)
    queries = embed(teacher, words)
    if cfg.views not in scene.split:
        raise ValueError(f"views must be one of {sorted(scene.split)}, got {cfg.views!r}")
    check_views_in_bounds(module, scene, scene.split[cfg.views])

    xyz, rgb = scene_points(scene, cfg.points_voxel_m)
    with torch.no_grad():
        at_points = {k: v.numpy() for k, v in module.query_points(torch.from_numpy(xyz).float(), cfg.chunk).items()}
    for head, why in (("semantic", "teacher/vl=none"), ("instance", "instance_feature=false")):
        if head not in at_points:
            raise ValueError(f"{caches['checkpoint']}: the field has no {head} head (its run: {why})")
    clusters = instance_clusters(cfg, module, scene, caches["checkpoint"])
    rendered: dict[int, dict] = {}  # frame -> its rendering, shared by the phrases that picture it
    point_levels = by_level(clusters, clusters.assign(at_points["instance"]))  # [L, N]

    class_set = scene.classes or ClassSet.from_config(train_cfg.classes)  # a capture without labels: the run's set
    rule = phrase_rule(cfg.relevancy, teacher, class_set, at_points["semantic"])  # the points' scale, for views too
    answers = {}
    aligned: set[int] = set()  # held-out cameras aligned so far (pvlff.inference.camera_alignment)
    for word, q in zip(words, queries, strict=True):
        variants = embed_variants(teacher, cfg.relevancy, word)
        rel, threshold = rule(at_points["semantic"], q, variants)
        relevant = rel >= threshold
        matches = match_levels(point_levels, relevant, cfg.match.min_share)
        match = chosen_match(cfg, matches)
        folder = out_dir / slug(word)
        folder.mkdir(parents=True, exist_ok=True)
        write_ply(folder / "points.ply", point_vertices(xyz[relevant], rgb[relevant], rel[relevant]))
        pictured = picture_frames(cfg, scene, xyz[relevant])
        held_out = sorted(set(pictured) & set(scene.split["test"].tolist()) - aligned)
        if held_out and align_if_due(cfg, module, scene, np.array(held_out)) is not None:  # as pvlff-eval scores them
            aligned.update(held_out)
        views = [rendered_view(module, scene, clusters, f, cfg.chunk, rendered) for f in pictured]
        if views:  # pictures.count 0: none
            rels = [rule(v["semantic"], q, variants)[0] for v in views]
            phrase_picture(folder / "relevancy.png", word, views, rels, match, threshold)
        answers[word] = {
            "points_matching": int(relevant.sum()),
            "threshold": threshold,
            "points": len(xyz),
            "level": match.level,
            "levels": [{"level": m.level, "instances": len(m.segments), "iou": round(m.iou, 4)} for m in matches],
            "instances": instance_records(match, point_levels[match.level], xyz, relevant),
            "files": {"points": str(folder / "points.ply"), "picture": str(folder / "relevancy.png")},
        }
        log.info(
            "%r: %d of %d points, %d instances at level %d",
            word,
            relevant.sum(),
            len(xyz),
            len(match.segments),
            match.level,
        )
    result = {
        "run_dir": str(run),
        "checkpoint": str(caches["checkpoint"]),
        "relevancy": {**OmegaConf.to_container(cfg.relevancy, resolve=True), "scale_value": rule.scale},
        "match": {"level": cfg.match.level, "min_share": cfg.match.min_share},
        "phrases": answers,
    }
    with atomic_file(out_dir / "query.json") as tmp:  # last: a query with query.json is complete
        tmp.write_text(json.dumps(result, indent=1))
    return result


def instance_clusters(cfg: DictConfig, module: PanopticFieldModule, scene: Scene, checkpoint: Path) -> InstanceClusters:
    """The run's instance clusters: those pvlff-eval saved with the same settings, or fitted anew
    from the rendered F_I of the views (and saved for the next query or evaluation)."""

    def rendered_features() -> np.ndarray:  # [V * H * W, D]
        views = render_views(module, scene, scene.split[cfg.views], None, cfg.chunk)
        return np.stack([v["instance"] for v in views]).reshape(-1, module.field.instance_dim)

    return clusters_of(cfg, clusters_file(checkpoint), int(module.steps_trained), rendered_features)


def by_level(clusters: InstanceClusters, leaf: np.ndarray) -> np.ndarray:
    """Segment ids [L, ...] of leaf ids [...] at every level of the hierarchy."""
    return np.stack([clusters.segments(leaf, level) for level in range(clusters.levels)])


def rendered_view(
    module: PanopticFieldModule, scene: Scene, clusters: InstanceClusters, frame: int, chunk: int, cache: dict
) -> dict:
    """A view rendered once: rgb, semantic features, segments at every level [L, H, W]."""
    if frame not in cache:
        with torch.no_grad():
            out = {k: v.numpy() for k, v in module.render_image(frame, scene.image_size, chunk).items()}
        segments = by_level(clusters, clusters.assign(out["instance"]))
        cache[frame] = {
            "frame_id": scene.frame_ids[frame],
            "rgb": out["rgb"],
            "semantic": out["semantic"],
            "segments": segments,
        }
    return cache[frame]


def point_vertices(xyz: np.ndarray, rgb: np.ndarray, rel: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "x": xyz[:, 0],
        "y": xyz[:, 1],
        "z": xyz[:, 2],
        "red": rgb[:, 0],
        "green": rgb[:, 1],
        "blue": rgb[:, 2],
        "relevancy": rel.astype(np.float32),
    }
