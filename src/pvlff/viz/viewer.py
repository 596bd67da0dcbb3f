"""A web viewer (viser, localhost) of a trained field's map. The scene's points coloured by RGB,
class, instance or a typed phrase's relevancy; click a point to pick its instance; the
hierarchy level as a slider."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from omegaconf import DictConfig

from data_modules.classes import ClassSet
from data_modules.label_colors import class_colors, instance_colors
from pvlff.inference.phrase_query import (
    by_level,
    embed,
    embed_variants,
    instance_clusters,
    phrase_rule,
    scene_points,
    text_teacher,
)
from pvlff.inference.prompts import prompt_set
from pvlff.inference.trained_run import open_run
from pvlff.teachers.base import NoTextEncoderError

log = logging.getLogger(__name__)

LOOPBACK = ("127.0.0.1", "localhost", "::1")
MODES = ("rgb", "class", "instance", "relevancy")


@dataclass
class PointMap:
    """What the viewer shows of every point [N] of the scene."""

    xyz: np.ndarray  # [N, 3] float32
    rgb: np.ndarray  # [N, 3] uint8
    semantic: np.ndarray | None  # [N, C] F_S at the points; None: a run whose teacher has no text side
    classes: np.ndarray | None  # [N] scene class of the top prompt (None with semantic)
    class_palette: np.ndarray  # [K, 3] uint8
    segments: np.ndarray  # [L, N] instance ids at every level

    @property
    def modes(self) -> tuple[str, ...]:
        """The colour modes this map has: class and relevancy need a text side."""
        return MODES if self.classes is not None else ("rgb", "instance")

    def colours(
        self, mode: str, level: int, rel: np.ndarray | None, threshold: float, picked: int | None
    ) -> np.ndarray:
        """[N, 3] uint8 colours of the points; the picked instance (at `level`) stays bright, the rest dims."""
        if mode not in self.modes:
            raise ValueError(f"colour mode must be one of {self.modes}, got {mode!r}")
        if mode == "rgb":
            out = self.rgb.astype(np.float64)
        elif mode == "class":
            out = self.class_palette[self.classes].astype(np.float64)
        elif mode == "instance":
            out = instance_colors(self.segments[level]).astype(np.float64)
        else:
            out = relevancy_colours(self.rgb, rel, threshold)
        if picked is not None:
            out[self.segments[level] != picked] *= 0.3
        return out.round().astype(np.uint8)

    def pick(self, origin: np.ndarray, direction: np.ndarray, radius: float) -> int | None:
        """The point nearest the camera among those within `radius` of the ray (None: none is)."""
        d = direction / np.linalg.norm(direction)
        rel = self.xyz - origin
        along = rel @ d
        off = np.linalg.norm(rel - along[:, None] * d, axis=1)
        near = np.flatnonzero((off < radius) & (along > 0))
        return int(near[np.argmin(along[near])]) if len(near) else None


def framing(
    matched: np.ndarray, lo: np.ndarray, hi: np.ndarray, up: np.ndarray, fov: float, margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """A camera (position [3], look-at [3]) that frames the matched points [M, 3] (M > 0): looking
    at their middle from the room's middle side, a little from above, far enough that their extent
    fills the view's vertical field `fov` (radians) `margin` times over, and kept inside the
    points' bounds lo, hi [3] (a room's walls)."""
    centre = (matched.min(0) + matched.max(0)) / 2
    radius = max(float(np.linalg.norm(matched.max(0) - matched.min(0))) / 2, 0.1)
    middle = (lo + hi) / 2
    up = up / np.linalg.norm(up)
    towards = middle - centre
    towards -= (towards @ up) * up  # across the room, then raised by 30 degrees
    towards = towards / n if (n := np.linalg.norm(towards)) > 1e-6 else np.cross(up, [1.0, 0.0, 0.0])
    towards = np.cos(np.pi / 6) * towards + np.sin(np.pi / 6) * up
    distance = margin * radius / np.tan(fov / 2)
    inset = 0.02 * (hi - lo)
    position = np.clip(centre + distance * towards, lo + inset, hi - inset)
    if np.linalg.norm(position - centre) < 1e-3:  # matched points around the middle of a clipped box
        position = np.clip(centre + radius * towards, lo + inset, hi - inset)
    return position, centre


def relevancy_colours(rgb: np.ndarray, rel: np.ndarray | None, threshold: float) -> np.ndarray:
    """Grey points, red where the relevancy reaches the threshold (no query: the image colours)."""
    if rel is None:
        return rgb.astype(np.float64)
    out = np.repeat(rgb.mean(-1, keepdims=True), 3, -1) * 0.6
    out[rel >= threshold] = [255.0, 40.0, 20.0]
    return out


def check_host(host: str, allow_remote: bool) -> None:
    """Only loopback unless told: a viewer on another interface shows the map to the network."""
    if host not in LOOPBACK and not allow_remote:
        raise ValueError(
            f"host={host!r}: pvlff-view binds loopback only ({', '.join(LOOPBACK)}); "
            "set allow_remote=true to serve the map to other machines"
        )


PhraseRelevancy = Callable[[str], tuple[np.ndarray, float]]


def point_map(cfg: DictConfig) -> tuple[PointMap, PhraseRelevancy | None, tuple[str, ...]]:
    """The scene's points as the trained field sees them, a function phrase -> its relevancy [N] and
    the value at which a point matches (None: the run's teacher has no text side, so the map shows
    colours and instances only), and the class names."""
    run, train_cfg, scene, module, caches = open_run(cfg)
    try:
        teacher = text_teacher(train_cfg, run)  # loaded once: every typed phrase goes through it
    except NoTextEncoderError as err:
        log.info("%s: the viewer shows colours and instances only", err)
        teacher = None
    xyz, rgb = scene_points(scene, cfg.points_voxel_m)
    if len(xyz) > cfg.max_points:  # the browser draws every point it is sent
        keep = np.sort(np.random.default_rng(cfg.seed).choice(len(xyz), cfg.max_points, replace=False))
        xyz, rgb = xyz[keep], rgb[keep]
    with torch.no_grad():
        at = {k: v.numpy() for k, v in module.query_points(torch.from_numpy(xyz).float(), cfg.chunk).items()}
    clusters = instance_clusters(cfg, module, scene, caches["checkpoint"])
    class_set = scene.classes or ClassSet.from_config(train_cfg.classes)  # a capture without labels: the run's set
    semantic = at["semantic"] if teacher is not None else None
    classes = None
    if semantic is not None:
        names = prompt_set("classes", class_set, None, [], None, len(class_set)).encode(teacher)
        classes = names.class_ids[names.classify(semantic)[0]]  # the class names as prompts
    points = PointMap(
        xyz=xyz.astype(np.float32),
        rgb=rgb,
        semantic=semantic,
        classes=classes,
        class_palette=class_colors(len(class_set), class_set.void_id),
        segments=by_level(clusters, clusters.assign(at["instance"])),
    )

    if semantic is None:
        return points, None, class_set.names
    rule = phrase_rule(cfg.relevancy, teacher, class_set, semantic)

    def phrase_relevancy(phrase: str) -> tuple[np.ndarray, float]:
        return rule(semantic, embed(teacher, [phrase])[0], embed_variants(teacher, cfg.relevancy, phrase))

    return points, phrase_relevancy, class_set.names


def view(cfg: DictConfig) -> None:
    """Serve the viewer until interrupted (or for `serve_seconds`)."""
    check_host(cfg.host, cfg.allow_remote)
    import viser

    points, phrase_relevancy, class_names = point_map(cfg)
    server = viser.ViserServer(host=cfg.host, port=cfg.port, label="pvlff")
    lo, hi = points.xyz.min(0), points.xyz.max(0)
    server.initial_camera.up = tuple(cfg.camera.up)
    server.initial_camera.look_at = tuple((lo + hi) / 2)
    server.initial_camera.position = tuple((lo + hi) / 2 + (hi - lo) * np.asarray(cfg.camera.offset))
    state = {"rel": None, "threshold": 0.5, "picked": None}
    cloud = server.scene.add_point_cloud("/points", points.xyz, points.rgb, point_size=cfg.point_size)
    mode = server.gui.add_dropdown("Colour by", points.modes, initial_value="rgb")
    query_box = server.gui.add_text("Query", initial_value="", disabled=phrase_relevancy is None)
    level = server.gui.add_slider("Level", min=0, max=max(len(points.segments) - 1, 1), step=1, initial_value=0)
    info = server.gui.add_markdown(
        "Type a phrase, or click a point to pick its instance."
        if phrase_relevancy is not None
        else "Click a point to pick its instance (this run's teacher has no text side: no phrases)."
    )

    def redraw() -> None:
        lv = min(int(level.value), len(points.segments) - 1)
        cloud.colors = points.colours(mode.value, lv, state["rel"], state["threshold"], state["picked"])

    @query_box.on_update
    def _(event) -> None:
        phrase = query_box.value.strip()
        if phrase_relevancy is None:
            return
        state["rel"], state["threshold"] = phrase_relevancy(phrase) if phrase else (None, 0.5)
        if phrase:
            matched = state["rel"] >= state["threshold"]
            hits = int(matched.sum())
            info.content = f"**{phrase}**: {hits} of {len(points.xyz)} points match"
            log.info("query %r: %d of %d points match", phrase, hits, len(points.xyz))
            mode.value = "relevancy"  # redraws through the mode's callback
            if hits and cfg.camera.frame_matches and event.client is not None:  # turn to what matched
                camera = event.client.camera
                position, look_at = framing(
                    points.xyz[matched], lo, hi, np.asarray(cfg.camera.up, float), camera.fov, cfg.camera.frame_margin
                )
                with event.client.atomic():
                    camera.position, camera.look_at = position, look_at
                log.info("camera at %s looking at %s", np.round(position, 2).tolist(), np.round(look_at, 2).tolist())
        redraw()

    @server.scene.on_click()
    def _(event) -> None:
        hit = points.pick(np.array(event.ray_origin), np.array(event.ray_direction), cfg.pick_radius_m)
        lv = min(int(level.value), len(points.segments) - 1)
        state["picked"] = None if hit is None else int(points.segments[lv, hit])
        if hit is not None:
            members = int((points.segments[lv] == state["picked"]).sum())
            name = class_names[points.classes[hit]] if points.classes is not None else "no class (no text side)"
            info.content = f"instance {state['picked']} at level {lv}: {members} points, {name}"
            log.info("picked instance %d at level %d (%d points, %s)", state["picked"], lv, members, name)
        redraw()

    mode.on_update(lambda _e: redraw())
    level.on_update(lambda _e: redraw())
    log.info(
        "pvlff-view serving %d points at http://%s:%d (Ctrl-C stops it)", len(points.xyz), cfg.host, server.get_port()
    )
    try:
        deadline = None if cfg.serve_seconds is None else time.monotonic() + cfg.serve_seconds
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
