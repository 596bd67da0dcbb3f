"""A contact sheet of a scene: a few views with their depth and ground-truth labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.patches import Patch

from data_modules.label_colors import class_colors, instance_colors
from data_modules.scene import Scene
from pvlff.viz.figure import Picture, picture_grid, save_figure


def write_contact_sheet(scene: Scene, num_views: int, path: Path) -> None:
    """Write a PNG of `num_views` evenly spaced views: RGB, depth, semantic and instance maps
    (the last two when the scene has ground truth), with a legend of the classes shown."""
    views = np.linspace(0, scene.num_frames - 1, min(num_views, scene.num_frames)).round().astype(int)
    labelled = scene.semantic is not None
    palette = class_colors(len(scene.classes), scene.classes.void_id) if labelled else None
    vmax = float(np.percentile(scene.depth[scene.depth > 0], 99)) if (scene.depth > 0).any() else 1.0
    rows = []
    for v in views:
        row = [Picture(scene.rgb[v], f"view {scene.frame_ids[v]}")]
        row.append(Picture(scene.depth[v], "depth [m]", colorbar=True, vmin=0, vmax=vmax))
        if labelled:
            row += [
                Picture(palette[scene.semantic[v]], "semantic"),
                Picture(instance_colors(scene.instance[v]), "instance"),
            ]
        rows.append(row)
    legend = None
    if labelled:
        legend = [Patch(color=palette[c] / 255, label=scene.classes.names[c]) for c in np.unique(scene.semantic[views])]
    title = f"{scene.name}: {scene.num_frames} views ({len(scene.split['test'])} held out)"
    save_figure(picture_grid(rows, title, cell=(3.2, 2.5), legend=legend), path)
