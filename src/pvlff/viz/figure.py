"""The one figure helper every picture of pvlff uses: rows of captioned images in a grid, saved as
PNG or returned as pixels (for loggers)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: pvlff never opens a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


@dataclass(frozen=True)
class Picture:
    """One cell: an RGB image [H, W, 3] or a scalar map [H, W] (drawn with `cmap`)."""

    image: np.ndarray
    caption: str
    cmap: str = "turbo"  # scalar maps only
    colorbar: bool = False  # scalar maps only
    vmin: float | None = None
    vmax: float | None = None


def picture_grid(
    rows: list[list[Picture]], title: str, cell: tuple[float, float] = (2.6, 2.5), legend: list | None = None
) -> Figure:
    """A figure of `rows` of pictures (shorter rows leave blank cells), a title above and an
    optional legend (matplotlib handles) below."""
    cols = max(len(r) for r in rows)
    bottom = 0.6 if legend else 0.0
    fig, axes = plt.subplots(len(rows), cols, figsize=(cell[0] * cols, cell[1] * len(rows) + bottom), squeeze=False)
    for r, row in enumerate(rows):
        for c in range(cols):
            ax = axes[r, c]
            ax.axis("off")
            if c >= len(row):
                continue
            p = row[c]
            if p.image.ndim == 2:
                im = ax.imshow(p.image, cmap=p.cmap, vmin=p.vmin, vmax=p.vmax, interpolation="nearest")
                if p.colorbar:
                    fig.colorbar(im, ax=ax, fraction=0.035, pad=0.02)
            else:
                ax.imshow(p.image, interpolation="nearest")
            ax.set_title(p.caption, fontsize=8)
    if legend:
        fig.legend(handles=legend, loc="lower center", ncol=min(len(legend), 7), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, bottom / (cell[1] * len(rows) + bottom), 1, 1))
    return fig


def save_figure(fig: Figure, path: Path, dpi: int = 110) -> None:
    """Write the figure as PNG (creating the folder) and free it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, format="png")
    plt.close(fig)


def figure_pixels(fig: Figure) -> np.ndarray:
    """[H, W, 3] uint8 pixels of the figure, which is then freed."""
    fig.canvas.draw()
    pixels = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return pixels
