"""A scene's semantic code: the principal axes of its VL teacher's features, so the field can
render a few numbers per ray and decode them to the teacher's width (LangSplat and Feature 3DGS
render a low-dimensional feature for the same reason: a room's features span a small subspace).

Fitted once per cache entry from every frame's features (the covariance accumulated frame by
frame in float64, so a long sequence is never held at once) and kept beside the frames as
`<entry>/code.npz`: mean [C], axes [C, C] (rows, by decreasing variance), variance [C]. A field
with `model.semantic_code_dim = k` keeps the mean and the first k axes in its state dict; its
semantic head outputs codes z [N, k] and F_S = mean + z @ axes[:k].
"""

from __future__ import annotations

import logging
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from data_modules.atomic import atomic_file
from data_modules.teacher_cache import CacheError, FeatureCache, entry_lock

CODE_FILE = "code.npz"

log = logging.getLogger(__name__)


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
        return self.mean + codes @ self.axes[: codes.shape[-1]]


def fit_code(cache: FeatureCache) -> SemanticCode:
    """The principal axes of every feature of every frame of a features entry."""
    c = cache.shape[2]
    total, outer, count = np.zeros(c), np.zeros((c, c)), 0
    for i in range(len(cache)):
        f = np.asarray(cache.frame(i), np.float64).reshape(-1, c)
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


def load_code(path: Path) -> SemanticCode:
    try:
        with np.load(path) as z:
            code = SemanticCode(z["mean"], z["axes"], z["variance"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as e:
        raise CacheError(f"{path}: not a semantic code file ({e}); delete it to fit it again") from None
    c = len(code.mean)
    if code.axes.shape != (c, c) or code.variance.shape != (c,):
        raise CacheError(f"{path}: axes {code.axes.shape} and variance {code.variance.shape} do not fit mean [{c}]")
    return code


def code_of(cache: FeatureCache) -> SemanticCode:
    """The entry's semantic code: read from `code.npz`, or fitted and written there first (one
    process at a time, atomically: a reader never sees half a file)."""
    path = cache.path / CODE_FILE
    with entry_lock(cache.path):
        if not path.is_file():
            log.info("%s: fitting the semantic code (principal axes of %d frames)", cache.path, len(cache))
            code = fit_code(cache)
            with atomic_file(path) as tmp:
                np.savez(tmp, mean=code.mean, axes=code.axes, variance=code.variance)
    code = load_code(path)
    if len(code.mean) != cache.shape[2]:
        raise CacheError(f"{path}: a code of width {len(code.mean)} beside features of width {cache.shape[2]}")
    return code
