"""A scene's semantic code: the principal axes of its VL teacher's features, so the field can
render a few numbers per ray and decode them to the teacher's width (LangSplat and Feature 3DGS
render a low-dimensional feature for the same reason: a room's features span a small subspace).

Fitted once per cache entry from every frame's features (the covariance accumulated frame by
frame in float64, so a long sequence is never held at once) and kept beside the frames as
`<entry>/code.npz` (data_modules.teacher_cache.FeatureCache.code): mean [C], axes [C, C] (rows,
by decreasing variance), variance [C]. A field
with `model.semantic_code_dim = k` keeps the mean and the first k axes in its state dict; its
semantic head outputs codes z [N, k] and F_S = mean + z @ axes[:k].
"""

from __future__ import annotations

import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from data_modules.atomic import atomic_file

CODE_FILE = "code.npz"


class SemanticCodeError(ValueError):
    """A code file that cannot be read or does not fit its features."""


@dataclass(frozen=True)
class SemanticCode:
    mean: np.ndarray  # [C] float32
    axes: np.ndarray  # [C, C] float32, orthonormal rows by decreasing variance
    variance: np.ndarray  # [C] float64, the teacher's variance along each axis

    def explained(self, k: int) -> float:
        """The share of the teacher's variance that the first k axes hold."""
        return float(self.variance[:k].sum() / self.variance.sum())

    def encode(self, features: np.ndarray, k: int) -> np.ndarray:
        """Features [..., C] -> codes [..., k]."""
        return (np.asarray(features, np.float32) - self.mean) @ self.axes[:k].T

    def decode(self, codes: np.ndarray) -> np.ndarray:
        """Codes [..., k] -> features [..., C]."""
        return self.mean + np.asarray(codes, np.float32) @ self.axes[: codes.shape[-1]]


def fit_code(frames: Iterable[np.ndarray], width: int) -> SemanticCode:
    """The principal axes of every feature of `frames` (each [..., width]), read one at a time."""
    total, outer, count = np.zeros(width), np.zeros((width, width)), 0
    for frame in frames:
        f = np.asarray(frame, np.float64).reshape(-1, width)
        total += f.sum(0)
        outer += f.T @ f
        count += len(f)
    mean = total / count
    covariance = outer / count - np.outer(mean, mean)
    variance, vectors = np.linalg.eigh(covariance)  # ascending
    order = np.argsort(variance)[::-1]
    return SemanticCode(
        mean.astype(np.float32), vectors[:, order].T.astype(np.float32), np.clip(variance[order], 0.0, None)
    )


def save_code(path: Path, code: SemanticCode) -> None:
    with atomic_file(path) as tmp:  # a reader never sees half a file
        np.savez(tmp, mean=code.mean, axes=code.axes, variance=code.variance)


def load_code(path: Path, width: int) -> SemanticCode:
    """The code at `path`, checked to be of features of `width` channels."""
    try:
        with np.load(path) as z:
            code = SemanticCode(z["mean"], z["axes"], z["variance"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as e:
        raise SemanticCodeError(f"{path}: not a semantic code file ({e}); delete it to fit it again") from None
    if code.mean.shape != (width,) or code.axes.shape != (width, width) or code.variance.shape != (width,):
        raise SemanticCodeError(
            f"{path}: mean {code.mean.shape}, axes {code.axes.shape}, variance {code.variance.shape} "
            f"do not fit features of {width} channels"
        )
    return code
