"""A contact sheet of a scene: a few views with their depth and ground-truth labels."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from data_modules.label_colors import class_colors, instance_colors  # noqa: E402
from data_modules.scene import Scene  # noqa: E402


def write_contact_sheet(scene: Scene, num_views: int, path: Path) -> None:
    """Write a PNG of `num_views` evenly spaced views: RGB, depth, semantic and instance maps
    (the last two when the scene has ground truth), with a legend of the classes shown."""
    views = np.linspace(0, scene.num_frames - 1, min(num_views, scene.num_frames)).round().astype(int)
    labelled = scene.semantic is not None
    cols = 4 if labelled else 2
    fig, axes = plt.subplots(len(views), cols, figsize=(3.2 * cols, 2.5 * len(views) + 0.8), squeeze=False)
    palette = class_colors(len(scene.classes), scene.classes.void_id) if labelled else None
    vmax = float(np.percentile(scene.depth[scene.depth > 0], 99)) if (scene.depth > 0).any() else 1.0
    for row, v in enumerate(views):
        panels = [(scene.rgb[v], f"view {scene.frame_ids[v]}"), (scene.depth[v], "depth [m]")]
        if labelled:
            panels += [(palette[scene.semantic[v]], "semantic"), (instance_colors(scene.instance[v]), "instance")]
        for col, (img, title) in enumerate(panels):
            ax = axes[row, col]
            if img.ndim == 2:
                im = ax.imshow(img, cmap="turbo", vmin=0, vmax=vmax)
                fig.colorbar(im, ax=ax, fraction=0.035, pad=0.02)
            else:
                ax.imshow(img)
            ax.set_title(title, fontsize=9)
            ax.axis("off")
    if labelled:
        shown = np.unique(scene.semantic[views])
        handles = [Patch(color=palette[c] / 255, label=scene.classes.names[c]) for c in shown]
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=8, frameon=False)
    fig.suptitle(f"{scene.name}: {scene.num_frames} views ({len(scene.split['test'])} held out)", fontsize=11)
    fig.tight_layout(rect=(0, 0.06 if labelled else 0, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
