"""Pictures of an evaluation: a panel per view, and the instance hierarchy (HDBSCAN's cluster
tree with its nodes coloured as the segments they make, and one view at three levels)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from data_modules.label_colors import class_colors, instance_colors
from data_modules.scene import Scene
from pvlff.inference.clustering import InstanceClusters
from pvlff.inference.panoptic import PanopticPrediction, fuse
from pvlff.viz.features import pca_basis, pca_rgb
from pvlff.viz.figure import Picture, picture_grid, save_figure


def boundaries(ids: np.ndarray) -> np.ndarray:
    """[H, W] bool: pixels whose right or lower neighbour has another id."""
    edge = np.zeros(ids.shape, bool)
    edge[:, :-1] |= ids[:, 1:] != ids[:, :-1]
    edge[:-1] |= ids[1:] != ids[:-1]
    return edge


def panoptic_overlay(rgb: np.ndarray, semantic: np.ndarray, instance: np.ndarray, colours: np.ndarray) -> np.ndarray:
    """[H, W, 3] uint8: class colours over the image, segment outlines in white."""
    paint = colours[np.clip(semantic, 0, len(colours) - 1)]
    out = (0.45 * rgb + 0.55 * paint).round().astype(np.uint8)
    out[boundaries(semantic * 100003 + instance)] = 255
    return out


def class_picture(semantic: np.ndarray, num_classes: int, void_id: int) -> np.ndarray:
    return class_colors(num_classes, void_id)[np.clip(semantic, 0, num_classes - 1)]


def write_panels(
    out_dir: Path,
    scene: Scene,
    frames: np.ndarray,
    views: list[dict],
    pred: PanopticPrediction,
    clusters: InstanceClusters | None,
    leaf: np.ndarray | None,
) -> None:
    """A panel per evaluated view in out_dir/panels/ (RGB, classes raw and denoised, instances,
    the panoptic overlay, PCA of F_S and F_I), and the hierarchy figure of the first view."""
    classes = scene.classes
    n, void = len(classes), classes.void_id
    for i, frame in enumerate(tqdm(frames, desc="panels", unit="view")):
        v = views[i]
        row = [Picture(scene.rgb[frame], "ground truth"), Picture(np.clip(v["rgb"], 0, 1), "rendered")]
        row.append(Picture(class_picture(scene.semantic[frame], n, void), "GT classes"))
        if pred.semantic is not None:
            row.append(Picture(class_picture(pred.semantic[i], n, void), "classes"))
        if pred.denoised is not None:
            row.append(Picture(class_picture(pred.denoised[i], n, void), "denoised"))
        if pred.segments is not None:
            segments = pred.segments[i]
            row.append(Picture(instance_colors(segments), "instances"))
            sem = pred.denoised[i] if pred.denoised is not None else np.full(segments.shape, void)
            pan = fuse(sem, segments, classes.thing_mask)
            row.append(Picture(panoptic_overlay(scene.rgb[frame], sem, pan, class_colors(n, void)), "panoptic"))
        if "semantic_pca" in v:
            row.append(Picture(v["semantic_pca"], "PCA of F_S"))
        if "instance" in v:
            row.append(Picture(pca_rgb(v["instance"], pca_basis(v["instance"], 20000, 0)), "PCA of F_I"))
        fig = picture_grid([row], f"{scene.name} view {scene.frame_ids[frame]}")
        save_figure(fig, out_dir / "panels" / f"{scene.frame_ids[frame]}.png")
    if clusters is not None:
        hierarchy_figure(
            out_dir / "hierarchy.png", clusters, scene.rgb[frames[0]], leaf[0], f"{scene.name}: instance hierarchy"
        )


def hierarchy_figure(path: Path, clusters: InstanceClusters, rgb: np.ndarray, leaf_ids: np.ndarray, title: str) -> None:
    """The cluster tree (x: leaves in tree order, y: HDBSCAN lambda at each node's birth, marker
    size: points in the node, colour: the node's segment colour) beside one view segmented at
    the finest level, a middle level and the coarsest level."""
    levels = sorted({0, (clusters.levels - 1) // 2, clusters.levels - 1})
    fig = plt.figure(figsize=(4.2 + 2.6 * len(levels), 3.4))
    grid = fig.add_gridspec(1, 1 + len(levels), width_ratios=[1.6] + [1] * len(levels))
    tree = fig.add_subplot(grid[0])
    children = {node: [] for node in range(len(clusters.parent))}
    for node, parent in enumerate(clusters.parent):
        if parent >= 0:
            children[int(parent)].append(node)
    x = np.zeros(len(clusters.parent))
    order = []

    def place(node: int) -> float:  # leaves left to right in depth-first order, parents centred
        if not children[node]:
            order.append(node)
            x[node] = len(order) - 1
        else:
            x[node] = np.mean([place(c) for c in children[node]])
        return x[node]

    place(0)
    y = clusters.birth
    for node, parent in enumerate(clusters.parent):
        if parent >= 0:
            tree.plot([x[parent], x[node], x[node]], [y[parent], y[parent], y[node]], color="0.6", lw=0.8, zorder=1)
    colours = instance_colors(np.arange(len(clusters.parent)) + 1) / 255.0
    sizes = 12 + 140 * np.sqrt(clusters.size / clusters.size.max())
    tree.scatter(x, y, s=sizes, c=colours, edgecolors="k", linewidths=0.4, zorder=2)
    tree.invert_yaxis()
    tree.set_xticks([])
    tree.set_ylabel("HDBSCAN lambda at birth (1 / distance)", fontsize=8)
    tree.set_title(f"cluster tree: {len(clusters.leaf_node)} leaves, {clusters.levels} levels", fontsize=9)
    for i, level in enumerate(levels):
        ax = fig.add_subplot(grid[1 + i])
        segments = clusters.segments(leaf_ids, level)
        ax.imshow((0.35 * rgb + 0.65 * instance_colors(segments)).astype(np.uint8), interpolation="nearest")
        ax.set_title(f"level {level}: {len(np.unique(segments))} segments", fontsize=8)
        ax.axis("off")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
