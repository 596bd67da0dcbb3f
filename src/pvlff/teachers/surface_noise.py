"""Random fields fixed to the world, for stand-in teachers whose errors stay on a surface: a
region a stand-in gets wrong in one view is wrong again in the views that see it from nearby,
as a real model's errors are (they follow what the surface looks like), so fusing views cannot
simply average them away. Lattice values come from an integer hash of (seed, cell), so a field
needs no state and any point of any frame reads the same value.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri

_PRIMES = np.array([73856093, 19349663, 83492791], dtype=np.uint64)


def _mix(h: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser: uint64 -> well-mixed uint64."""
    h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


def cell_uniform(cells: np.ndarray, seed: int) -> np.ndarray:
    """A uniform value in [0, 1) per integer lattice cell [..., 3] (the same cell, the same value)."""
    with np.errstate(over="ignore"):
        h = (cells.astype(np.int64).astype(np.uint64) * _PRIMES).sum(-1, dtype=np.uint64)
        h = _mix(h ^ _mix(np.uint64(seed) + np.uint64(0x9E3779B97F4A7C15)))
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def cell_values(points: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """[...] uniform [0, 1): one value per cube of side `scale` (metres) holding each point [..., 3]."""
    return cell_uniform(np.floor(points / scale), seed)


def smooth_noise(points: np.ndarray, scale: float, seed: int) -> np.ndarray:
    """[...] value noise at points [..., 3]: standard normal values on a lattice of spacing
    `scale`, interpolated with smoothstep weights (blobs about `scale` across). Its spread is
    below 1 between lattice points; `noise_spread` measures it."""
    x = points / scale
    base = np.floor(x)
    t = x - base
    t = t * t * (3 - 2 * t)  # smoothstep: no creases along cell faces
    out = np.zeros(points.shape[:-1])
    for corner in np.ndindex(2, 2, 2):
        offset = np.array(corner, dtype=np.float64)
        weight = np.prod(np.where(offset == 1, t, 1 - t), axis=-1)
        u = cell_uniform(base + offset, seed)
        out += weight * ndtri(np.clip(u, 1e-12, 1 - 1e-12))
    return out


def noise_spread(seed: int, samples: int = 20000) -> float:
    """The standard deviation of `smooth_noise` over random points (scale-free), so a threshold
    can be set as a share of the surface: noise < ndtri(share) * spread covers about `share`."""
    points = np.random.default_rng(seed).uniform(0, 50, (samples, 3))
    return float(smooth_noise(points, 1.0, seed).std())
